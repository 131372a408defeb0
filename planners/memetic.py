"""Memetic planner (``--planner memetic``): the paper's route encoding and mutations plus local search.

The planner users should pick. Design:

- **Encoding**: one ordered task list per robot (the paper's agent genes followed by their
  task genes, stored as a routes matrix); an empty route is a robot absent from the
  chromosome. Every operator keeps feasibility: a task only goes to a live robot holding
  its capability.
- **Start**: the population (default 10) holds the regret-insertion plan of
  :mod:`planners.greedy`, the warm start when one is given (re-planning), and randomised
  cheapest min-max insertions (tasks in random order, each put where it finishes
  earliest). Every individual is then local-searched.
- **Local search** (:func:`planners._memetic_kernels.local_search`): 2-opt and or-opt
  (segments of 1-3 tasks, possibly reversed) inside every route; then, longest route
  first, the best inter-route *relocate* of one task, else (from the longest route only,
  :data:`SWAP_SOURCES`) the best *swap* of two tasks (each re-inserted at its cheapest
  position), followed by 2-opt / or-opt of the two touched routes, until no robot has an
  improving move. A move is accepted when it
  lowers the larger finish time of the routes it touches, or keeps it and lowers their
  sum: the makespan never rises.
- **Generation** (steady state): ``population`` children, each from a binary-tournament
  parent with 1-3 mutations drawn uniformly from the paper's four (task swap, task insert,
  agent shrink, agent grow) plus inversion and ruin-and-recreate (remove a task and its
  nearest neighbours, up to ``max(3, p // 8)`` tasks, re-insert them where they finish
  earliest), then local search; a child replaces the worst individual when better and
  not a duplicate. No crossover (as in the paper).
- **Guarantees**: the greedy plan and the warm start are in the initial population, local
  search never worsens them and the best individual is never replaced, so the result is
  never worse than greedy nor than the warm start.
- **Budget**: default 10 individuals x 25 generations (about 2 s of CPU at n=150, m=10 on one core
  of the development machine). ``generations`` overrides the count; ``time_limit_s``
  caps wall time, checked between generations (with a time limit and no ``generations``
  the search runs until the limit; the initial population's local search always
  completes, so a very small limit can be overrun by that much).
- **Determinism**: all random draws come from one ``numpy.random.Generator`` made from
  ``seed``; without a time limit the same seed gives the same plan in any process. With
  a time limit the number of generations, and so the plan, depends on machine speed.
- ``seconds`` excludes one-time JIT compilation: the kernels are warmed up once per
  process on a tiny instance before the clock starts.
- **Constrained states** (precedence pairs pending, or an objective with a sum term such as
  the authors' ``J = f_m + 0.1 f_s``) run the same scheme with the kernels of
  :mod:`planners._constrained_kernels`: units (precedence groups or single tasks) move
  whole, orders stay precedence-feasible, ruin-and-recreate mutations, and every move is
  judged by ``J``. Unconstrained states never enter them.
"""

from __future__ import annotations

import time
from functools import cache

import numpy as np

from planners import _constrained_kernels as ck
from planners import _memetic_kernels as mk
from planners.greedy import greedy_flat
from planners.problem import Plan, PlanningState, ProblemArrays, make_plan, tiny_state

DEFAULT_POPULATION = 10
DEFAULT_GENERATIONS = 25
MAX_MUTATIONS = 3
SWAP_SOURCES = 1  # inter-route swaps are tried from the longest route only (relocations from every route)
_UNLIMITED_GENERATIONS = 10**9


def _problem_tuple(arr: ProblemArrays) -> tuple:
    return (arr.dist_tt, arr.dist_from_start, arr.dist_to_end, arr.empty_cost, arr.speed, arr.duration, arr.ready,
            arr.capable)


