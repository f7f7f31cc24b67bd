"""The trainer's session (rdr_advice.session): commands, refusals, undo, saving, the journal."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rdr_advice
from rdr_advice.session import ADVISE, CONTINUE, QUIT, PauseInfo, Session, SessionConfig

VALLEY = """features {
  position: float in [-1.2, 0.6]
  velocity: float in [-0.07, 0.07]
  blocked: bool
}
actions { push_left, do_nothing, push_right }

rule left_slope: if position < -0.53 then push_right
  case { position: -0.7, velocity: 0.01, blocked: false }
"""


def state(position=0.0, velocity=0.0, blocked=False):
    return {"position": position, "velocity": velocity, "blocked": blocked}


@pytest.fixture
def rules_file(tmp_path):
    path = tmp_path / "valley.rdr"
    path.write_text(VALLEY)
    return path


@pytest.fixture
def session(rules_file):
    s = Session.open(rules_file, config=SessionConfig(author="tester"))
    s.set_case(state(-0.8, 0.03))
    return s


def journal(path):
    with open(str(path) + ".journal", encoding="utf-8") as handle:
        return [json.loads(line) for line in handle.read().splitlines()]


def test_a_rule_goes_where_rdr_puts_it_and_is_saved_with_a_journal_entry(session, rules_file):
    session.set_case(state(-0.8, -0.03))
    reply = session.execute("rule falling: if velocity < 0 then push_left")
    assert not reply.error, reply.text
    assert "added rule falling: if velocity < 0.0 then push_left" in reply.text
    assert session.kb.parent_of("falling").name == "left_slope"
    on_disk = rdr_advice.load(rules_file)
    assert on_disk == session.kb
    assert on_disk.rule("falling").meta["by"] == "tester"
    assert on_disk.rule("falling").cases == (state(-0.8, -0.03),)
    (entry,) = journal(rules_file)
    assert entry["op"] == "add" and entry["rule"] == "falling"
    assert entry["parent"] == "left_slope" and entry["rules"] == 2


def test_a_conflicting_rule_is_refused_then_accepted_with_a_narrower_condition(session,
                                                                               rules_file):
    before = rules_file.read_text()
    reply = session.execute("rule if velocity > 0 then push_left")
    assert reply.error
    assert "refused: the rule would change 1 cornerstone case" in reply.text
    assert "cornerstone of left_slope { position: -0.7, velocity: 0.01, blocked: false }: " \
           "push_right -> push_left" in reply.text
    assert "exempt left_slope" in reply.text
    assert rules_file.read_text() == before  # a refused rule changes nothing
    assert not (rules_file.parent / "valley.rdr.journal").exists()
    reply = session.execute("rule if velocity > 0.02 then push_left")
    assert not reply.error, reply.text
    kb = rdr_advice.load(rules_file)
    assert kb.classify(state(-0.8, 0.03)).action == "push_left"
    assert kb.classify(state(-0.7, 0.01)).action == "push_right"  # the cornerstone kept


def test_exempt_accepts_the_refused_rule_and_moves_the_cornerstone(session, rules_file):
    assert session.execute("rule r2: if velocity > 0 then push_left").error
    reply = session.execute("exempt left_slope")
    assert not reply.error, reply.text
    assert "1 exempted cornerstone case of left_slope now belongs to r2" in reply.text
    kb = rdr_advice.load(rules_file)
    assert kb.rule("left_slope").cases == ()
    assert state(-0.7, 0.01) in kb.rule("r2").cases
    assert journal(rules_file)[-1]["exempt"] == ["left_slope"]


@pytest.mark.parametrize("line", ["rule if velocity > 0 then push_left exempt all",
                                  "rule if velocity > 0 then push_left exempt left_slope"])
def test_exempt_can_be_given_with_the_rule(session, line):
    reply = session.execute(line)
    assert not reply.error, reply.text
    assert session.kb.classify(state(-0.7, 0.01)).action == "push_left"


def test_exempt_without_a_refused_rule_is_an_error(session):
    reply = session.execute("exempt all")
    assert reply.error and "no refused rule" in reply.text


def test_undo_takes_back_a_rule_and_gives_moved_cornerstones_back(session, rules_file):
    original = rdr_advice.load(rules_file)
    session.execute("rule if velocity > 0 then push_left exempt all")
    assert len(rdr_advice.load(rules_file).rules) == 2
    reply = session.execute("undo")
    assert not reply.error, reply.text
    assert "cornerstone cases given back to left_slope" in reply.text
    assert rdr_advice.load(rules_file) == original == session.kb
    assert [e["op"] for e in journal(rules_file)] == ["add", "undo"]
    assert session.execute("undo").error  # nothing left from this session


def test_save_writes_the_file_and_a_reload_gives_the_same_knowledge_base(session, rules_file):
    session.execute("rule if velocity > 0.02 then push_left")
    reply = session.execute("save")
    assert reply.text.startswith(f"saved {rules_file} (2 rules")
    again = Session.open(rules_file)
    assert again.kb == session.kb
    assert journal(rules_file)[-1]["op"] == "save"


@pytest.mark.parametrize("line, column, message", [
    ("rule if velocty > 0 then push_left", 9,
     "unknown feature 'velocty'; did you mean 'velocity'?"),
    ("rule if velocity > 0 then push_lef", 27, "unknown action 'push_lef'"),
    ("rule if velocity < 0 then push_left", 9, "is false for the case"),
    ("rule if velocity > then push_left", 20,
     "unexpected 'then'; expected 'false', 'true', a name, a number (usage: rule"),
    ("rule if velocity > 0 push_left", 22,
     "unexpected 'push_left'; expected 'and', 'or', 'then', a comparison (usage: rule"),
    ("rule velocity > 0 then push_left", 15,
     "unexpected '>'; expected ':' (usage: rule [NAME:] if CONDITION then ACTION"),
    ("rule if position < -0.5 then push_right", 9, "already gets push_right"),
    ("rule if velocity > 0 then push_left exempt nobody", 44, "no rule named 'nobody'"),
    ("rulez if x then y", 1, "unknown command 'rulez'; did you mean 'rule'?"),
    ("  why nobody", 7, "no rule named 'nobody'"),
    ("state position=fast", 16, "feature 'position' is a float, got 'fast'"),
    ("continue", 1, "nothing is training"),
], ids=["misspelt-feature", "misspelt-action", "false-condition", "syntax", "no-then",
        "no-if", "nothing-to-refine", "unknown-exempt", "unknown-command", "unknown-rule",
        "bad-value", "continue-when-editing"])
def test_an_error_is_shown_with_a_caret_under_its_column_and_the_session_goes_on(
        session, line, column, message):
    before = session.kb.dumps()
    reply = session.execute(line)
    assert reply.error and reply.outcome is None
    echoed, caret, error = reply.text.splitlines()[:3]
    assert echoed == "  " + line.rstrip()
    assert caret == "  " + " " * (column - 1) + "^"
    assert error.startswith("error: ") and message in error
    assert session.kb.dumps() == before
    assert not session.execute("show").error


def test_why_shows_the_path_and_the_effective_condition(session):
    session.execute("rule climbing: if velocity > 0.02 then push_left")
    text = session.execute("why").text
    assert "advice:  push_left" in text
    assert "path:    left_slope > climbing" in text
    assert "because: position < -0.53 and velocity > 0.02" in text
    assert "reached: position < -0.53" in session.execute("why left_slope").text


def test_show_lists_the_features_the_intent_and_the_difference_list(session):
    session.set_case(state(-0.8, 0.03), PauseInfo(reason="before the first step", episode=0,
                                                 step=0, intended="do_nothing",
                                                 how="exploration", frame="/tmp/f.png"))
    session.training = True
    text = session.execute("show").text
    assert text.splitlines()[0] == "state (episode 0, step 0); paused: before the first step"
    assert "  position  -0.8" in text
    assert "agent intends: do_nothing (exploration)" in text
    assert "rules advise:  push_right by rule left_slope (path left_slope)" in text
    assert "difference against the cornerstone of rule left_slope:" in text
    assert "frame: /tmp/f.png" in text
    rows = {line.split()[0]: line for line in text.splitlines() if line.startswith("  ")}
    assert rows["position"].endswith("*") and not rows["blocked"].endswith("*")


def test_suggest_ranks_conditions_that_exclude_the_conflicting_cornerstones(session):
    text = session.execute("suggest push_left").text
    lines = text.splitlines()
    assert "1 cornerstone case conflict" in lines[0]
    assert "velocity > 0.02" in lines[1] and "excludes left_slope; 0 left" in lines[1]
    session.execute("rule if velocity > 0 then push_left")  # refused: suggest reuses its action
    assert session.execute("suggest").text == text


def test_cases_lists_the_cornerstones(session):
    text = session.execute("cases").text
    assert text.splitlines() == ["1 cornerstone case:",
                                 "   1. left_slope -> push_right  { position: -0.7, "
                                 "velocity: 0.01, blocked: false }"]


def test_continue_advise_and_quit_end_the_pause_with_an_outcome(session):
    session.training = True
    assert session.execute("continue").outcome.kind == CONTINUE
    assert session.execute("continue 25").outcome.steps == 25
    assert session.execute("continue -3").error
    advised = session.execute("advise push_left").outcome
    assert advised.kind == ADVISE and advised.action == "push_left"
    assert session.execute("quit").outcome.kind == QUIT
    assert session.execute("state position=0").error  # the state is the agent's


def test_advise_is_refused_when_the_agent_cannot_keep_single_state_advice(session):
    session.training = True
    session.no_one_off = "this agent keeps advice as rules only"
    reply = session.execute("advise push_left")
    assert reply.error and reply.outcome is None and "rules only" in reply.text


def test_state_sets_the_current_case_feature_by_feature(rules_file):
    s = Session.open(rules_file)
    assert "no current state" in s.execute("show").text
    assert "missing: blocked" in s.execute("state position=-0.6 velocity=0.0").text
    assert not s.execute("state position=-0.6 velocity=0.0 blocked=false").error
    assert not s.execute("state velocity=0.05").error
    assert s.case == state(-0.6, 0.05)


def test_a_missing_rule_file_is_created_for_a_schema_and_refused_without_one(tmp_path):
    schema = rdr_advice.loads(VALLEY).schema
    path = tmp_path / "new.rdr"
    s = Session.open(path, schema=schema)
    assert rdr_advice.load(path).rules == ()
    assert journal(path)[0]["op"] == "create"
    assert s.kb.schema == schema
    with pytest.raises(rdr_advice.ConfigError, match="does not exist; give --env ID"):
        Session.open(tmp_path / "other.rdr")


@pytest.mark.parametrize("text, word, expected", [
    ("", "", ["show", "why", "advise", "rule"]),
    ("ru", "ru", ["rule", "rules"]),
    ("rule ", "", ["if"]),
    ("rule if vel", "vel", ["velocity"]),
    ("rule if velocity > 0 then push_", "push_", ["push_left", "push_right"]),
    ("rule if velocity > 0 then push_left ", "", ["exempt"]),
    ("why le", "le", ["left_slope"]),
    ("state b", "b", ["blocked="]),
    ("advise d", "d", ["do_nothing"]),
])
def test_completion_offers_commands_features_actions_and_rules(session, text, word, expected):
    got_word, candidates = session.completions(text)
    assert got_word == word
    assert candidates[:len(expected)] == expected


commands = st.sampled_from([
    "rule if velocity > 0 then push_left", "rule if velocity > 0.02 then push_left",
    "rule if not blocked then do_nothing", "rule if velocity > 0 then none exempt all",
    "exempt all", "undo", "save", "rule if position < -0.75 then push_left",
    "rule if blocked then push_left",
])
cases = st.builds(state, st.sampled_from([-0.9, -0.8, -0.6, -0.2, 0.3]),
                  st.sampled_from([-0.05, 0.0, 0.01, 0.03]), st.booleans())


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(cases, commands), max_size=8))
def test_after_any_commands_the_file_loads_as_the_session_knowledge_base(tmp_path, steps):
    path = tmp_path / "prop.rdr"
    path.write_text(VALLEY)
    for leftover in tmp_path.glob("prop.rdr.journal"):
        leftover.unlink()
    s = Session.open(path)
    for case, line in steps:
        s.set_case(case)
        s.execute(line)
        assert rdr_advice.load(path) == s.kb
        assert s.kb.cornerstone_errors() == []


# -- regressions of issue 14 -------------------------------------------------------------------
def test_suggest_after_a_refusal_proposes_the_refused_rule_with_its_exemption(session):
    session.set_case(state(-0.7, 0.01))  # the cornerstone's own values: no condition separates
    assert session.execute("rule r: if velocity > 0 then push_left").error
    text = session.execute("suggest").text
    assert "accept the change with `rule r: if velocity > 0.0 then push_left exempt " \
           "left_slope`" in text
    assert "if true" not in text
    assert "the conflicting cornerstone case, which has the same values" in text


def test_suggest_without_a_refused_rule_proposes_a_rule_on_true(session):
    session.set_case(state(-0.7, 0.01))
    text = session.execute("suggest push_left").text
    assert "`rule if true then push_left exempt left_slope`" in text


def test_cases_lists_a_moved_cornerstone_once_when_it_is_the_new_rules_own_case(session,
                                                                                 rules_file):
    session.set_case(state(-0.7, 0.01))
    assert session.execute("rule r: if velocity > 0 then push_left").error
    assert not session.execute("exempt left_slope").error
    lines = session.execute("cases").text.splitlines()
    assert lines == ["1 cornerstone case:",
                     "   1. r -> push_left  { position: -0.7, velocity: 0.01, blocked: false }"]
    assert [dict(c) for c in rdr_advice.load(rules_file).rule("r").cases] == [state(-0.7, 0.01)]
    session.execute("undo")
    assert [dict(c) for c in rdr_advice.load(rules_file).rule("left_slope").cases] == [
        state(-0.7, 0.01)]


def test_the_closing_summary_is_given_once(session):
    session.execute("rule if velocity > 0.02 then push_left")
    reply = session.execute("quit")
    assert reply.text.endswith("valley.rdr: 2 rules, 1 change this session, all saved")
    assert session.closing_summary() == ""
    assert session.farewell() == reply.text  # the text itself stays available


@pytest.mark.parametrize("line, expected", [
    ("save", "(1 rule, 1 cornerstone case)"),
    ("cases", "1 cornerstone case:"),
    ("quit", "1 rule, 0 changes this session"),
    ("rule if velocity > 0 then push_left", "would change 1 cornerstone case:"),
])
def test_counts_are_worded_in_the_singular_for_one(session, line, expected):
    assert expected in session.execute(line).text


def test_a_duplicate_rule_name_is_shown_under_the_name(session):
    session.execute("rule fast: if velocity > 0.02 then push_left")
    session.set_case(state(-0.2, 0.0))
    line = "rule fast: if position > -0.3 then push_left"
    text = session.execute(line).text
    assert text.splitlines()[1] == "  " + " " * line.index("fast") + "^"
    assert "a rule named 'fast' exists already" in text


def test_a_kill_between_the_journal_entry_and_the_file_is_recorded_on_reopening(
        session, rules_file, monkeypatch):
    from rdr_advice import store

    def killed(path, text):
        raise KeyboardInterrupt  # stands for the kill: nothing after it runs

    monkeypatch.setattr(store, "atomic_write_text", killed)
    with pytest.raises(KeyboardInterrupt):
        session.execute("rule lost: if velocity > 0.02 then push_left")
    monkeypatch.undo()
    assert [e["rule"] for e in journal(rules_file)] == ["lost"]
    again = Session.open(rules_file)
    assert [r.name for r in again.kb.rules] == ["left_slope"]
    entry = journal(rules_file)[-1]
    assert entry["op"] == "recover" and entry["found"] == "unsaved"
    assert entry["unsaved"] == "lost"
    Session.open(rules_file)  # journal and file agree now: nothing more is recorded
    assert len(journal(rules_file)) == 2


def test_a_file_edited_outside_the_trainer_is_recorded_on_reopening(session, rules_file):
    session.execute("rule fast: if velocity > 0.02 then push_left")
    rules_file.write_text(VALLEY + "# edited by hand\n")
    Session.open(rules_file)
    entry = journal(rules_file)[-1]
    assert entry["op"] == "recover" and entry["found"] == "edited" and entry["rules"] == 1


def test_a_torn_journal_line_is_skipped_with_a_warning_and_the_next_entry_is_readable(
        session, rules_file):
    session.execute("rule fast: if velocity > 0.02 then push_left")
    with open(str(rules_file) + ".journal", "a", encoding="utf-8") as handle:
        handle.write('{"op": "add", "rule": "r')  # torn by a kill mid-write
    again = Session.open(rules_file)
    reply = again.execute("save")
    assert "skipped a journal line that is not a JSON object" in reply.text
    lines = open(str(rules_file) + ".journal", encoding="utf-8").read().splitlines()
    assert json.loads(lines[-1])["op"] == "save"


def test_a_rule_file_in_a_missing_folder_is_refused_without_naming_a_temporary_file(tmp_path):
    schema = rdr_advice.loads(VALLEY).schema
    target = tmp_path / "missing" / "dir" / "x.rdr"
    with pytest.raises(rdr_advice.ConfigError) as caught:
        Session.open(target, schema=schema)
    assert str(caught.value) == (f"cannot create rule file {str(target)!r}: there is no folder "
                                 f"{str(target.parent)!r}; create it first or choose another "
                                 "path")
    assert not (tmp_path / "missing").exists()


# -- one grammar: commands are parsed by the rule language's productions ---------------------
def test_a_condition_cut_short_is_a_positioned_error_that_says_what_was_expected(session):
    line = "rule x: if velocity > 0 and then push_right"
    echoed, caret, error = session.execute(line).text.splitlines()
    assert caret == "  " + " " * line.index("then") + "^"
    assert error == ("error: unexpected 'then'; expected '(', 'false', 'not', 'true', a name, "
                     "a number (usage: rule [NAME:] if CONDITION then ACTION [exempt all|R1,R2])")


@pytest.mark.parametrize("line, message", [
    ("rule if velocity > 0 then", "unexpected end of line; expected 'none', a name (usage: "
     "rule [NAME:] if CONDITION then ACTION [exempt all|R1,R2])"),
    ("why left_slope extra", "unexpected 'extra'; expected end of line (usage: why [RULE])"),
    ("reset x", "unexpected 'x'; expected a number, end of line (usage: reset [SEED])"),
    ("continue 2.5", "continue takes a number of steps (a positive int), got '2.5'"),
    ("help nosuch", "no command 'nosuch'"),
    ("showcase", "unknown command 'showcase'; did you mean 'show'?"),
])
def test_malformed_commands_are_refused_with_what_was_expected(session, line, message):
    reply = session.execute(line)
    assert reply.error and reply.text.splitlines()[-1] == f"error: {message}"


def test_command_words_and_aliases_are_words_only_where_a_command_stands(tmp_path):
    path = tmp_path / "words.rdr"
    path.write_text("features {\n  state: float in [0, 1]\n  show: bool\n}\n"
                    "actions { save, quit }\n")  # command words name features and actions
    s = Session.open(path)
    assert not s.execute("state state=0.5 show=true").error
    reply = s.execute("rule undo: if state > 0.2 and show then save")
    assert not reply.error, reply.text
    assert "added rule undo: if state > 0.2 and show then save" in reply.text
    assert s.execute("? rule").text.startswith("rule [NAME:] if CONDITION then ACTION")
    assert s.execute("# a comment").text == ""
    assert s.execute("q").outcome.kind == QUIT
    s.training = True
    assert s.execute("c 5").outcome.steps == 5


def test_exempt_takes_names_with_or_without_commas(session):
    session.execute("rule r2: if velocity > 0 then push_left")
    reply = session.execute("exempt left_slope left_slope")
    assert not reply.error, reply.text
