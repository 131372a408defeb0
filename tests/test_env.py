"""glocal_v0: PettingZoo API conformance, rewards, terminations, observations, errors."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, render_test, seed_test

import glocal_env
from glocal_env.glocal_v0 import FSM_STATE_CODES
from glocal_env.observation import FEATURES, TASK_COLUMNS

FAILED = FSM_STATE_CODES.index("failed")

KW = dict(n_tasks=12, n_agents=4, n_failures=2, planner="greedy")


def decline_all(env):
    return {a: np.array([-1.0], np.float32) for a in env.agents}


def nearest(env, obs):
    cap, dist = FEATURES.index("has_capability"), FEATURES.index("distance")
    return {a: np.array([1.0 / (1.0 + o[dist]) if o[cap] else -1.0], np.float32) for a, o in obs.items()}


def test_parallel_api():
    parallel_api_test(glocal_env.parallel_env(**KW), num_cycles=100)
    parallel_api_test(glocal_env.parallel_env(obs_mode="dict", **KW), num_cycles=100)


def test_aec_api_and_seed():
    # api_test warns "Observation numpy array is all zeros" for the observation of a robot that has
    # failed (by design, see glocal_v0: a failed robot observes zeros from the moment it fails, and
    # the AEC wrapper still shows it once before its termination); the next test checks that this is
    # the only cause, and pyproject.toml's filterwarnings silences just that warning.
    api_test(glocal_env.env(**KW), num_cycles=100)
    seed_test(lambda: glocal_env.env(**KW), num_cycles=100)


def test_all_zero_observations_are_failed_robots_or_the_end():
    """What api_test's "all zeros" warning sees: only a failed robot, or every robot once nothing is negotiated."""
    zeros = 0
    for seed in range(3):
        env = glocal_env.env(**KW)
        env.reset(seed=seed)
        for agent in env.agent_iter(400):
            obs, _, term, trunc, info = env.last()
            if not obs.any():
                zeros += 1
                assert info["fsm_state"] == FAILED or env.unwrapped.mission.pending is None, (seed, agent)
            else:
                assert info["fsm_state"] != FAILED
            env.step(None if term or trunc else env.action_space(agent).sample())
    assert zeros > 0  # the case api_test warns about does occur


def test_render():
    pytest.importorskip("glocal_env.viewer")
    render_test(lambda render_mode=None: glocal_env.env(render_mode=render_mode, **KW))


def test_metadata_and_spaces():
    env = glocal_env.parallel_env(**KW)
    assert env.metadata["name"] == "glocal_v0" and env.metadata["is_parallelizable"]
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2", "robot_3"]
    assert env.observation_space("robot_1") is env.observation_space("robot_1")
    assert env.action_space("robot_1").shape == (1,)
    env.reset(seed=0)
    assert env.state_space.contains(env.state())
    with pytest.raises(ValueError, match="robot_9"):
        env.observation_space("robot_9")


def test_rewards_telescope_to_minus_makespan_and_failed_robots_leave():
    env = glocal_env.parallel_env(**KW)
    obs, _ = env.reset(seed=3)
    total, gone = 0.0, set()
    while env.agents:
        before = set(env.agents)
        assert not gone & before
        obs, rewards, terms, truncs, infos = env.step(nearest(env, {a: obs[a] for a in env.agents}))
        assert set(obs) == set(rewards) == set(terms) == before
        assert len(set(rewards.values())) == 1
        total += next(iter(rewards.values()))
        gone |= {a for a, t in terms.items() if t and env.mission.done is False}
    res = env.mission.result()
    assert total == pytest.approx(-res.makespan_s / res.initial_makespan_s, rel=1e-9)
    failed = {f"robot_{a}" for a, _ in env.mission.state.failures}
    assert gone == failed


def test_no_failures_ends_on_first_step():
    env = glocal_env.parallel_env(**{**KW, "n_failures": 0})
    obs, infos = env.reset(seed=1)
    assert all(not o.any() for o in obs.values()) and infos["robot_0"]["task"] == -1
    _, rewards, terms, _, _ = env.step(decline_all(env))
    assert all(terms.values()) and env.agents == []


def test_always_decline_is_planner_only():
    env = glocal_env.parallel_env(**{**KW, "n_failures": 3})
    for seed in range(4):
        env.reset(seed=seed)
        while env.agents:
            *_, infos = env.step(decline_all(env))
        res = env.mission.result()
        assert res.local_repairs == 0 and res.planner_calls == res.failures_injected


def test_infos_report_outcomes():
    env = glocal_env.parallel_env(**{**KW, "reply_model": "all"})
    obs, infos = env.reset(seed=2)
    assert FSM_STATE_CODES[infos["robot_0"]["fsm_state"]] in ("interact", "interact_execute", "failed")
    *_, infos = env.step(nearest(env, obs))
    info = next(iter(infos.values()))
    assert info["winner"] >= 0 and not info["planner_called"] and info["rounds"] == 1


def test_dict_observations_are_in_space():
    env = glocal_env.parallel_env(obs_mode="dict", **KW)
    obs, _ = env.reset(seed=0)
    for a, o in obs.items():
        assert env.observation_space(a).contains(o)
        assert o["task_mask"].dtype == np.int8 and o["tasks"].shape == (12, len(TASK_COLUMNS))


