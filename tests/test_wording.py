"""How counts are worded (rdr_advice.wording)."""

from __future__ import annotations

import pytest

from rdr_advice.wording import counted, plural


@pytest.mark.parametrize("count, noun, expected", [
    (1, "run", "1 run"), (0, "run", "0 runs"), (2, "cornerstone case", "2 cornerstone cases"),
    (1, "cornerstone case", "1 cornerstone case"), (3, "entry", "3 entries"),
    (2, "match", "2 matches"), (2, "day", "2 days"), (2, "index", "2 indices"),
])
def test_the_noun_is_plural_unless_the_count_is_one(count, noun, expected):
    assert counted(count, noun) == expected


def test_an_explicit_plural_is_used_for_other_counts():
    assert counted(2, "datum", "data") == "2 data" and counted(1, "datum", "data") == "1 datum"
    assert plural("status") == "statuses"
