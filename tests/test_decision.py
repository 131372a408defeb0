"""The decision features: repair estimate, re-plan preview and cost, against what the mission then does."""

from __future__ import annotations

import numpy as np
import pytest

import glocal_env
from glocal_env.config import MissionConfig
from glocal_env.mission import Mission
from glocal_env.observation import DECISION_FEATURES, FEATURES, vector_obs
from tests.test_background import minmax
from tests.test_mission import decline, small


@pytest.mark.parametrize("insertion", ["cheapest", "append"])
def test_repair_estimate_is_the_makespan_the_minmax_auction_then_makes(insertion):
    """One failure, min-max bids seen by everyone: the mission's makespan is the estimate at the first round."""
    for seed in range(8):
        m = Mission(small(seed, n_failures=1, reply_model="all", insertion=insertion), seed)
        if m.pending is None:
            continue
        repair_s, _ = m.estimates()
        while not m.done:
            m.resolve(minmax(m.pending, m.views(), m.state))
        assert m.result().makespan_s == pytest.approx(repair_s, rel=1e-9)


def test_preview_plus_cost_is_the_greedy_planners_blocking_replan():
    """With the greedy planner, a blocking re-plan ends exactly at preview + cost (one failure)."""
    for seed in range(8):
        m = Mission(small(seed, n_failures=1, planner_latency_s=321.0), seed)
        if m.pending is None:
            continue
        _, preview_s = m.estimates()
        assert m.replan_cost_s() == 321.0
        m.resolve(decline(m.pending, None, m.state))
        assert m.done and m.result().makespan_s == pytest.approx(preview_s + 321.0, rel=1e-9)


def test_decision_features_are_bounded_shared_and_zero_for_failed_robots():
    cols = [FEATURES.index(name) for name in DECISION_FEATURES]
    for replan in ("blocking", "background"):
        env = glocal_env.parallel_env(n_tasks=40, n_agents=6, n_failures=3, planner="greedy", replan=replan,
                                      planner_latency_s=500.0)
        space = env.observation_space("robot_0")
        obs, _ = env.reset(seed=2)
        seen = 0
        while env.agents:
            mission = env.unwrapped.mission
            if mission.pending is not None:
                matrix = vector_obs(mission)
                live = mission.state.agent_alive
                assert np.all(matrix[~live] == 0)
                rows = matrix[live][:, cols]
                assert np.all(rows == rows[0]), "team-level features are the same for every robot"
                T = mission.initial.makespan_s
                assert rows[0, 0] == pytest.approx(500.0 / T, rel=1e-6)
                assert rows[0, 3] == (replan == "background")
                assert rows[0, 4] == pytest.approx(1.0)  # the greedy planner against itself
                repair_s, preview_s = mission.estimates()
                assert rows[0, 1] == pytest.approx((repair_s - mission.state.time_s) / T, rel=1e-5)
                assert rows[0, 2] == pytest.approx((preview_s - mission.state.time_s) / T, rel=1e-5)
                seen += 1
            for a in env.agents:
                assert space.contains(obs[a])
            obs, *_ = env.step({a: np.array([0.5], np.float32) for a in env.agents})
        assert seen


def test_estimates_need_a_pending_round():
    m = Mission(MissionConfig(n_tasks=10, n_agents=3, n_failures=0, planner="greedy"), 0)
    with pytest.raises(RuntimeError, match="estimates"):
        m.estimates()


# --------------------------------------------------------------------------- the adaptive policy


def test_adaptive_rule_on_synthetic_observations():
    from policies import AdaptivePolicy, feature_index

    policy = AdaptivePolicy()
    obs = np.zeros((3, len(FEATURES)))
    obs[:, feature_index("has_capability")] = 1.0
    cols = {name: feature_index(name) for name in DECISION_FEATURES}

    def team(cost, repair, preview, ratio=1.0, background=0.0):
        o = obs.copy()
        o[:2, cols["replan_cost"]], o[:2, cols["repair_makespan"]] = cost, repair
        o[:2, cols["replan_makespan"]], o[:2, cols["planner_ratio"]] = preview, ratio
        o[:2, cols["background_replan"]] = background
        o[2] = 0.0  # a robot that has just failed observes zeros
        return o

    assert (policy.act({f"r{i}": row for i, row in enumerate(team(0.1, 1.0, 0.8))})["r0"] == -1).all()
    assert policy.calls_planner(team(0.1, 1.0, 0.8)) and not policy.calls_planner(team(0.3, 1.0, 0.8))
    assert not policy.calls_planner(team(0.1, 1.0, 0.8, ratio=1.2))  # a planner worse than greedy
    assert not policy.calls_planner(team(0.0, 1.0, 0.5, background=1.0))  # background: repair and plan (both)
    assert AdaptivePolicy(margin=0.2).calls_planner(team(0.0, 1.0, 0.79)) is True
    assert AdaptivePolicy(margin=0.2).calls_planner(team(0.0, 1.0, 0.81)) is False
    bids = policy.bids(team(0.3, 1.0, 0.8))
    assert (bids[:2] > 0).all()  # the min-max auction's bids
    with pytest.raises(ValueError, match="margin"):
        AdaptivePolicy(margin=1.0)


@pytest.mark.parametrize("latency", [0.0, 600.0, 5000.0])
def test_adaptive_takes_the_better_of_repair_and_replan_with_the_greedy_planner(latency):
    """One failure, every reply seen, the greedy planner (planner_ratio = 1, preview exact): adaptive's makespan
    is exactly the smaller of the min-max repair's and the blocking re-plan's."""
    from policies import make_policy, run_episode

    chose = set()
    for seed in range(10):
        env = glocal_env.parallel_env(config=small(seed, n_failures=1, reply_model="all", planner_latency_s=latency))
        got = run_episode(env, make_policy("adaptive"), seed=seed)
        repair = run_episode(env, make_policy("minmax-auction"), seed=seed).makespan_s
        replan = run_episode(env, make_policy("planner-only"), seed=seed).makespan_s
        assert got.makespan_s == pytest.approx(min(repair, replan), rel=1e-9)
        chose.add(got.planner_calls)
    if latency == 0.0:
        assert chose == {0, 1}, "both choices occur"
