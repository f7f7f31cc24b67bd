"""Subcommands of the ``rdr-advice`` command line.

Each module here defines ``add_parser(subparsers)``, which adds one subcommand and sets its
handler with ``parser.set_defaults(handler=run)``; ``run(args) -> int`` returns the exit code.
Handlers raise :class:`rdr_advice.RdrAdviceError` for bad input; ``cli.main`` prints those as
``PATH:LINE:COL: error: MESSAGE`` (with the source line and a caret) and exits 2.
Modules are imported lazily by ``cli`` so that ``rdr-advice check`` never imports torch.
"""

#: subcommand name -> module under rdr_advice.commands, in the order ``--help`` lists them
COMMANDS = {
    "check": "rules",
    "fmt": "rules",
    "explain": "rules",
    "coverage": "coverage",
    "repl": "repl",
    "train": "train",
    "experiment": "experiment",
    "induce": "induce",
    "distil": "distil",
}
