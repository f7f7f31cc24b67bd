"""The ``rdr-advice`` command line (also ``python -m rdr_advice``).

Thin: it parses arguments and calls the library. Bad input of any kind (a rule file with errors,
an unknown option value, a missing file) is reported on stderr as
``PATH:LINE:COL: error: MESSAGE`` with the source line and a caret where known (``PATH: error:
MESSAGE`` where there is no position, as for a missing file), followed by the file's warnings
(``PATH:LINE:COL: warning: MESSAGE``, with a caret too), and the exit status is 2; no Python
traceback is shown. Output into a closed pipe (``rdr-advice coverage FILE | head -3``) ends the
command quietly with status 141 (128 + SIGPIPE), as other command-line tools do. ``SIGTERM``
(``kill PID``) unwinds the command as Ctrl-C does, so that its cleanup runs (an experiment
stops its worker processes and releases its folder) and it exits with status 143 (128 +
SIGTERM).
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import signal
import sys
import threading
from collections.abc import Sequence

from .commands import COMMANDS
from .errors import CornerstoneConflict, PathError, RdrAdviceError, RuleError

__all__ = ["main", "build_parser", "report_error", "report_warning"]


class _ArgumentParser(argparse.ArgumentParser):
    """argparse with usage errors routed through our error format (exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="rdr-advice",
        description="Interactive reinforcement learning with kept and generalised advice.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_ArgumentParser)
    sub.required = True
    loaded = set()
    for module_name in dict.fromkeys(COMMANDS.values()):
        module = importlib.import_module(f"rdr_advice.commands.{module_name}")
        if module_name not in loaded:
            module.add_parser(sub)
            loaded.add(module_name)
    return parser


def report_warning(warning, stream=None) -> None:
    """Print ``warning`` (a :class:`~rdr_advice.language.RuleWarning`) as
    ``PATH:LINE:COL: warning: MESSAGE``, with the source line and a caret where known."""
    stream = stream or sys.stderr
    print(str(warning), file=stream)
    caret = warning.caret() if hasattr(warning, "caret") else ""
    if caret:
        print(caret, file=stream)


def report_error(err: BaseException, stream=None) -> None:
    """Print ``err`` in the ``PATH:LINE:COL: error: MESSAGE`` format, with a caret; then the
    warnings found in the same text (``err.warnings``), so one run shows everything."""
    stream = stream or sys.stderr
    _report_errors(err, stream)
    for warning in getattr(err, "warnings", ()):
        report_warning(warning, stream)


def _report_errors(err: BaseException, stream) -> None:
    errors = getattr(err, "errors", None) or [err]
    for one in errors:
        if isinstance(one, (RuleError, PathError)):
            print(str(one), file=stream)
            caret = one.caret()
            if caret:
                print(caret, file=stream)
            if isinstance(one, CornerstoneConflict):
                for conflict in one.conflicts:
                    print(f"  {conflict.describe()}", file=stream)
        else:
            print(f"rdr-advice: error: {one}", file=stream)


class _Terminated(BaseException):
    """Raised in the main thread on SIGTERM, so that ``finally`` blocks and the experiment
    runner's clean-up (terminating its workers) run before the command exits."""


def _raise_terminated(signum, frame) -> None:
    raise _Terminated(signum)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if in_main_thread else None
    try:
        return _run(args)
    except _Terminated:
        print("rdr-advice: terminated", file=sys.stderr)
        return 143
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    try:
        status = int(args.handler(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return status
    except BrokenPipeError:
        return _pipe_closed()
    except RdrAdviceError as err:
        report_error(err)
        return 2
    except OSError as err:
        name = getattr(err, "filename", None)
        print(f"{name or 'rdr-advice'}: error: {_os_message(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rdr-advice: interrupted", file=sys.stderr)
        return 130
    except MemoryError:  # a last resort: the limits of rdr_advice.limits should prevent it
        print("rdr-advice: error: out of memory; the input is too large to process",
              file=sys.stderr)
        return 2


_OS_MESSAGES = {errno.ENOENT: "no such file", errno.EISDIR: "is a directory, not a file",
                errno.EACCES: "permission denied", errno.ENOTDIR: "a folder on the path is a file"}


def _os_message(err: OSError) -> str:
    """A short lower-case message for an :class:`OSError` (``no such file``)."""
    known = _OS_MESSAGES.get(err.errno)
    if known:
        return known
    text = err.strerror or str(err)
    return text[:1].lower() + text[1:]


def _pipe_closed() -> int:
    """The reader of stdout went away: send what is left to the null device, so nothing more
    is printed at exit, and end with 128 + SIGPIPE."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout is not a file (e.g. under a test)
        pass
    return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
