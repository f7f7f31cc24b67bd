"""Advice models: states, tables, clusters, rules and broad advice behind one interface."""

import numpy as np
import pytest

import rdr_advice
from rdr_advice.advice import (BroadAdvice, GridDiscretizer, HandedRule, KMeansAdvice, NoAdvice,
                               OnlineClusterAdvice, RuleAdvice, StateEncoder, States, StateTable,
                               rule_region)
from rdr_advice.errors import ConfigError

MC = rdr_advice.FeatureSchema(
    features=(rdr_advice.Feature("position", "float", -1.2, 0.6),
              rdr_advice.Feature("velocity", "float", -0.07, 0.07)),
    actions=("push_left", "do_nothing", "push_right"),
)
CAR = rdr_advice.FeatureSchema(
    features=tuple(rdr_advice.Feature(n, "bool") for n in ("left", "right"))
    + (rdr_advice.Feature("speed", "float", 1.0, 5.0, step=0.5),
       rdr_advice.Feature("mode", "enum", values=("cruise", "park"))),
    actions=("accelerate", "turn_left", "turn_right"),
)
ENC = StateEncoder(MC)


def mc_states(rows):
    raw = np.asarray(rows, dtype=np.float64).reshape(-1, 2)
    return States.from_raw(raw, ENC, key=ENC.discretizer(20)(raw))


# -- states, encoder, discretizer ---------------------------------------------------------
def test_mountain_car_grid_has_400_states_and_ids_cover_them():
    grid = ENC.discretizer(20)
    assert grid.n_states == 400
    assert grid.sizes == (20, 20)
    centers = grid.centers()
    assert np.array_equal(grid(centers), np.arange(400))


def test_values_at_the_edges_fall_in_the_edge_bins():
    grid = ENC.discretizer(20)
    keys = grid(np.array([[-1.2, -0.07], [0.6, 0.07], [-5.0, 1.0]]))
    assert keys.tolist() == [0, 399, 19]


def test_discrete_features_keep_their_own_values():
    grid = GridDiscretizer(CAR, bins=20)
    assert grid.sizes == (2, 2, 9, 2)
    assert grid.n_states == 72
    enc = StateEncoder(CAR)
    raw = np.array([[1, 0, 1.0, 0], [0, 1, 5.0, 1], [1, 1, 3.5, 1]], dtype=float)
    idx = grid.indices(raw)
    assert idx.tolist() == [[1, 0, 0, 0], [0, 1, 8, 1], [1, 1, 5, 1]]
    cols = enc.columns(raw)
    assert cols["left"].dtype == bool and cols["mode"].tolist() == ["cruise", "park", "park"]
    assert enc.case(raw[1]) == {"left": False, "right": True, "speed": 5.0, "mode": "park"}


def test_the_vector_view_scales_features_to_the_unit_interval():
    states = mc_states([[-1.2, -0.07], [0.6, 0.07], [-0.3, 0.0]])
    assert np.allclose(states.vector, [[0, 0], [1, 1], [0.5, 0.5]])
    assert states.features["position"].tolist() == [-1.2, 0.6, -0.3]
    assert states.case(2) == {"position": -0.3, "velocity": 0.0}


def test_states_without_a_schema_refuse_views_they_do_not_have():
    states = States(2, vector=np.zeros((2, 4)))
    assert states.vector.shape == (2, 4)
    with pytest.raises(ConfigError, match="no features"):
        states.features


def test_bad_bins_are_refused():
    with pytest.raises(ConfigError, match="bins for feature 'position'"):
        GridDiscretizer(MC, bins=0)


# -- no advice and state tables -----------------------------------------------------------
def test_no_advice_keeps_nothing():
    model = NoAdvice(3, 3)
    states = mc_states(np.zeros((3, 2)))
    assert model.record(np.array([0, 2]), states, np.array([2, 2])).tolist() == [-1, -1]
    assert model.lookup(states).value.tolist() == [-1, -1, -1]
    assert not model.covers(states).any() and not model.persistent


