"""The scenario model: validation errors name the field and index; the generator is seeded and ECTSP-shaped."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios._graph import find_cycle
from scenarios.scenario import Scenario, generate_scenario


def fields(**changes):
    """A valid 2-robot, 3-task, 2-capability scenario's fields, with ``changes`` applied."""
    base = {
        "agent_start_m": [[0.0, 0.0], [10.0, 0.0]],
        "agent_capabilities": [[True, False], [False, True]],
        "agent_speed_mps": [10.0, 5.0],
        "task_position_m": [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]],
        "task_duration_s": [10.0, 0.0, 20.0],
        "task_required_capability": [0, 1, 1],
    }
    return {**base, **changes}


def test_valid_scenario_is_read_only_and_typed() -> None:
    sc = Scenario(**fields())
    assert (sc.n_agents, sc.n_tasks, sc.n_capabilities) == (2, 3, 2)
    assert sc.agent_capabilities.dtype == bool and sc.task_required_capability.dtype == np.int64
    assert sc.capable().tolist() == [[True, False, False], [False, True, True]]
    with pytest.raises(ValueError):
        sc.task_duration_s[0] = 1.0
    assert sc == Scenario(**fields()) and sc != Scenario(**fields(task_duration_s=[10.0, 0.0, 21.0]))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"agent_start_m": [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]}, r"agent_start_m: expected shape"),
        ({"agent_start_m": np.zeros((0, 2))}, r"agent_start_m: expected shape"),
        ({"agent_start_m": [[0.0, 0.0], [np.nan, 0.0]]}, r"agent_start_m\[1\]: not a finite number"),
        ({"task_position_m": [[1.0, 1.0], [2.0, np.inf], [3.0, 3.0]]}, r"task_position_m\[1\]: not a finite"),
        ({"task_position_m": [1.0, 2.0, 3.0]}, r"task_position_m: expected a 2-D array"),
        ({"agent_capabilities": [[True, False]]}, r"agent_capabilities: expected shape \(2, k>=1\)"),
        ({"agent_capabilities": [[True, False], [False, False]]}, r"agent_capabilities\[1\]: robot 1 holds no"),
        ({"agent_capabilities": [[2, 0], [0, 1]]}, r"agent_capabilities: entries must be 0/1"),
        ({"agent_speed_mps": [10.0]}, r"agent_speed_mps: expected shape \(2,\)"),
        ({"agent_speed_mps": [10.0, 0.0]}, r"agent_speed_mps\[1\]: speed must be > 0"),
        ({"agent_speed_mps": [-1.0, 1.0]}, r"agent_speed_mps\[0\]: speed must be > 0"),
        ({"agent_speed_mps": [10.0, np.nan]}, r"agent_speed_mps\[1\]: not a finite number"),
        ({"task_duration_s": [10.0, -1.0, 0.0]}, r"task_duration_s\[1\]: duration must be >= 0"),
        ({"task_duration_s": [10.0, 1.0]}, r"task_duration_s: expected shape \(3,\)"),
        ({"task_duration_s": [10.0, 1.0, np.nan]}, r"task_duration_s\[2\]: not a finite number"),
        ({"task_required_capability": [0, 1, 2]}, r"task_required_capability\[2\]: capability 2 is not in 0..1"),
        ({"task_required_capability": [0, -1, 1]}, r"task_required_capability\[1\]: capability -1"),
        ({"task_required_capability": [0, 1.5, 1]}, r"task_required_capability: expected integers"),
        ({"task_required_capability": [0, 1]}, r"task_required_capability: expected shape \(3,\)"),
        ({"agent_capabilities": [[True, False, True], [True, False, False]]},
         r"task_required_capability\[1\]: no robot holds capability 1"),
        ({"route_end": "home"}, r"route_end: expected one of"),
        ({"route_end": "nearest_depot"}, r"depot_position_m: route_end='nearest_depot' needs at least one depot"),
        ({"depot_position_m": [[1.0, 2.0, 3.0]]}, r"depot_position_m: expected shape \(d, 2\)"),
        ({"precedence": [[0, 3]]}, r"precedence\[0\]: \(0, 3\): 3 is not a task id \(0..2\)"),
        ({"precedence": [[1, 1]]}, r"precedence\[0\]: \(1, 1\): a task cannot precede itself"),
        ({"precedence": [[1, 2], [1, 2]]}, r"precedence\[1\]: \(1, 2\): duplicate of precedence\[0\]"),
        ({"precedence": [[1, 2], [2, 1]]}, r"precedence: cycle 1 -> 2 -> 1"),
        ({"precedence": [[0, 1]]}, r"precedence: tasks 0, 1 must be done by one robot, but no robot holds all"),
        ({"precedence": [0, 1, 2]}, r"precedence: expected a 2-D array|precedence: expected shape \(K, 2\)"),
        ({"objective_weights": (1.0, -0.1)}, r"objective_weights: expected \(w_max, w_sum\) finite, >= 0"),
        ({"objective_weights": (1.0,)}, r"objective_weights: expected \(w_max, w_sum\)"),
        ({"objective_weights": "fastest"}, r"objective_weights: unknown objective 'fastest'"),
        ({"capability_labels": ("red",)}, r"capability_labels: expected 2 labels"),
    ],
)
def test_invalid_field_is_named(changes, message) -> None:
    with pytest.raises(ValueError, match=message):
        Scenario(**fields(**changes))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"agent_speed_mps": ["fast", "slow"]}, r"agent_speed_mps: cannot be read"),
        ({"agent_capabilities": [["a", "b"], ["c", "d"]]}, r"agent_capabilities: expected an \(m, k\) boolean"),
        ({"task_required_capability": ["a", "b", "c"]}, r"task_required_capability: expected integers"),
        ({"name": 3}, r"name: expected str"),
        ({"agent_start_m": [[0.0, 0.0], [1.0]]}, r"agent_start_m: cannot be read"),  # ragged lists
        ({"agent_capabilities": [[True, False], [True]]}, r"agent_capabilities: cannot be read"),
        ({"task_required_capability": [[0], [1, 1], [1]]}, r"task_required_capability: cannot be read"),
        ({"depot_position_m": [[0.0, 0.0], [1.0]]}, r"depot_position_m: cannot be read"),
        ({"precedence": [[0], [1, 1], [1]]}, r"precedence: cannot be read"),
        ({"objective_weights": ("a", "b")}, r"objective_weights: expected \(w_max, w_sum\) numbers"),
    ],
)
def test_wrong_type_is_named(changes, message) -> None:
    with pytest.raises(TypeError, match=message):
        Scenario(**fields(**changes))


