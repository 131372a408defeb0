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
