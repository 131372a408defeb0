"""Synchronized tasks in the mission (glocal_env.sync): waiting, deadlock-free execution, slot repair, the tick
reference, the observation and the env."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from glocal_env import sync
from glocal_env.config import MissionConfig
from glocal_env.mission import Mission
from scenarios.scenario import generate_scenario
from tests.tick_reference import run_reference


def minmax(r, views, state):
    """Earliest finish after taking the task (the min-max auction's rule) among eligible robots."""
    return np.where(r.capable, 1.0 / (1.0 + np.maximum(views.finish_after_rel_s, 0.0) / 1e4), -1.0)


def nearest(r, views, state):
    return np.where(r.capable, 1.0 / (1.0 + views.distance_m / 1e4), -1.0)


def decline(r, views, state):
    return np.full(r.capable.shape[0], -1.0)


def scrambled(r, views, state):
    return np.sin(r.task * 7.3 + np.arange(r.capable.shape[0]) * 2.1 + r.tasks_left)


POLICIES = {"minmax": minmax, "nearest": nearest, "decline": decline, "scrambled": scrambled}


def run(config: MissionConfig, seed: int, bid_fn=minmax, negotiate: bool = True) -> Mission:
    mission = Mission(config, seed, negotiate=negotiate)
    steps = 0
    while not mission.done:
        mission.resolve(bid_fn(mission.pending, mission.views(), mission.state))
        steps += 1
        assert steps < 10_000
    return mission


def sync_scenario(n: int, m: int, seed: int, fraction: float = 0.3, k_max: int = 3, **kw):
    return generate_scenario(n, m, 2, seed=seed, area_m=50_000.0, min_holders=min(m, k_max + 2), sync_fraction=fraction,
                             max_robots_per_task=k_max, **kw)


def check_served(mission: Mission) -> None:
    """Every released task done; every synchronized task's first completions are k capable robots that started
    together at a logged start (and were live then); no robot is left waiting."""
    sc, stt = mission.scenario, mission.state
    assert stt.task_done[stt.task_released].all()
    assert not stt.executing().any()
    kr = sc.task_robots_required
    capable = sc.capable()
    starts: dict[int, list[tuple[float, tuple[int, ...]]]] = {}
    for t, kind, d in stt.events:
        if kind == "sync_start":
            starts.setdefault(d["task"], []).append((t, d["robots"]))
    failed_at = {a: t for a, t in stt.failures}
    for j in np.flatnonzero(kr > 1).tolist():
        assert j in starts, f"task {j} never started"
        first = [(a, t) for task, a, t in stt.completions if task == j]
        assert first, f"task {j} never completed"
        # the start its first completion ends (earlier ones were aborted by a partner's failure)
        t0, robots = [s for s in starts[j] if s[0] <= first[0][1] - sc.task_duration_s[j] + 1e-6][-1]
        assert len(set(robots)) == kr[j]
        assert all(capable[a, j] for a in robots)
        assert all(failed_at.get(a, math.inf) >= t0 for a in robots)
        assert first[0][0] in robots
    single = [(task, a) for task, a, _ in stt.completions if kr[task] == 1]
    assert all(capable[a, j] for j, a in single)


def test_waiting_without_failures_matches_the_evaluator():
    sc = sync_scenario(20, 5, seed=3)
    assert sc.has_sync
    cfg = MissionConfig(scenario=sc, n_failures=0, planner="greedy")
    mission = run(cfg, 0)
    check_served(mission)
    assert mission.makespan_s == pytest.approx(mission.initial.makespan_s, rel=1e-9)
    assert any(kind == "sync_start" for _, kind, _ in mission.state.events)


def test_waiting_is_reported_in_the_fsm():
    sc = sync_scenario(20, 5, seed=3)
    mission = Mission(MissionConfig(scenario=sc, n_failures=0, planner="greedy"), 0)
    # re-run the motion step by step and look for a robot waiting for a partner
    m2 = Mission(MissionConfig(scenario=sc, n_failures=0, planner="greedy", tick_s=1.0), 0)
    st0 = m2.initial
    from glocal_env import dynamics

    state = dynamics.initial_state(m2.static, st0.routes, st0.finish_times_s)
    seen = set()
    for t in np.linspace(0, mission.makespan_s, 400):
        dynamics.advance(state, m2.static, float(t))
        seen |= set(state.fsm(False))
    assert "waiting" in seen


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 18), m=st.integers(4, 7), f=st.integers(0, 3),
       stops=st.integers(0, 2), partial=st.integers(0, 2), policy=st.sampled_from(sorted(POLICIES)),
       delay=st.integers(0, 3), loss=st.sampled_from([0.0, 0.3]), insertion=st.sampled_from(["cheapest", "append"]),
       replan=st.sampled_from(["blocking", "background"]), negotiate=st.booleans())