@pytest.mark.parametrize("actions, match", [
    ({"robot_7": np.array([0.5], np.float32)}, "robot_7"),
    ({"robot_0": np.array([0.5, 0.5], np.float32)}, "shape"),
    ({"robot_0": np.array([np.nan], np.float32)}, "finite"),
    ({"robot_0": np.array([np.inf], np.float32)}, "finite"),
])
def test_bad_actions(actions, match):
    env = glocal_env.parallel_env(**KW)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(actions)


@pytest.mark.parametrize("kwargs, match", [({"obs_mode": "image"}, "obs_mode"), ({"render_mode": "gif"}, "render_mode"),
                                           ({"n_failures": 4}, "n_failures"), ({"n_robots": 3}, "n_robots")])
def test_bad_config(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        glocal_env.parallel_env(**{**KW, **kwargs})


@pytest.mark.parametrize("obs_mode", ["vector", "dict"])
def test_failed_robots_observe_zeros_until_they_leave(obs_mode):
    env = glocal_env.parallel_env(obs_mode=obs_mode, **{**KW, "n_failures": 3})
    zeros = lambda o: not any(np.any(v) for v in (o.values() if isinstance(o, dict) else [o]))  # noqa: E731
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        victim = f"robot_{env.mission.pending.failed_robot}"  # reset runs to the first round: its robot has failed
        assert victim in env.agents and zeros(obs[victim])
        assert all(not zeros(o) for a, o in obs.items() if a != victim)
        while env.agents:
            obs, _, terms, _, _ = env.step(nearest(env, {a: o if obs_mode == "vector" else o["features"]
                                                         for a, o in obs.items() if a in env.agents}))
            alive = env.mission.state.agent_alive
            for a, o in obs.items():
                if not alive[env.agent_name_mapping[a]]:
                    assert zeros(o) and terms[a] and a not in env.agents, (seed, a)
                elif env.mission.pending is not None:
                    assert not zeros(o), (seed, a)
        assert victim not in env.agents


@pytest.mark.parametrize("obs_mode", ["vector", "dict"])
def test_observations_stay_in_finite_bounds(obs_mode):
    env = glocal_env.parallel_env(obs_mode=obs_mode, **{**KW, "n_tasks": 6, "n_failures": 3, "min_holders": 2})
    space = env.observation_space("robot_0")
    boxes = [space] if obs_mode == "vector" else [space[k] for k in ("features", "tasks", "agents")]
    assert all(np.isfinite(b.low).all() and np.isfinite(b.high).all() for b in boxes)
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        while True:
            assert all(space.contains(o) for o in obs.values()), seed
            if not env.agents:
                break
            obs, *_ = env.step(nearest(env, {a: o if obs_mode == "vector" else o["features"]
                                             for a, o in obs.items() if a in env.agents}))


def test_pettingzoo_make_by_id(monkeypatch):
    import pettingzoo

    from glocal_env import glocal_v0

    if not hasattr(pettingzoo, "register"):  # an older PettingZoo without a registry: nothing to register
        assert glocal_v0.register_env() is False
        return
    par = pettingzoo.make("parallel", "glocal/mission-v0", **KW)
    assert isinstance(par, glocal_v0.GlocalParallelEnv) and par.metadata["name"] == "glocal_v0"
    obs, _ = par.reset(seed=1)
    assert set(obs) == set(par.possible_agents)
    aec = pettingzoo.make("aec", "glocal/mission-v0", **KW)
    aec.reset(seed=1)
    assert aec.agent_selection in aec.possible_agents
    assert glocal_v0.register_env() is True  # again: no duplicate, no warning
    monkeypatch.delattr(pettingzoo, "register")
    assert glocal_v0.register_env() is False  # degrades cleanly without a registry


@pytest.mark.parametrize("approach", ["minmax-auction", "planner-only"])
def test_failures_to_come_counts_down_the_models_full_failures(approach):
    """``failures_to_come`` x n_agents = the full failures drawn less those injected and given up, at every round,
    whatever the bids and with other kinds mixed in; 0 on failed robots' rows and at the end."""
    from glocal_env.config import MissionConfig
    from glocal_env.mission import Mission
    from glocal_env.observation import vector_obs
    from policies import make_policy

    col = FEATURES.index("failures_to_come")
    config = MissionConfig(n_tasks=20, n_agents=5, n_failures=2, planner="greedy",
                           disturbances=["full:1:timing='rate',rate_per_s=1e-3", "partial:1"])
    policy = make_policy(approach)
    seen = set()
    for seed in range(6):
        m = Mission(config, seed)
        while not m.done:
            obs = vector_obs(m)
            live = m.state.agent_alive
            left = 3 - m.injected_by_kind["full"] - m.not_injected_by_kind["full"]
            assert m.failures_to_come == left
            np.testing.assert_allclose(obs[live, col] * 5, left, rtol=1e-6)
            assert not obs[~live, col].any()
            seen.add(left)
            m.resolve(policy.bids(obs))
        assert m.failures_to_come == 0
    assert len(seen) >= 2  # rounds before and after a full failure were checked
