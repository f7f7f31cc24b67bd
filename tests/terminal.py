"""The real ``rdr-advice`` command in a terminal, driven by pexpect: shared by the tests that
type at the ``rdr> `` prompt."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

COMMAND = str(Path(sys.executable).with_name("rdr-advice"))
PROMPT = "rdr> "

#: skip a module's tests where the command is not installed (``pytestmark = needs_command``)
needs_command = pytest.mark.skipif(not Path(COMMAND).exists(),
                                   reason="rdr-advice is not installed")


def environment() -> dict:
    # TERM=dumb: prompt_toolkit echoes plainly (no cursor codes); no cursor-position requests
    return dict(os.environ, TERM="dumb", PROMPT_TOOLKIT_NO_CPR="1", SDL_VIDEODRIVER="dummy",
                RDR_ADVICE_HISTORY=os.devnull)


def spawn(args, cwd, timeout=60, width=200):
    """``rdr-advice ARGS`` in a pseudo-terminal of 50 lines x ``width`` columns in ``cwd``."""
    import pexpect

    return pexpect.spawn(COMMAND, list(args), cwd=str(cwd), env=environment(), encoding="utf-8",
                         dimensions=(50, width), timeout=timeout)


def say(child, line: str) -> str:
    """Type ``line`` and return what was printed before the next prompt."""
    child.sendline(line)
    child.expect_exact(PROMPT)
    return child.before.replace("\r\n", "\n")