def test_zero_tasks_is_a_valid_scenario() -> None:
    sc = Scenario(**fields(task_position_m=np.zeros((0, 2)), task_duration_s=[], task_required_capability=[]))
    assert sc.n_tasks == 0


def test_with_route_end_copies() -> None:
    sc = Scenario(**fields(depot_position_m=[[5.0, 5.0]]))
    closed = sc.with_route_end("nearest_depot")
    assert closed.route_end == "nearest_depot" and sc.route_end == "open"
    assert np.array_equal(closed.task_position_m, sc.task_position_m)


def test_generator_is_deterministic_and_seed_sensitive() -> None:
    a = generate_scenario(30, 5, seed=7)
    assert a == generate_scenario(30, 5, seed=7)
    assert a == generate_scenario(30, 5, seed=np.random.default_rng(7))
    assert a != generate_scenario(30, 5, seed=8)


def test_generator_defaults_mirror_the_ectsp_instances() -> None:
    sc = generate_scenario(2000, 200, seed=1)
    assert sc.n_capabilities == 3 and sc.route_end == "open"
    for arr in (sc.agent_start_m, sc.task_position_m):
        assert arr.min() >= 0.0 and arr.max() <= 222_600.0
        assert arr.max() > 0.95 * 222_600.0 and arr.min() < 0.05 * 222_600.0  # spread over the whole square
    dur = sc.task_duration_s
    assert np.array_equal(dur, np.round(dur)) and dur.min() >= 10 and dur.max() <= 999
    assert dur.min() < 20 and dur.max() > 990
    held = sc.agent_capabilities.sum(axis=1)
    assert held.min() == 1 and held.max() == 2
    assert np.all(sc.agent_speed_mps == 10.0)
    assert set(sc.task_required_capability.tolist()) == {0, 1, 2}


def test_generator_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="n_agents"):
        generate_scenario(5, 0)
    with pytest.raises(ValueError, match="n_tasks"):
        generate_scenario(-1, 3)
    with pytest.raises(ValueError, match="n_capabilities"):
        generate_scenario(5, 3, 0)
    with pytest.raises(TypeError, match="n_tasks"):
        generate_scenario(5.0, 3)
    with pytest.raises(ValueError, match="min_holders"):
        generate_scenario(5, 2, 3, min_holders=2)  # 2 robots x 2 capabilities < 3 capabilities x 2 holders


