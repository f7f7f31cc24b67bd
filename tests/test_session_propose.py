"""Reviewing proposed rules at the prompt: ``propose FILE``, ``accept``, ``reject``."""

from __future__ import annotations

import numpy as np
import pytest

import rdr_advice
from rdr_advice.induce import InduceConfig, induce
from rdr_advice.session import PauseInfo, Session

FEATURES = """features {
  position: float in [-1.2, 0.6]
  velocity: float in [-0.07, 0.07]
}
actions { push_left, do_nothing, push_right }
"""
PROPOSED = FEATURES + """
rule r1: if velocity <= 0 then push_left
  case { position: -0.5, velocity: -0.01 }
  meta { source: "induce", rank: 2, support: 150, share: 0.5, accuracy: 0.98 }
rule r2: if velocity > 0 then push_right
  case { position: -0.5, velocity: 0.01 }
  meta { source: "induce", rank: 1, support: 140, share: 0.47, accuracy: 0.97 }
"""
MINE = FEATURES + """
rule mine: if position > 0.2 then do_nothing
  case { position: 0.3, velocity: 0.02 }
"""


@pytest.fixture
def files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "proposed.rdr").write_text(PROPOSED)
    (tmp_path / "mine.rdr").write_text(MINE)
    return tmp_path


def run(session, line):
    return session.execute(line)


def test_proposals_come_in_rank_order_with_their_cornerstone_as_the_case(files):
    session = Session.open("mine.rdr")
    reply = run(session, "propose proposed.rdr")
    assert not reply.error
    assert "2 proposed rules in proposed.rdr" in reply.text
    assert "proposal 1 of 2 from proposed.rdr: rule r2: if velocity > 0.0 then push_right" \
        in reply.text
    assert "support 140" in reply.text and "rank" not in reply.text
    assert session.case == {"position": -0.5, "velocity": 0.01}
    assert run(session, "propose").text.startswith("proposal 1 of 2")


def test_accept_adds_the_rule_with_its_provenance_and_moves_on(files):
    session = Session.open("mine.rdr")
    run(session, "propose proposed.rdr")
    reply = run(session, "accept")
    assert not reply.error
    assert "added rule r2" in reply.text and "proposal 2 of 2" in reply.text
    saved = rdr_advice.load(files / "mine.rdr")
    rule = saved.rule("r2")
    assert rule.meta["proposed_from"] == "proposed.rdr"
    assert rule.meta["support"] == 140 and "rank" not in rule.meta
    assert saved.classify({"position": -0.5, "velocity": 0.01}).action == "push_right"
    # the first cornerstone of a rule is the proposal's
    assert dict(rule.cases[0]) == {"position": -0.5, "velocity": 0.01}


def test_the_review_ends_by_giving_back_the_state_of_before(files):
    session = Session.open("mine.rdr")
    before = session.set_case({"position": 0.1, "velocity": 0.0}, PauseInfo(reason="mine"))
    run(session, "propose proposed.rdr")
    run(session, "reject")
    reply = run(session, "accept")
    assert "review of proposed.rdr done: 1 accepted, 0 edited, 1 rejected, 0 skipped" in reply.text
    assert "accepted: r1" in reply.text and "rejected: r2" in reply.text
    assert session.case == before and session.pause.reason == "mine"
    assert session.review is None
    assert run(session, "accept").error  # nothing under review any more
    assert [r.name for r in rdr_advice.load(files / "mine.rdr").rules] == ["mine", "r1"]


def test_reject_all_ends_the_review_and_changes_nothing(files):
    session = Session.open("mine.rdr")
    text_before = (files / "mine.rdr").read_text()
    run(session, "propose proposed.rdr")
    reply = run(session, "reject all")
    assert "0 accepted, 0 edited, 2 rejected" in reply.text
    assert (files / "mine.rdr").read_text() == text_before


def test_a_rule_typed_during_the_review_is_the_edited_version(files):
    session = Session.open("mine.rdr")
    run(session, "propose proposed.rdr")
    reply = run(session, "rule fast: if velocity > 0.005 then push_right")
    assert not reply.error, reply.text
    assert "proposal 2 of 2" in reply.text
    run(session, "reject")
    assert session.review is None
    saved = rdr_advice.load(files / "mine.rdr")
    assert "proposed_from" not in saved.rule("fast").meta
    assert [r.name for r in saved.rules] == ["mine", "fast"]