def test_a_state_table_answers_only_the_advised_cell_of_the_advised_run():
    model = StateTable(2, 400, 3)
    states = mc_states([[-0.5, 0.01], [-0.5, 0.01]])
    entries = model.record(np.array([1]), states, np.array([2]))
    assert entries.tolist() == [states.key[1]]
    look = model.lookup(states)
    assert look.value.tolist() == [-1, 2]
    assert look.entry.tolist() == [-1, int(states.key[1])]
    other = mc_states([[0.3, -0.05], [0.3, -0.05]])
    assert not model.covers(other).any()


def test_new_advice_for_a_cell_replaces_the_old():
    model = StateTable(1, 400, 3)
    states = mc_states([[-0.5, 0.01]])
    model.record(np.array([0]), states, np.array([2]))
    model.record(np.array([0]), states, np.array([0]))
    assert model.lookup(states).value.tolist() == [0]


def test_an_evaluative_table_keys_state_action_pairs():
    model = StateTable(1, 400, 3, "evaluative")
    states = mc_states([[-0.5, 0.01]])
    model.record(np.array([0]), states, np.array([-1.0]), actions=np.array([1]))
    assert model.lookup(states, np.array([1])).value.tolist() == [-1.0]
    assert not model.covers(states, np.array([2])).any()
    assert model.covers(states, np.array([1])).all()
    with pytest.raises(ConfigError, match="pass actions="):
        model.lookup(states)


def test_a_table_without_keys_uses_its_discretizer():
    grid = ENC.discretizer(20)
    model = StateTable(1, 400, 3, discretizer=grid)
    raw = np.array([[-0.5, 0.01]])
    model.record(np.array([0]), States.from_raw(raw, ENC), np.array([1]))
    assert model.lookup(States.from_raw(raw, ENC)).value.tolist() == [1]


def test_a_batch_of_the_wrong_size_is_refused():
    with pytest.raises(ConfigError, match="row i of a batch belongs to run i"):
        StateTable(2, 400, 3).lookup(mc_states([[0.0, 0.0]]))


# -- clusters -----------------------------------------------------------------------------
def test_kmeans_advice_covers_the_whole_cluster_of_an_advised_state():
    rng = np.random.default_rng(0)
    left = rng.normal([0.2, 0.5], 0.02, size=(100, 2))
    right = rng.normal([0.8, 0.5], 0.02, size=(100, 2))
    model = KMeansAdvice(1, 2, 3, n_init=2)
    model.fit_run(0, np.vstack([left, right]), seed=1)
    model.record(np.array([0]), States(1, vector=np.array([[0.21, 0.5]])), np.array([2]))
    near = model.lookup(States(1, vector=np.array([[0.1, 0.45]])))
    far = model.lookup(States(1, vector=np.array([[0.85, 0.5]])))
    assert near.value.tolist() == [2] and near.entry[0] >= 0
    assert far.value.tolist() == [-1] and far.entry[0] == -1


def test_kmeans_advice_must_be_fitted_before_it_records():
    model = KMeansAdvice(1, 2, 3)
    states = States(1, vector=np.array([[0.2, 0.5]]))
    assert not model.covers(states).any()
    with pytest.raises(ConfigError, match="fit the clusters"):
        model.record(np.array([0]), states, np.array([1]))
    with pytest.raises(ConfigError, match="needs at least as many distinct states"):
        model.fit_run(0, np.zeros((10, 2)), seed=0)


def test_kmeans_runs_are_fitted_independently():
    model = KMeansAdvice(2, 2, 3, n_init=1)
    model.fit_run(0, np.array([[0.0, 0.0], [0.1, 0.0], [1.0, 1.0], [0.9, 1.0]]), seed=0)
    states = States(2, vector=np.array([[0.0, 0.0], [0.0, 0.0]]))
    model.record(np.array([0]), states, np.array([1]))
    assert model.lookup(states).value.tolist() == [1, -1]  # run 1 has no clusters yet


