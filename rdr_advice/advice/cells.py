"""Cell tables of knowledge bases: moved to :mod:`rdr_advice.cells` (the rule core), where the
compiled view of a knowledge base (:mod:`rdr_advice.compiled`) uses them; re-exported here."""

from ..cells import (MAX_CELLS, CellIndex, cell_index, conclude_table, condition_constants,
                     join_constants, kb_constants, with_constants)

__all__ = ["CellIndex", "cell_index", "kb_constants", "conclude_table", "MAX_CELLS",
           "condition_constants", "join_constants", "with_constants"]
