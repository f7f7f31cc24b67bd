"""The trainer's session: the commands of the interactive trainer, with no user interface.

A :class:`Session` holds a knowledge base, the rule file it lives in and the journal beside that
file (``FILE.journal``), and a *current case*: the state the agent is paused at (or, when editing
without training, a state the trainer set). :meth:`Session.execute` runs one command line and
returns a :class:`Reply` (the text to show and, for the commands that end a pause, an
:class:`Outcome`). The prompt_toolkit front end (:mod:`rdr_advice.repl`) and the tests drive it
the same way.

Modules
=======
===========================  ==================================================================
:mod:`.feedback`             what a pause says about the training since the last one
:mod:`.state`                the :class:`Session`: its state, its changes (accept, undo, save,
                             the journal) and the handler of each command (``HANDLERS``)
:mod:`.commands`             command lines parsed by the rule language's grammar (start symbol
                             ``command``) into typed commands, names checked; ``COMMAND_HELP``
:mod:`.render`               the text of the replies
:mod:`.complete`             tab completion
:mod:`.review`               a review of proposed rules (``propose FILE``) in progress
===========================  ==================================================================

Commands
========

====================================  =========================================================
``show``                              the current state, what the agent intends and why, the
                                      rules' advice, the difference list against the concluding
                                      rule's cornerstone
``why [RULE]``                        the path of rules that fired and the effective condition
                                      (of the concluding rule, or of ``RULE``)
``advise ACTION``                     one-off advice for this state only; training resumes
``rule [NAME:] if COND then ACTION``  add a rule for the current case where RDR puts it;
``  [exempt all | exempt R1,R2]``     refused while it changes cornerstone cases that neither
                                      the condition excludes nor ``exempt`` accepts
``exempt all | exempt R1,R2``         accept the refused rule's change for those rules' cases
``suggest [ACTION]``                  ranked candidate conditions (that hold here and exclude the
                                      conflicting cornerstones); when none can, the refused rule
                                      with the ``exempt`` it needs
``cases [RULE]``                      the cornerstone cases
``rules``                             the knowledge base as rule-file text
``state NAME=VALUE ...``              set (or change features of) the current case (editing)
``reset [SEED]``                      take a reset state of the environment (editing)
``undo``                              take back the last accepted change of this session
``save``                              write the rule file now (it is written after every change)
``continue [N]``                      resume training (for ``N`` steps, then pause again)
``quit``                              end the session (training stops; nothing is lost)
``help [COMMAND]``                    the commands, or one command's usage
``propose [FILE]``                    review the rules of FILE (from ``rdr-advice induce``,
                                      ``distil``, or any rule file with cornerstone cases) one
                                      at a time; the one under review's cornerstone is the
                                      current case (see :mod:`.review`)
``accept``                            add the proposed rule (the ordinary cornerstone checks)
``reject [all]``                      skip the proposed rule (``all``: end the review)
``frame``                             write the current state's frame to a PNG (the live
                                      environment's at a pause; a state drawn from its
                                      features where the world can) and print its path
``coverage [LOG]``                    the share of states where each rule concludes, each
                                      action is advised, and with no advice: over the states
                                      the agent visited so far (training; a bounded, strided
                                      sample), the whole state space (editing, exact), or the
                                      states of a training's log (``states.jsonl``,
                                      ``interactions.jsonl``)
====================================  =========================================================

``exit`` and ``q`` are ``quit``, ``c`` is ``continue``, ``?`` is ``help``; a line that starts
with ``#`` is a comment.

Nothing lost
============
For every accepted change (a rule, an undo) an entry is appended to the journal (one JSON
object per line, fsynced, holding the hash of the text it saves and of the file it replaces),
and then the rule file is written with :func:`~rdr_advice.store.atomic_write_text` (a temporary
file, flushed and fsynced, renamed over the target). The text is parsed back first, so the file
always loads. A crash or a kill at any moment therefore leaves a rule file that loads and holds
every change that was reported accepted; quitting has nothing left to write. A kill between the
journal entry and the rename leaves the journal one entry ahead of the file: the next
:meth:`Session.open` records ``{"op": "recover", "found": "unsaved"}`` (or ``"edited"`` for a
file changed outside the trainer), so journal and file agree again. A rule that was refused is
not a change: it stays pending (for ``exempt`` and ``suggest``) only until the next rule or the
end of the pause.

Errors in a command (syntax, unknown names or actions, a condition false for the current case)
are returned as a reply whose text shows the command line with a caret under the column and a
message saying what was expected there; the session goes on.
"""

from __future__ import annotations

from .commands import COMMAND_HELP, COMMAND_NAMES
from .state import ADVISE, CONTINUE, QUIT, Outcome, PauseInfo, Reply, Session, SessionConfig

__all__ = [
    "Session",
    "SessionConfig",
    "PauseInfo",
    "Reply",
    "Outcome",
    "COMMAND_HELP",
    "COMMAND_NAMES",
    "CONTINUE",
    "QUIT",
    "ADVISE",
]
