"""Speed of the glocal_v0 environment: whole missions, decision steps, PettingZoo's benchmark.

    python benchmarks/bench_env.py [--tasks 150] [--agents 10] [--failures 3] [--missions 30] [--perf-seconds]
    python benchmarks/bench_env.py --disturbances partial:3 temporary:3 new_tasks:3 --skip-pettingzoo

- mission: one whole ``run_episode`` (reset with a fresh seed - so the greedy initial plan
  is computed, not cached - then every decision to the end) under the willingness policy
  with the greedy planner. Target <= 20 ms at n=150, m=10, f=3.
- decision step: one ``env.step`` (resolve the round, advance the simulation to the next
  round or the end) on steps whose round did not call the planner. Target <= 100 us.
- policy act: one ``WillingnessPolicy.act`` over the live robots.
- PettingZoo ``performance_benchmark`` on the AEC env (random bids, 5 s; its own figure).
- with ``--disturbances``: the same missions also with those disturbances added to the
  ``--failures`` full failures (:mod:`glocal_env.disturbances`), and the ratio of the
  median whole-mission times (target: 3 of each kind within 2x of full failures alone).

Both wall-clock and process CPU time are printed: on a busy machine the CPU time is the
closer estimate of what the code costs (wall time includes waiting for a core). To compare
source trees on a shared machine run them interleaved: ``benchmarks/bench_env_ab.py``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import time

import numpy as np

import glocal_env
from policies import WillingnessPolicy, run_episode


def _env(n_tasks: int, n_agents: int, n_failures: int, **extra):
    return glocal_env.parallel_env(n_tasks=n_tasks, n_agents=n_agents, n_failures=n_failures, planner="greedy", **extra)


def _clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def time_missions(n_tasks: int, n_agents: int, n_failures: int, missions: int,
                  disturbances: tuple[str, ...] = ()) -> dict[str, float]:
    """Whole missions (fresh seeds) and, inside them, per-step and per-act times [s], wall and CPU."""
    env = _env(n_tasks, n_agents, n_failures, disturbances=disturbances)
    policy = WillingnessPolicy()
    run_episode(env, policy, seed=10_000)  # JIT compilation and caches
    mission, step, act = [], [], []  # (wall, cpu) pairs
    planner_steps = failures = repairs = 0
    for seed in range(missions):
        t0 = _clocks()
        result = run_episode(env, policy, seed=seed)
        mission.append(np.subtract(_clocks(), t0))
        failures += result.disturbances_injected
        repairs += result.local_repairs
        obs, _ = env.reset(seed=seed)  # the plan is cached now: replay the mission step by step
        while env.agents:
            t1 = _clocks()
            actions = policy.act({a: obs[a] for a in env.agents})
            t2 = _clocks()
            obs, _, _, _, infos = env.step(actions)
            t3 = _clocks()
            act.append(np.subtract(t2, t1))
            if any(info.get("planner_called") for info in infos.values()):
                planner_steps += 1
            else:
                step.append(np.subtract(t3, t2))
    env.close()
    mission_a, step_a, act_a = (np.array(x) for x in (mission, step, act))
    return {"mission_median_s": np.median(mission_a, axis=0), "mission_max_s": mission_a.max(axis=0),
            "step_median_s": np.median(step_a, axis=0), "step_p90_s": np.percentile(step_a, 90, axis=0),
            "act_median_s": np.median(act_a, axis=0), "steps": len(step), "planner_steps": planner_steps,
            "failures_per_mission": failures / missions, "local_repair_share": repairs / max(failures, 1)}


def pettingzoo_benchmark(n_tasks: int, n_agents: int, n_failures: int) -> dict[str, float]:
    """PettingZoo's ``performance_benchmark`` on the AEC env; parses the turns/cycles it prints."""
    from pettingzoo.test import performance_benchmark

    env = glocal_env.env(n_tasks=n_tasks, n_agents=n_agents, n_failures=n_failures, planner="greedy")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        performance_benchmark(env)
    env.close()
    text = out.getvalue()
    turns = re.search(r"([\d.e+]+) turns per second", text)
    cycles = re.search(r"([\d.e+]+) cycles per second", text)
    return {"turns_per_s": float(turns.group(1)) if turns else float("nan"),
            "cycles_per_s": float(cycles.group(1)) if cycles else float("nan")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", type=int, default=150)
    p.add_argument("--agents", type=int, default=10)
    p.add_argument("--failures", type=int, default=3)
    p.add_argument("--missions", type=int, default=30, help="missions (seeds 0..N-1) to time")
    p.add_argument("--skip-pettingzoo", action="store_true", help="skip the 5 s PettingZoo benchmark")
    p.add_argument("--disturbances", nargs="+", default=(), metavar="SPEC",
                   help="also time missions with these disturbances added (e.g. partial:3 temporary:3 new_tasks:3)")
    a = p.parse_args()
    r = time_missions(a.tasks, a.agents, a.failures, a.missions)
    print(f"glocal_v0, n={a.tasks} m={a.agents} f={a.failures}, willingness policy, greedy planner, "
          f"{a.missions} missions")
    _print(r)
    if a.disturbances:
        d = time_missions(a.tasks, a.agents, a.failures, a.missions, tuple(a.disturbances))
        print(f"\nthe same missions with {' '.join(a.disturbances)} added")
        _print(d)
        wall, cpu = d["mission_median_s"] / r["mission_median_s"]
        print(f"{'whole mission, median, ratio':<36}{wall:>10.2f}x{cpu:>10.2f}x  <= 2x")
    if not a.skip_pettingzoo:
        pz = pettingzoo_benchmark(a.tasks, a.agents, a.failures)
        print(f"{'pettingzoo performance_benchmark':<36}{pz['turns_per_s']:>11,.0f} turns/s, "
              f"{pz['cycles_per_s']:,.0f} cycles/s")


def _print(r: dict[str, float]) -> None:
    print(f"{'measure':<36}{'wall':>11}{'CPU':>11}  target")
    rows = [("whole mission, median", "mission_median_s", 1e3, "ms", "<= 20 ms"),
            ("whole mission, max", "mission_max_s", 1e3, "ms", ""),
            ("decision step w/o planner, median", "step_median_s", 1e6, "us", "<= 100 us"),
            ("decision step w/o planner, p90", "step_p90_s", 1e6, "us", ""),
            ("policy act, median", "act_median_s", 1e6, "us", "")]
    for label, key, factor, unit, target in rows:
        wall, cpu = r[key] * factor
        print(f"{label:<36}{wall:>8.1f} {unit}{cpu:>8.1f} {unit}  {target}")
    print(f"{'steps timed (+ steps with planner)':<36}{r['steps']:>8} (+{r['planner_steps']})")
    print(f"{'disturbances injected per mission':<36}{r['failures_per_mission']:>11.2f}  "
          f"(local repairs {r['local_repair_share']:.0%})")


if __name__ == "__main__":
    main()