def test_online_clusters_cover_a_radius_around_advised_states():
    model = OnlineClusterAdvice(1, 3, radius=0.1, max_clusters=4)
    model.record(np.array([0]), States(1, vector=np.array([[0.5, 0.5]])), np.array([0]))
    assert model.lookup(States(1, vector=np.array([[0.55, 0.5]]))).value.tolist() == [0]
    assert model.lookup(States(1, vector=np.array([[0.7, 0.5]]))).value.tolist() == [-1]
    model.record(np.array([0]), States(1, vector=np.array([[0.9, 0.9]])), np.array([2]))
    assert model.cluster_counts.tolist() == [2]
    # advice inside a cluster moves its centre to the running mean and replaces its action
    model.record(np.array([0]), States(1, vector=np.array([[0.56, 0.5]])), np.array([1]))
    assert model.cluster_counts.tolist() == [2]
    assert np.allclose(model.centers[0, 0], [0.53, 0.5])
    assert model.lookup(States(1, vector=np.array([[0.5, 0.5]]))).value.tolist() == [1]


def test_online_clusters_stop_growing_at_their_cap():
    model = OnlineClusterAdvice(1, 3, radius=0.01, max_clusters=2)
    for x in (0.1, 0.5, 0.9):
        model.record(np.array([0]), States(1, vector=np.array([[x]])), np.array([1]))
    assert model.cluster_counts.tolist() == [2]


# -- rules --------------------------------------------------------------------------------
HALF = rdr_advice.loads("""
knowledge_base "half"
features { position: float in [-1.2, 0.6]  velocity: float in [-0.07, 0.07] }
actions { push_left, do_nothing, push_right }
rule left_half: if position < -0.53 then push_right
  except {
    rule climbing: if velocity >= 0 then push_right
    rule falling: if velocity < 0 then push_left
  }
rule far_right: if position > 0.4 then push_right
""")


def handed(kb, name):
    rule = kb.rule(name)
    return HandedRule(rule_region(kb, name).text(), rule.action, name=name, source="test")


def test_a_rules_region_is_where_it_concludes():
    assert rule_region(HALF, "falling").text() == \
        "position < -0.53 and not (velocity >= 0.0) and velocity < 0.0"
    assert rule_region(HALF, "far_right").text() == "not (position < -0.53) and position > 0.4"


def test_rule_advice_refines_each_runs_knowledge_base_with_the_handed_rule():
    model = RuleAdvice(2, MC)
    states = mc_states([[-0.7, -0.01], [-0.7, -0.01]])
    entries = model.record(np.array([1]), states, np.array([0]), rules=[handed(HALF, "falling")])
    assert entries.tolist() == [1]
    look = model.lookup(states)
    assert look.value.tolist() == [-1, 0]
    assert look.entry.tolist() == [-1, 1]
    assert [r.name for r in model.kbs[1].rules] == ["falling"]
    assert model.kbs[1].rules[0].cases == ({"position": -0.7, "velocity": -0.01},)
    assert model.kbs[0].rules == ()
    # the rule generalises: another falling state on the left is covered
    assert model.lookup(mc_states([[-1.0, -0.03], [-1.0, -0.03]])).value.tolist() == [-1, 0]


def test_rule_entries_stay_stable_as_rules_are_added():
    model = RuleAdvice(1, MC)
    a = mc_states([[-0.7, -0.01]])
    b = mc_states([[-0.7, 0.01]])
    model.record(np.array([0]), a, np.array([0]), rules=[handed(HALF, "falling")])
    model.record(np.array([0]), b, np.array([2]), rules=[handed(HALF, "climbing")])
    assert model.lookup(a).entry.tolist() == [1]
    assert model.lookup(b).entry.tolist() == [2]
    assert model.describe_entry(0, 2) == "rule climbing"


def test_rule_advice_needs_a_rule():
    with pytest.raises(ConfigError, match="advice that comes with a rule"):
        RuleAdvice(1, MC).record(np.array([0]), mc_states([[0.0, 0.0]]), np.array([1]))