def _to_matrix(flat: np.ndarray, lengths: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    m = len(lengths)
    routes = np.zeros((m, p), dtype=np.int64)
    at = 0
    for a in range(m):
        routes[a, :lengths[a]] = flat[at:at + lengths[a]]
        at += lengths[a]
    return routes, np.asarray(lengths, dtype=np.int64).copy()


@cache
def _warm_up(constrained: bool = False) -> None:
    """Compile (or load from the numba cache) every kernel once per process on a tiny instance."""
    search = ck.search if constrained else _search
    search(tiny_state(constrained), np.random.default_rng(0), population=2, generations=1, time_limit_s=None,
           warm_start=None)


def _search(state: PlanningState, rng: np.random.Generator, *, population: int, generations: int,
            time_limit_s: float | None, warm_start) -> tuple[np.ndarray, np.ndarray, int, int, np.ndarray]:
    """Run the memetic search; returns (flat, lengths, generations done, evaluations, history)."""
    t0 = time.perf_counter()
    arr = state.arrays
    pb = _problem_tuple(arr)
    m, p = arr.capable.shape
    pop_routes = np.zeros((population, m, p), dtype=np.int64)
    pop_lens = np.zeros((population, m), dtype=np.int64)
    pop_finish = np.zeros((population, m))
    pop_span = np.zeros(population)
    pop_sum = np.zeros(population)
    pop_routes[0], pop_lens[0] = _to_matrix(*greedy_flat(arr), p)
    first_random = 1
    if warm_start is not None and population > 1:
        pop_routes[1], pop_lens[1] = _to_matrix(*state.to_flat(warm_start), p)
        first_random = 2
    elif warm_start is not None:  # a single individual: keep the better of greedy and the warm start
        flat, lengths = state.to_flat(warm_start)
        if state.makespan(warm_start) < state.makespan(state.from_flat(*greedy_flat(arr))):
            pop_routes[0], pop_lens[0] = _to_matrix(flat, lengths, p)
    for k in range(first_random, population):
        mk.random_insertion(rng, pb, pop_routes[k], pop_lens[k], pop_finish[k])
    buf_a = np.zeros(p + 1, dtype=np.int64)
    buf_b = np.zeros(p + 1, dtype=np.int64)
    mk.improve_all(pb, pop_routes, pop_lens, pop_finish, pop_span, pop_sum, buf_a, buf_b, SWAP_SOURCES)
    evaluations = population
    history = []
    child_routes = np.zeros((m, p), dtype=np.int64)
    child_lens = np.zeros(m, dtype=np.int64)
    child_finish = np.zeros(m)
    removed = np.zeros(p, dtype=np.bool_)
    where = np.zeros(p, dtype=np.int64)
    max_removed = max(3, p // 8)
    done = 0
    if p > 0:
        for _ in range(generations):
            if time_limit_s is not None and time.perf_counter() - t0 >= time_limit_s:
                break
            evaluations += mk.generation(rng, pb, pop_routes, pop_lens, pop_finish, pop_span, pop_sum, MAX_MUTATIONS,
                                         max_removed, child_routes, child_lens, child_finish, buf_a, buf_b, removed,
                                         where, SWAP_SOURCES)
            done += 1
            history.append(pop_span.min())
    best = int(np.lexsort((pop_sum, pop_span))[0])
    lengths = pop_lens[best].copy()
    flat = np.concatenate([pop_routes[best, a, :lengths[a]] for a in range(m)]) if m else np.zeros(0, np.int64)
    return flat.astype(np.int64), lengths, done, evaluations, np.asarray(history, dtype=np.float64)


def plan_memetic(state: PlanningState, *, seed: int | np.random.Generator = 0, population: int | None = None,
                 generations: int | None = None, time_limit_s: float | None = None,
                 warm_start: tuple[np.ndarray, ...] | None = None) -> Plan:
    """Memetic plan for ``state`` (registry entry; see the module docstring).

    Args:
        seed: int or ``numpy.random.Generator`` for all random draws.
        population: individuals (default :data:`DEFAULT_POPULATION`).
        generations: generations of ``population`` children each (default
            :data:`DEFAULT_GENERATIONS`, unlimited when only ``time_limit_s`` is given).
        time_limit_s: wall-clock cap [s] checked between generations, or None.
        warm_start: a feasible plan (routes of global ids) to seed the population.
    """
    if population is None:
        population = DEFAULT_POPULATION
    if isinstance(population, bool) or not isinstance(population, (int, np.integer)) or population < 1:
        raise ValueError(f"population: expected a positive int, got {population!r}")
    if generations is None:
        generations = DEFAULT_GENERATIONS if time_limit_s is None else _UNLIMITED_GENERATIONS
    if isinstance(generations, bool) or not isinstance(generations, (int, np.integer)) or generations < 0:
        raise ValueError(f"generations: expected an int >= 0, got {generations!r}")
    if time_limit_s is not None and not float(time_limit_s) > 0:
        raise ValueError(f"time_limit_s: expected a positive number or None, got {time_limit_s!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    search = ck.search if state.constrained else _search
    _warm_up(state.constrained)
    t0 = time.perf_counter()
    flat, lengths, done, evaluations, history = search(state, rng, population=int(population),
                                                       generations=int(generations), time_limit_s=time_limit_s,
                                                       warm_start=warm_start)
    seconds = time.perf_counter() - t0
    return make_plan(state, state.from_flat(flat, lengths), "memetic", seconds=seconds, generations=done,
                     population=int(population), evaluations=evaluations, history=history)