def test_never_deadlocks_and_serves_with_k_robots(seed, n, m, f, stops, partial, policy, delay, loss, insertion,
                                                  replan, negotiate):
    sc = sync_scenario(n, m, seed)
    dist = tuple(f"{kind}:{c}" for kind, c in (("temporary", stops), ("partial", partial)) if c)
    cfg = MissionConfig(scenario=sc, n_failures=f, disturbances=dist, planner="greedy", comm_delay_ticks=delay,
                        comm_loss_prob=loss, reply_loss_prob=loss, insertion=insertion, replan=replan)
    mission = run(cfg, seed, POLICIES[policy], negotiate=negotiate)
    check_served(mission)
    res = mission.result()
    assert res.local_repairs + res.planner_calls == res.disturbances_injected


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 14), m=st.integers(4, 6), f=st.integers(0, 3),
       stops=st.integers(0, 2), policy=st.sampled_from(sorted(POLICIES)), delay=st.integers(0, 2))
def test_tick_reference_agrees(seed, n, m, f, stops, policy, delay):
    sc = sync_scenario(n, m, seed)
    dist = (f"temporary:{stops}",) if stops else ()
    cfg = MissionConfig(scenario=sc, n_failures=f, disturbances=dist, planner="greedy", comm_delay_ticks=delay,
                        tick_s=100.0, planner_latency_s=300.0)
    mission = run(cfg, seed, POLICIES[policy])
    ref, counts = run_reference(cfg, seed, POLICIES[policy])
    got, want = mission.state.completions, ref.completions
    assert [(j, a) for j, a, _ in got] == [(j, a) for j, a, _ in want]
    np.testing.assert_allclose([t for *_, t in got], [t for *_, t in want], rtol=1e-9, atol=1e-6)
    assert [a for a, _ in mission.state.failures] == [a for a, _ in ref.failures]
    res = mission.result()
    assert res.makespan_s == pytest.approx(counts["makespan_s"], rel=1e-9)
    for key in ("planner_calls", "local_repairs", "failures_not_injected", "rounds", "rounds_failed"):
        assert getattr(res, key) == counts[key], key


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 16), m=st.integers(4, 6), f=st.integers(1, 3),
       stops=st.integers(0, 2), policy=st.sampled_from(sorted(POLICIES)), negotiate=st.booleans())
def test_background_and_planner_only(seed, n, m, f, stops, policy, negotiate):
    sc = sync_scenario(n, m, seed)
    dist = (f"temporary:{stops}",) if stops else ()
    cfg = MissionConfig(scenario=sc, n_failures=f, disturbances=dist, planner="greedy", replan="background")
    mission = run(cfg, seed, POLICIES[policy], negotiate=negotiate)
    check_served(mission)
    res = mission.result()
    assert res.plans_requested == res.plans_adopted + res.plans_rejected + res.plans_discarded
    if not negotiate:
        assert res.rounds == 0 and res.planner_calls == res.disturbances_injected


def test_planner_only_blocking_replans_every_failure():
    sc = sync_scenario(16, 5, seed=11)
    cfg = MissionConfig(scenario=sc, n_failures=2, planner="greedy")
    mission = run(cfg, 1, negotiate=False)
    check_served(mission)
    res = mission.result()
    assert res.rounds == 0 and res.planner_calls == res.failures_injected > 0


def _slot_rounds(seeds, config_of):
    """Yield (mission, round, views) of every round on a synchronized task over missions of ``seeds``."""
    for seed in seeds:
        mission = Mission(config_of(seed), seed)
        while not mission.done:
            r, v = mission.pending, mission.views()
            if mission.scenario.task_robots_required[r.task] > 1:
                yield mission, r, v
            mission.resolve(minmax(r, v, mission.state))