def test_conflicting_advice_wins_by_default_and_can_be_refused():
    wrong = HandedRule("position < 0.0", "push_left", name="everything_left")
    right = HandedRule("position < -0.3", "push_right", name="left_right")
    for mode, expect in (("exempt", 2), ("refuse", 0)):
        model = RuleAdvice(1, MC, on_conflict=mode)
        model.record(np.array([0]), mc_states([[-0.5, 0.0]]), np.array([0]), rules=[wrong])
        model.record(np.array([0]), mc_states([[-0.6, 0.0]]), np.array([2]), rules=[right])
        assert model.lookup(mc_states([[-0.5, 0.0]])).value.tolist() == [expect]


def test_advice_the_rules_already_give_changes_nothing():
    model = RuleAdvice(1, MC)
    states = mc_states([[-0.7, -0.01]])
    first = model.record(np.array([0]), states, np.array([0]), rules=[handed(HALF, "falling")])
    again = model.record(np.array([0]), states, np.array([0]), rules=[handed(HALF, "falling")])
    assert first.tolist() == again.tolist() and len(model.kbs[0].rules) == 1


def test_grouped_classification_equals_each_runs_own():
    rng = np.random.default_rng(3)
    model = RuleAdvice(3, MC)
    model.record(np.array([0, 2]), mc_states([[-0.7, -0.01], [0, 0], [-0.7, -0.01]]),
                 np.array([0, 0]), rules=[handed(HALF, "falling")] * 2)
    model.record(np.array([1]), mc_states([[0, 0], [0.5, 0.01], [0, 0]]), np.array([2]),
                 rules=[handed(HALF, "far_right")])
    for look, run, got in lookups_and_own_conclusions(model, rng, 20):
        assert look.value[run] == (MC.actions.index(got.action) if got.action else -1)


def lookups_and_own_conclusions(model, rng, batches):
    """For random mountain-car batches: the model's lookup, each run and that run's own
    ``classify`` of its row."""
    for _ in range(batches):
        rows = np.column_stack([rng.uniform(-1.2, 0.6, model.n_runs),
                                rng.uniform(-0.07, 0.07, model.n_runs)])
        look = model.lookup(mc_states(rows))
        for run in range(model.n_runs):
            yield look, run, model.kbs[run].classify({"position": rows[run, 0],
                                                      "velocity": rows[run, 1]})


def test_rule_tables_give_the_default_stop_rules_and_entries_of_each_run():
    # a default action at the root (entry 0), a stop rule under a rule (no advice), and runs
    # that learn different rules: the tables answer what each run's own tree concludes
    kb = rdr_advice.loads(
        "default do_nothing\n"
        "rule right: if position > 0.0 then push_right\n"
        "  except { rule calm: if velocity < 0.01 then none }\n", schema=MC)
    model = RuleAdvice(3, kb)
    model.record(np.array([1]), mc_states([[0, 0], [-0.7, -0.01], [0, 0]]), np.array([0]),
                 rules=[HandedRule("position < -0.5", "push_left", name="left")])
    serials = {run: {"right": 1, "calm": 2} for run in range(3)}
    serials[1]["left"] = 3
    rng = np.random.default_rng(5)
    seen = set()
    for look, run, got in lookups_and_own_conclusions(model, rng, 200):
        assert look.value[run] == (MC.actions.index(got.action) if got.action else -1)
        if got.action is None:
            assert look.entry[run] == -1
        else:
            assert look.entry[run] == (serials[run][got.rule] if got.rule else 0)
        seen.add(got.rule)
    assert seen == {None, "right", "calm", "left"}


def test_rule_models_take_informative_advice_only():
    with pytest.raises(ConfigError, match="informative advice only"):
        RuleAdvice(1, MC, advice_type="evaluative")


