"""What background re-planning costs a mission beyond its planner calls (issue 9's speed target).

    python benchmarks/bench_background.py [--tasks 150] [--agents 10] [--failures 3] [--missions 20]
        [--planners greedy ga:100x1000]

The same missions (seeds 0 .. missions-1) under the min-max auction, once with the paper's
blocking re-planning and once with ``replan="background"``. Every planner call of the
mission (initial plan, blocking re-plans, background plans) is timed by wrapping
``planners.plan`` where the simulator calls it, and the mission caches are cleared before
each mission, so every call is computed. Printed per mode (medians over missions, CPU
time): the whole mission, the planner's own time in it, and the rest (simulation,
negotiation, the background bookkeeping). The target: background re-planning adds no more
than the planner's own time, i.e. the rest of a background mission is not above the rest
of a blocking one.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import glocal_env
from glocal_env import background, mission
from planners import PlannerConfig
from policies import MinMaxAuctionPolicy, run_episode


class _TimedPlan:
    """``planners.plan`` with its CPU time summed in ``seconds``."""

    def __init__(self, inner):
        self.inner, self.seconds = inner, 0.0

    def __call__(self, *args, **kwargs):
        t0 = time.process_time()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.seconds += time.process_time() - t0


def _planner(text: str) -> PlannerConfig:
    name, _, budget = text.partition(":")
    if not budget:
        return PlannerConfig(name)
    pop, gen = (int(v) for v in budget.split("x"))
    return PlannerConfig(name, population=pop, generations=gen)


def time_mode(replan: str, planner: PlannerConfig, n_tasks: int, n_agents: int, n_failures: int,
              missions: int) -> dict[str, float]:
    """Median CPU seconds per mission: whole, planner calls, and the rest; plus background plan counts."""
    env = glocal_env.parallel_env(n_tasks=n_tasks, n_agents=n_agents, n_failures=n_failures, planner=planner,
                                  replan=replan, planner_latency_s=100.0)
    policy = MinMaxAuctionPolicy()
    run_episode(env, policy, seed=10_000)  # JIT compilation
    timed = _TimedPlan(mission.plan)
    whole, planning, adopted, requested = [], [], 0, 0
    original = mission.plan, background.plan
    mission.plan = background.plan = timed
    try:
        for seed in range(missions):
            for cache in (background._CACHE, mission._PLAN_CACHE, mission._REPLAN_CACHE):
                cache.clear()
            timed.seconds = 0.0
            t0 = time.process_time()
            result = run_episode(env, policy, seed=seed)
            whole.append(time.process_time() - t0)
            planning.append(timed.seconds)
            adopted += result.plans_adopted
            requested += result.plans_requested
    finally:
        mission.plan, background.plan = original
    whole_a, plan_a = np.array(whole), np.array(planning)
    return {"mission_s": float(np.median(whole_a)), "planner_s": float(np.median(plan_a)),
            "rest_s": float(np.median(whole_a - plan_a)), "plans_adopted": adopted, "plans_requested": requested}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", type=int, default=150)
    p.add_argument("--agents", type=int, default=10)
    p.add_argument("--failures", type=int, default=3)
    p.add_argument("--missions", type=int, default=20)
    p.add_argument("--planners", nargs="+", default=["greedy", "ga:100x1000"])
    args = p.parse_args(argv)
    print(f"n={args.tasks} m={args.agents} f={args.failures}, {args.missions} missions, min-max auction, "
          "latency 100 s; CPU medians per mission [ms]")
    print(f"{'planner':<14}{'mode':<12}{'mission':>10}{'planner':>10}{'rest':>10}   background plans adopted")
    for text in args.planners:
        planner = _planner(text)
        for replan in ("blocking", "background"):
            r = time_mode(replan, planner, args.tasks, args.agents, args.failures, args.missions)
            plans = f"{r['plans_adopted']} / {r['plans_requested']}" if replan == "background" else ""
            print(f"{text:<14}{replan:<12}{1e3 * r['mission_s']:>10.1f}{1e3 * r['planner_s']:>10.1f}"
                  f"{1e3 * r['rest_s']:>10.1f}   {plans}")


if __name__ == "__main__":
    main()