def test_a_proposal_that_would_change_a_cornerstone_is_refused_then_exempted(files):
    (files / "wide.rdr").write_text(FEATURES + """
rule everywhere: if velocity > -1 then push_right
  case { position: 0.4, velocity: 0.01 }
  meta { source: "induce", rank: 1, support: 10 }
""")
    session = Session.open("mine.rdr")
    run(session, "propose wide.rdr")
    refused = run(session, "accept")
    assert refused.error and "refused" in refused.text and "mine" in refused.text
    assert session.review is not None  # still under review
    reply = run(session, "exempt mine")
    assert not reply.error, reply.text
    assert "review of wide.rdr done: 1 accepted" in reply.text
    rule = rdr_advice.load(files / "mine.rdr").rule("everywhere")
    assert rule.meta["proposed_from"] == "wide.rdr" and rule.meta["support"] == 10


def test_proposals_already_advised_are_skipped_and_names_in_use_are_renamed(files):
    (files / "again.rdr").write_text(FEATURES + """
rule mine: if position > 0.25 then do_nothing
  case { position: 0.3, velocity: 0.02 }
rule other: if position < -1 then push_right
  case { position: -1.1, velocity: 0.0 }
""")
    session = Session.open("mine.rdr")
    reply = run(session, "propose again.rdr")
    assert "proposal 2 of 2" in reply.text  # the first is advised already: skipped
    reply = run(session, "accept")
    assert "1 accepted, 0 edited, 0 rejected, 1 skipped" in reply.text
    assert "mine (its case gets do_nothing from rule mine)" in reply.text
    names = [r.name for r in rdr_advice.load(files / "mine.rdr").rules]
    assert names == ["mine", "other"]


def test_commands_that_change_the_case_wait_for_the_end_of_the_review(files):
    session = Session.open("mine.rdr", training=True)
    session.set_case({"position": 0.1, "velocity": 0.0}, PauseInfo(episode=3, step=7))
    run(session, "propose proposed.rdr")
    for line in ("continue", "advise push_left", "propose proposed.rdr"):
        reply = run(session, line)
        assert reply.error and reply.outcome is None, line
    assert "must wait until the review of proposed.rdr ends" in run(session, "continue").text
    run(session, "accept")
    rule = session.kb.rule("r2")
    assert rule.meta["episode"] == 3  # stamped with the training's pause
    run(session, "reject all")
    assert run(session, "continue").outcome is not None


def test_bad_proposal_files_are_refused_with_their_own_position(files):
    session = Session.open("mine.rdr")
    missing = run(session, "propose nothere.rdr")
    assert missing.error and missing.text.startswith("nothere.rdr: error:")
    (files / "broken.rdr").write_text(FEATURES + "\nrule b: if speed > 0 then push_left\n")
    broken = run(session, "propose broken.rdr")
    assert broken.error and "broken.rdr:7:12: error: unknown feature 'speed'" in broken.text
    (files / "other.rdr").write_text("features { x: bool }\nactions { a, b }\n"
                                     "rule r: if x then a\n  case { x: true }\n")
    other = run(session, "propose other.rdr")
    assert other.error and "other.rdr:1:1: error: the features/actions declared here differ" \
        in other.text
    (files / "nocase.rdr").write_text(FEATURES + "\nrule n: if velocity > 0 then push_left\n")
    assert "no rule with a cornerstone case" in run(session, "propose nocase.rdr").text
    quoted = run(session, 'propose "broken.rdr"')
    assert quoted.error and "broken.rdr:7:12" in quoted.text
    assert session.review is None


def test_an_induced_file_is_reviewed_into_a_session(files):
    rng = np.random.default_rng(4)
    schema = rdr_advice.loads(FEATURES).schema
    rows = [{"position": float(p), "velocity": float(v)}
            for p, v in zip(rng.uniform(-1.2, 0.6, 300), rng.uniform(-0.07, 0.07, 300))]
    actions = ["push_right" if r["velocity"] > 0 else "push_left" for r in rows]
    induced = induce(rows, actions, schema, config=InduceConfig(max_rules=4, seed=0))
    (files / "induced.rdr").write_text(induced.text)
    session = Session.open("mine.rdr")
    reply = run(session, "propose induced.rdr")
    while session.review is not None:
        reply = run(session, "accept")
        if reply.error:  # a conflict with `mine`'s cornerstone: keep it
            reply = run(session, "reject")
    kb = rdr_advice.load(files / "mine.rdr")
    assert len(kb.rules) > 1
    agree = [kb.classify(r).action == a for r, a in zip(rows, actions)
             if not (r["position"] > 0.2)]
    assert np.mean(agree) > 0.95


def test_completion_offers_rule_files_and_reject_all(files):
    session = Session.open("mine.rdr")
    assert session.completions("propose pro")[1] == ["proposed.rdr"]
    assert session.completions("reject a")[1] == ["all"]
    assert "propose" in session.completions("pro")[1]