def test_partner_failure_renegotiates_the_slot():
    def config_of(seed):
        return MissionConfig(scenario=sync_scenario(16, 6, seed, fraction=0.4), n_failures=3, planner="greedy")

    seen_waiting = rounds = 0
    for mission, r, v in _slot_rounds(range(40), config_of):
        rounds += 1
        st_ = mission.state
        held = sync.holders_of(st_, r.task)
        if r.failed_robot >= 0:
            held[r.failed_robot] = False
        assert not (r.capable & held).any()  # a robot holding the task cannot take a second slot
        assert v.arrival_rel_s is not None and (v.arrival_rel_s[r.capable] >= 0).all()
        live_holders = int(held.sum())
        assert live_holders < mission.scenario.task_robots_required[r.task]
        seen_waiting += int((st_.agent_waiting == r.task).any())
        before = st_.routes
        winner = int(np.argmax(np.where(r.capable & r.replies_seen, minmax(r, v, st_), -np.inf)))
        if r.capable[winner] and r.replies_seen[winner]:
            # the winner's insertion keeps the team's orders deadlock-free
            from planners.sync import deadlock_cycle

            routes = [list(x) for x in before]
            routes[winner].insert(int(v.insert_at[winner]), r.task)
            assert deadlock_cycle(routes) is None
        if rounds > 60:
            break
    assert rounds > 5
    assert seen_waiting > 0  # some partner was already waiting at the task when its slot was negotiated


def test_no_taker_calls_the_planner():
    def config_of(seed):
        return MissionConfig(scenario=sync_scenario(16, 6, seed, fraction=0.4), n_failures=2, planner="greedy")

    for seed in range(20):
        mission = run(config_of(seed), seed, decline)
        res = mission.result()
        assert res.rounds_failed == res.planner_calls
        check_served(mission)


def test_failure_needs_k_capable_robots_left():
    """A failure is injected only if every unfinished task keeps k capable live robots."""
    for seed in range(15):
        sc = sync_scenario(12, 4, seed, fraction=0.5, k_max=3)
        mission = run(MissionConfig(scenario=sc, n_failures=3, planner="greedy"), seed)
        stt = mission.state
        caps = sc.capable() & stt.agent_alive[:, None]
        for j in np.flatnonzero(~stt.task_done).tolist():
            assert caps[:, j].sum() >= sc.task_robots_required[j]
        check_served(mission)


def test_observation_columns():
    from glocal_env.observation import (
        FEATURES,
        SYNC_FEATURES,
        TASK_COLUMNS,
        bounds,
        dict_obs,
        vector_obs,
    )

    start = FEATURES.index("hazard") + 1  # appended after hazard, before failures_to_come
    assert FEATURES[start:start + len(SYNC_FEATURES)] == SYNC_FEATURES
    cfg = MissionConfig(scenario=sync_scenario(16, 6, 5, fraction=0.4), n_failures=3, planner="greedy")
    low, high = bounds(FEATURES, 6)
    checked = 0
    for mission, r, v in _slot_rounds(range(10), lambda s: cfg):
        obs = vector_obs(mission)
        live = mission.state.agent_alive
        assert (obs >= low).all() and (obs <= high).all()
        k = mission.scenario.task_robots_required[r.task]
        np.testing.assert_allclose(obs[live, FEATURES.index("task_partners")], (k - 1) / 6, rtol=1e-6)
        assert (obs[~live] == 0).all()
        np.testing.assert_allclose(obs[live, FEATURES.index("slot_arrival")],
                                   np.clip(v.arrival_rel_s[live] / mission.initial.makespan_s, 0, 10), rtol=1e-5,
                                   atol=1e-7)
        p = sync.project(mission.state, mission.static)
        np.testing.assert_allclose(obs[live, FEATURES.index("own_wait")],
                                   np.clip(p.wait_s[live] / mission.initial.makespan_s, 0, 10), rtol=1e-5, atol=1e-7)
        table = dict_obs(mission, obs)
        i = int(np.flatnonzero(live)[0])
        np.testing.assert_allclose(table[i]["tasks"][:, TASK_COLUMNS.index("partners_required")],
                                   (mission.scenario.task_robots_required - 1) / 6, rtol=1e-6)
        checked += 1
        if checked > 10:
            break
    assert checked


def test_observation_without_sync_is_unchanged():
    """Scenarios without synchronized tasks: the new columns are 0."""
    from glocal_env.observation import FEATURES, SYNC_FEATURES, vector_obs

    cfg = MissionConfig(n_tasks=20, n_agents=5, n_failures=2, planner="greedy")
    mission = Mission(cfg, 3)
    assert mission.static.robots_required is None and mission.state.agent_waiting is None
    obs = vector_obs(mission)
    live = mission.state.agent_alive
    assert obs[live, :FEATURES.index(SYNC_FEATURES[0])].any()
    for name in SYNC_FEATURES:
        assert (obs[:, FEATURES.index(name)] == 0).all()


