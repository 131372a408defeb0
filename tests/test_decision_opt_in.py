"""The decision features are opt-in: the default observation path never computes their estimates.

A cheap regression guard for "a new feature must not slow the paths that do not use it"
(counters, not timings; the speed itself is measured by ``benchmarks/bench_env.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

import glocal_env
from glocal_env import decision
from glocal_env.mission import Mission
from glocal_env.observation import DECISION_FEATURES, FEATURES, vector_obs
from policies import AdaptivePolicy, MinMaxAuctionPolicy, make_policy, run_episode
from tests.test_mission import small

_COLS = [FEATURES.index(name) for name in DECISION_FEATURES]


@pytest.fixture
def calls(monkeypatch):
    """Counts the decision estimates and the greedy plans they make."""
    counts = {"estimates": 0, "planner_ratio": 0, "preview": 0, "repair": 0}

    def counting(name, fn):
        def wrapper(*args, **kwargs):
            counts[name] += 1
            return fn(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(Mission, "estimates", counting("estimates", Mission.estimates))
    monkeypatch.setattr(Mission, "planner_ratio", counting("planner_ratio", Mission.planner_ratio))
    monkeypatch.setattr(decision, "replan_preview_s", counting("preview", decision.replan_preview_s))
    monkeypatch.setattr(decision, "repair_estimate_s", counting("repair", decision.repair_estimate_s))
    return counts


@pytest.mark.parametrize("obs_mode", ["vector", "dict"])
def test_default_env_never_computes_the_decision_estimates(calls, obs_mode):
    env = glocal_env.parallel_env(config=small(1, n_failures=2), obs_mode=obs_mode)
    assert env.decision_features is False
    space = env.observation_space("robot_0")
    obs, _ = env.reset(seed=1)
    rounds = 0
    while env.agents:
        for a in env.agents:
            assert space.contains(obs[a])
            feats = obs[a] if obs_mode == "vector" else obs[a]["features"]
            assert not feats[_COLS].any()
        rounds += env.unwrapped.mission.pending is not None
        obs, *_ = env.step(MinMaxAuctionPolicy().act({a: (o if obs_mode == "vector" else o["features"])
                                                      for a, o in obs.items() if a in env.agents}))
    assert rounds > 0
    assert calls == {"estimates": 0, "planner_ratio": 0, "preview": 0, "repair": 0}


def test_opt_in_env_gives_the_full_decision_features(calls):
    env = glocal_env.parallel_env(config=small(1, n_failures=2), decision_features=True)
    obs, _ = env.reset(seed=1)
    seen = 0
    while env.agents:
        mission = env.unwrapped.mission
        if mission.pending is not None:
            live = [a for a in env.agents if mission.state.agent_alive[env.unwrapped.agent_name_mapping[a]]]
            full = vector_obs(mission)  # the function's default: every feature
            for a in live:
                np.testing.assert_array_equal(obs[a], full[env.unwrapped.agent_name_mapping[a]])
                assert obs[a][FEATURES.index("planner_ratio")] > 0
            seen += 1
        obs, *_ = env.step({a: np.array([0.5], np.float32) for a in env.agents})
    assert seen and calls["estimates"] > 0 and calls["preview"] > 0


def test_run_episode_turns_them_on_for_the_adaptive_policy():
    """The adaptive policy declares it reads them; run_episode switches a default env, with the same result."""
    assert AdaptivePolicy.decision_features and not make_policy("glocal").decision_features
    for seed in range(3):
        default = glocal_env.parallel_env(config=small(seed, n_failures=1, reply_model="all", planner_latency_s=0.0))
        opted = glocal_env.parallel_env(config=small(seed, n_failures=1, reply_model="all", planner_latency_s=0.0),
                                        decision_features=True)
        got = run_episode(default, AdaptivePolicy(), seed=seed)
        assert default.decision_features is True
        assert got == run_episode(opted, AdaptivePolicy(), seed=seed)


def test_adaptive_policy_refuses_observations_without_them():
    env = glocal_env.parallel_env(config=small(1, n_failures=2))
    obs, _ = env.reset(seed=1)
    assert env.unwrapped.mission.pending is not None
    with pytest.raises(ValueError, match="decision_features=True"):
        AdaptivePolicy().act({a: obs[a] for a in env.agents})


def test_decision_features_argument_is_checked():
    with pytest.raises(TypeError, match="decision_features"):
        glocal_env.parallel_env(n_tasks=10, n_agents=3, decision_features="yes")