@settings(max_examples=60, deadline=None)
@given(
    n_tasks=st.integers(0, 40),
    n_agents=st.integers(1, 12),
    n_capabilities=st.integers(1, 5),
    low=st.integers(1, 3),
    extra=st.integers(0, 2),
    min_holders=st.integers(1, 4),
    seed=st.integers(0, 2**32 - 1),
)
def test_generator_invariants(n_tasks, n_agents, n_capabilities, low, extra, min_holders, seed) -> None:
    high = low + extra
    cap_high = min(high, n_capabilities)
    holders = min(min_holders, n_agents)
    kwargs = {"capabilities_per_agent": (low, high), "min_holders": min_holders}
    if holders * n_capabilities > n_agents * cap_high:
        with pytest.raises(ValueError, match="min_holders"):
            generate_scenario(n_tasks, n_agents, n_capabilities, seed=seed, **kwargs)
        return
    sc = generate_scenario(n_tasks, n_agents, n_capabilities, seed=seed, **kwargs)
    assert (sc.n_tasks, sc.n_agents, sc.n_capabilities) == (n_tasks, n_agents, n_capabilities)
    per_agent = sc.agent_capabilities.sum(axis=1)
    assert per_agent.min() >= min(low, cap_high) and per_agent.max() <= cap_high
    assert sc.agent_capabilities.sum(axis=0).min() >= holders  # the min_holders guarantee
    assert np.all((sc.task_required_capability >= 0) & (sc.task_required_capability < n_capabilities))
    assert sc == generate_scenario(n_tasks, n_agents, n_capabilities, seed=seed, **kwargs)


def test_precedence_groups_and_objective_presets() -> None:
    sc = Scenario(**fields(precedence=[[2, 1]], objective_weights="ectsp"))
    assert sc.precedence.tolist() == [[2, 1]] and sc.precedence_groups() == [[2, 1]]
    assert sc.objective_weights == (1.0, 0.1) and Scenario(**fields()).objective_weights == (1.0, 0.0)
    assert sc != Scenario(**fields(objective_weights="ectsp"))
    tree = Scenario(**fields(task_required_capability=[1, 1, 1], precedence=[[0, 2], [1, 2]]))
    assert tree.precedence_groups() == [[0, 1, 2]]


@settings(max_examples=40, deadline=None)
@given(n_tasks=st.integers(2, 40), n_agents=st.integers(2, 6), seed=st.integers(0, 2**32 - 1),
       share=st.floats(0.0, 0.45))
def test_generated_precedence_forms_doable_chains(n_tasks, n_agents, seed, share) -> None:
    plain = generate_scenario(n_tasks, n_agents, seed=seed, min_holders=1)
    try:
        sc = generate_scenario(n_tasks, n_agents, seed=seed, min_holders=1, precedence_pairs=share)
    except ValueError as exc:  # too few colour-compatible chain ends: reported, never silently fewer
        assert "precedence_pairs: could only draw" in str(exc)
        return
    assert sc.precedence.shape == (round(share * n_tasks), 2)
    assert sc.with_(precedence=np.zeros((0, 2), np.int64), name=plain.name) == plain  # same draws otherwise
    assert len(set(sc.precedence[:, 0].tolist())) == len(sc.precedence)  # one successor per task
    assert len(set(sc.precedence[:, 1].tolist())) == len(sc.precedence)  # one predecessor per task
    for group in sc.precedence_groups():  # validated already; restated: some robot does each chain alone
        assert sc.agent_capabilities[:, np.unique(sc.task_required_capability[group])].all(axis=1).any()


def test_generator_rejects_bad_precedence_counts() -> None:
    with pytest.raises(ValueError, match=r"precedence_pairs: expected 0..4 pairs"):
        generate_scenario(5, 3, precedence_pairs=5)
    with pytest.raises(ValueError, match=r"precedence_pairs: a fraction must be in \[0, 1\)"):
        generate_scenario(5, 3, precedence_pairs=1.5)
    with pytest.raises(TypeError, match="precedence_pairs"):
        generate_scenario(5, 3, precedence_pairs="3")


def _has_cycle(edges: list[tuple[int, int, int]]) -> bool:
    """Brute force: strip nodes without successors until none is left (acyclic) or none can go (a cycle)."""
    left = list(edges)
    while True:
        sinks = {j for _, j, _ in left} - {i for i, _, _ in left}
        if not left:
            return False
        if not sinks:
            return True
        left = [e for e in left if e[1] not in sinks]


@settings(max_examples=300, deadline=None)
@given(edges=st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6), st.integers(0, 2)), max_size=14))
def test_find_cycle_agrees_with_brute_force(edges) -> None:
    succ: dict[int, list[tuple[int, int]]] = {}
    for i, j, label in edges:
        succ.setdefault(i, []).append((j, label))
    cycle = find_cycle(succ)
    assert (cycle is not None) == _has_cycle(edges)
    if cycle is not None:  # a real cycle: distinct nodes, each entry's edge (with its label) leads to the next
        nodes = [t for t, _ in cycle]
        assert len(set(nodes)) == len(nodes) >= 1
        for (t, label), u in zip(cycle, nodes[1:] + nodes[:1]):
            assert (u, label) in succ[t]
    assert find_cycle(succ) == cycle  # deterministic