# -- broad --------------------------------------------------------------------------------
def test_broad_lookup_is_the_rules_answer_else_the_clusters_as_advice_arrives():
    # BroadAdvice.lookup against its specification, written with the two models' own lookups,
    # while rules and single-state advice arrive, for states from raw rows and from feature
    # columns
    rng = np.random.default_rng(11)
    runs = 4
    clusters = KMeansAdvice(runs, 5, 3, n_init=1)
    clusters.fit([ENC.normalize(np.column_stack([rng.uniform(-1.2, 0.6, 60),
                                                 rng.uniform(-0.07, 0.07, 60)]))
                  for _ in range(runs)], list(range(runs)))
    model = BroadAdvice(RuleAdvice(runs, MC), clusters)
    for step in range(60):
        rows = np.column_stack([rng.uniform(-1.2, 0.6, runs), rng.uniform(-0.07, 0.07, runs)])
        for states in (mc_states(rows),
                       States(runs, features={"position": rows[:, 0], "velocity": rows[:, 1]},
                              vector=ENC.normalize(rows))):
            look = model.lookup(states)
            by_rule, by_cluster = model.rules.lookup(states), clusters.lookup(states)
            ruled = by_rule.entry >= 0
            assert look.value.tolist() == np.where(ruled, by_rule.value,
                                                   by_cluster.value).tolist()
            assert look.entry.tolist() == np.where(ruled, by_rule.entry + clusters.n_entries,
                                                   by_cluster.entry).tolist()
            assert model.rule_covers(states).tolist() == ruled.tolist()
        states = mc_states(rows)
        model.lookup(states)
        run = int(rng.integers(runs))
        case = {"position": rows[run, 0], "velocity": rows[run, 1]}
        name = HALF.classify(case).rule
        if step % 3 == 0 and name is not None:  # a rule from the half knowledge base
            model.record(np.array([run]), states, np.array([MC.actions.index(HALF.rule(name).action)]),
                         rules=[handed(HALF, name)])
        else:  # single-state advice, for the clusters
            model.record(np.array([run]), states, np.array([int(rng.integers(3))]))
    assert sum(len(kb.rules) for kb in model.rules.kbs) > 0 and (clusters.advice >= 0).any()


def test_broad_advice_asks_rules_first_then_clusters():
    clusters = OnlineClusterAdvice(1, 3, radius=0.2)
    model = BroadAdvice(RuleAdvice(1, MC), clusters)
    falling = mc_states([[-0.7, -0.01]])
    right_side = mc_states([[0.3, 0.02]])
    model.record(np.array([0]), falling, np.array([0]), rules=[handed(HALF, "falling")])
    model.record(np.array([0]), right_side, np.array([2]))  # no rule: goes to the clusters
    assert len(model.rules.kbs[0].rules) == 1 and clusters.cluster_counts.tolist() == [1]
    assert model.lookup(falling).value.tolist() == [0]
    assert model.lookup(right_side).value.tolist() == [2]
    assert model.rule_covers(falling).tolist() == [True]
    assert model.rule_covers(right_side).tolist() == [False]
    assert model.lookup(falling).entry[0] >= clusters.n_entries  # rule ids come after clusters
    # a rule wins over a cluster where both answer
    near_cluster = mc_states([[0.3, 0.015]])
    model.record(np.array([0]), near_cluster, np.array([1]),
                 rules=[HandedRule("position > 0.2", "do_nothing", name="coast")])
    assert model.lookup(right_side).value.tolist() == [1]


def test_a_feature_too_narrow_to_scale_normalises_as_a_constant_without_warnings():
    import warnings

    from rdr_advice.advice import StateEncoder
    from rdr_advice.schema import Feature, FeatureSchema

    schema = FeatureSchema((Feature("x", "float", 0.0, 5e-324), Feature("y", "float", -1.0, 1.0)),
                           ("a", "b"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 1 / 5e-324 overflowed before
        encoder = StateEncoder(schema)
        scaled = encoder.normalize(np.array([[5e-324, 0.0], [0.0, 1.0]]))
    assert np.isfinite(scaled).all()
    assert scaled[:, 0].tolist() == [0.0, 0.0]  # constant
    assert scaled[:, 1].tolist() == [0.5, 1.0]