def test_config_refuses_planners_without_sync_and_precedence_with_sync():
    with pytest.raises(ValueError, match="planner: 'ga' does not plan synchronized tasks"):
        MissionConfig(sync_fraction=0.2)
    with pytest.raises(ValueError, match="sync_fraction"):
        MissionConfig(sync_fraction=1.5, planner="greedy")
    with pytest.raises(ValueError, match="max_robots_per_task"):
        MissionConfig(sync_fraction=0.2, max_robots_per_task=1, planner="greedy")
    sc = generate_scenario(12, 5, 2, seed=1, min_holders=4, sync_fraction=0.2, max_robots_per_task=3,
                           precedence_pairs=2)
    with pytest.raises(ValueError, match="synchronized tasks and precedence"):
        Mission(MissionConfig(scenario=sc, planner="greedy"), 0)


ENV_KW = dict(n_tasks=12, n_agents=5, n_failures=2, planner="greedy", sync_fraction=0.3, max_robots_per_task=3)


@pytest.mark.parametrize("obs_mode", ["vector", "dict"])
def test_pettingzoo_api_on_synchronized_scenarios(obs_mode):
    from pettingzoo.test import parallel_api_test

    import glocal_env

    parallel_api_test(glocal_env.parallel_env(obs_mode=obs_mode, **ENV_KW), num_cycles=100)


def test_env_reports_waiting_and_plays_to_the_end():
    import glocal_env
    from glocal_env.glocal_v0 import FSM_STATE_CODES
    from policies.episode import run_episode
    from policies.registry import make_policy

    assert FSM_STATE_CODES[:6] == ("idle", "interact", "execute", "interact_execute", "stopped", "failed")
    assert FSM_STATE_CODES[-1] == "waiting"
    env = glocal_env.parallel_env(info_mode="numeric", **ENV_KW)
    for seed in range(4):
        for name in ("glocal", "minmax-auction", "planner-only"):
            res = run_episode(env, make_policy(name), seed=seed)
            assert res.tasks_completed == 12
            check_served(env.unwrapped.mission)


def test_learned_checkpoint_reads_its_columns_on_synchronized_scenarios():
    pytest.importorskip("stable_baselines3")
    import glocal_env
    from policies.episode import run_episode
    from policies.registry import make_policy

    env = glocal_env.parallel_env(**ENV_KW)
    res = run_episode(env, make_policy("learned"), seed=1)
    assert res.tasks_completed == 12


def test_a_stop_delays_the_partners():
    """A holder stopped before a synchronized start delays it for every partner (projected and executed)."""
    from glocal_env import dynamics

    sc = sync_scenario(20, 5, seed=3)
    mission = Mission(MissionConfig(scenario=sc, n_failures=0, planner="greedy"), 0)
    state = dynamics.initial_state(mission.static, mission.initial.routes, mission.initial.finish_times_s)
    before = sync.project(state, mission.static)
    first = min(before.start_s, key=before.start_s.get)
    holders = np.flatnonzero(sync.holders_of(state, first)).tolist()
    late = max(holders, key=lambda a: before.arrival_s[a][first])  # the partner the others wait for
    stop_s = 500.0
    dynamics.stop_robot(state, late, stop_s)
    after = sync.project(state, mission.static)
    assert after.start_s[first] >= before.start_s[first] + stop_s - before.wait_s[late] - 1e-6
    assert after.start_s[first] > before.start_s[first]
    for a in holders:
        if a != late:
            assert after.wait_s[a] > before.wait_s[a]
    dynamics.advance(state, mission.static, math.inf)
    starts = {d["task"]: t for t, kind, d in state.events if kind == "sync_start"}
    assert starts[first] == pytest.approx(after.start_s[first], rel=1e-12)
    # every robot stopped alike: every start moves by exactly the stop
    state = dynamics.initial_state(mission.static, mission.initial.routes, mission.initial.finish_times_s)
    for a in range(sc.n_agents):
        dynamics.stop_robot(state, a, stop_s)
    shifted = sync.project(state, mission.static)
    for j, t in before.start_s.items():
        assert shifted.start_s[j] == pytest.approx(t + stop_s, rel=1e-12)


def test_a_joint_service_is_one_execution():
    sc = sync_scenario(20, 5, seed=3)
    mission = run(MissionConfig(scenario=sc, n_failures=0, planner="greedy"), 0)
    assert len(mission.state.completions) > sc.n_tasks  # k completions per synchronized task
    assert mission.result().repeated_tasks == 0


def test_clone_of_a_synchronized_mission_ends_alike():
    sc = sync_scenario(16, 6, seed=2, fraction=0.4)
    mission = Mission(MissionConfig(scenario=sc, n_failures=3, planner="greedy"), 2)
    assert not mission.done
    copy = mission.clone()
    for m in (mission, copy):
        while not m.done:
            m.resolve(minmax(m.pending, m.views(), m.state))
    assert copy.result() == mission.result()
    assert copy.state.events == mission.state.events
