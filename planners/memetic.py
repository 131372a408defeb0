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
  (segments of 1-3 tasks, possibly reversed) inside every route; then, longest route first,
  an improving inter-route *relocate* of one task, else (from the longest route only) a
  *swap* of two tasks (each re-inserted at its cheapest position), else an exhaustive
  relocate from the longest route, until no robot has an improving move; the routes those
  moves touched are then re-optimised internally and the search goes on. Inter-route moves
  are **granular** (HGS-CVRP style): a task only goes next to one of its
  :data:`~planners.greedy.NEIGHBORS` nearest tasks (:func:`~planners.greedy.candidate_lists`)
  or into an empty robot, and only swaps with one of them, so a pass costs O(n k) instead of
  O(n^2). A move is accepted when it
  lowers the larger finish time of the routes it touches, or keeps it and lowers their
  sum, checked on exact finish times: the makespan never rises. A pair of routes whose
  search found no move is not searched again until one of the two changes (same moves, less work).
- **Generation** (steady state): ``population`` children, each from a binary-tournament
  parent with 1-3 mutations drawn uniformly from the paper's four (task swap, task insert,
  agent shrink, agent grow) plus inversion and ruin-and-recreate (remove a task and its
  nearest neighbours, up to ``max(3, p // 8)`` tasks, re-insert them where they finish
  earliest), then local search; a child replaces the worst individual when better and
  not a duplicate. No crossover (as in the paper).
- **Guarantees**: the greedy plan and the warm start are in the initial population, local
  search never worsens them and the best individual is never replaced, so the result is
  never worse than greedy nor than the warm start.
- **Budget**: default 10 individuals x 100 generations (about 0.7 s of CPU at n=150, m=10 on one
  core of the development machine; before the granular local search, 25 generations took 2 s
  and gave plans no better). ``generations`` overrides the count; ``time_limit_s`` caps wall
  time (with a time limit and no ``generations`` the search runs until the limit). The limit
  holds inside the initial population too: individuals are built and improved one at a time,
  the local search returns every :data:`LS_CHUNK_WORK` units of work to check the clock, and
  slots not reached copy the best individual so far. The search also stops once the best
  makespan reaches :func:`makespan_lower_bound` (the plan is then optimal).
- **Determinism**: all random draws come from one ``numpy.random.Generator`` made from
  ``seed``; without a time limit the same seed gives the same plan in any process. With
  a time limit the number of generations, and so the plan, depends on machine speed.
- ``seconds`` excludes one-time JIT compilation: the kernels are warmed up once per
  process on a tiny instance before the clock starts.
- **Constrained states** (precedence pairs pending, or an objective with a sum term such as
  the authors' ``J = f_m + 0.1 f_s``) run this same search and local search with the
  constraint hook ``con`` of :mod:`planners._memetic_kernels` (its module docstring): units
  (precedence groups or single tasks) move whole, orders stay precedence-feasible, mutations
  are ruin-and-recreate over units, moves and the population are judged by ``J``. The
  unconstrained specialisation of the kernels does not contain these checks.
- **Synchronized tasks** (a pending task needs ``k >= 2`` robots): the same steady-state loop
  (:func:`_search_sync`) on the kernels of :mod:`planners._sync_kernels`, every candidate timed
  by the shared synchronized schedule (:mod:`planners.sync`); a candidate whose orders deadlock
  or break a precedence pair costs ``inf`` and is never taken, so every individual stays
  feasible. The population starts from the append-greedy plan and the warm start; randomised
  constructions (tasks in random order, each slot inserted where the plan costs least) then fill it
  one at a time, alternating with children from the first generation on, so that mutation starts
  within the first seconds on large states.
  Local search: granular *slot relocation* (one robot's slot of a task to another position of
  its route or into the route of another capable robot that does not hold the task; single
  tasks are the one-slot case) and granular *slot swaps* between routes, first improvement,
  until no move improves ``(J, sum of finish times)``; with a time limit it returns to check the clock
  every :data:`LS_CHUNK_WORK` / 100 candidates and resumes where it stopped. Mutation: ruin and recreate (remove
  every slot of either, with probability 1/2, the tasks of one random non-empty route, or a
  random task and its nearest tasks, up to ``max(3, p // 8)`` tasks; with their whole
  precedence groups; re-insert the slots one by one where the plan costs least, a group's tasks
  one after another in order). Same guarantees (never worse than greedy
  or the warm start), budget parameters and determinism as above; the lower-bound stop is not
  used. States without synchronized tasks never reach this code.
"""

from __future__ import annotations

import time
from functools import cache

import numpy as np

from planners import _memetic_kernels as mk
from planners.greedy import candidate_lists, greedy_flat, greedy_sync_routes
from planners.problem import Plan, PlanningState, ProblemArrays, make_plan, tiny_state

DEFAULT_POPULATION = 10
DEFAULT_GENERATIONS = 100
MAX_MUTATIONS = 3
LS_CHUNK_WORK = 200_000  # with a time limit, the local search returns to check the clock after this much work
_UNLIMITED_GENERATIONS = 10**9
_UNLIMITED_WORK = 2**62


def makespan_lower_bound(arr: ProblemArrays) -> float:
    """A lower bound [s] on the makespan of every plan: each task's robot must at least go from its start to the
    task and from there to its route end (triangle inequality), and no robot finishes before its empty route."""
    lb = float((arr.ready + arr.empty_cost / arr.speed).max()) if arr.ready.size else 0.0
    if arr.capable.shape[1]:
        per_robot = arr.ready[:, None] + (arr.dist_from_start + arr.dist_to_end) / arr.speed[:, None]
        per_task = np.where(arr.capable, per_robot, np.inf).min(axis=0) + arr.duration
        lb = max(lb, float(per_task.max()))
    return lb


def _problem_tuple(arr: ProblemArrays, neighbors: np.ndarray) -> tuple:
    return (arr.dist_tt, arr.dist_from_start, arr.dist_to_end, arr.empty_cost, arr.speed, arr.duration, arr.ready,
            arr.capable, neighbors)


def _to_matrix(flat: np.ndarray, lengths: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    m = len(lengths)
    routes = np.zeros((m, p), dtype=np.int64)
    at = 0
    for a in range(m):
        routes[a, :lengths[a]] = flat[at:at + lengths[a]]
        at += lengths[a]
    return routes, np.asarray(lengths, dtype=np.int64).copy()


def _proven_optimal(arr: ProblemArrays) -> float:
    """Makespan [s] at or below which a plan is optimal (:func:`makespan_lower_bound` up to rounding)."""
    lb = makespan_lower_bound(arr)
    return lb + 1e-9 * (1.0 + abs(lb))


@cache
def _warm_up(constrained: bool = False) -> None:
    """Compile (or load from the numba cache) every kernel once per process on a tiny instance."""
    _search(tiny_state(constrained), np.random.default_rng(0), population=2, generations=1, time_limit_s=None,
            warm_start=None)


class _LocalSearch:
    """Scratch arrays and the clock of one run's local searches."""

    def __init__(self, pb: tuple, m: int, p: int, deadline: float | None, con: tuple | None):
        self.pb = pb
        self.con = con
        self.deadline = deadline
        self.budget = _UNLIMITED_WORK if deadline is None else LS_CHUNK_WORK
        self.loc = np.zeros((2, p), dtype=np.int64)
        self.bufs = [np.zeros(p + 1, dtype=np.int64) for _ in range(4)]

    def out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def run(self, routes: np.ndarray, lens: np.ndarray, finish: np.ndarray, dirty: np.ndarray) -> bool:
        """Local search until converged (True) or out of time (False; the solution is still valid)."""
        while True:
            _, converged, _ = mk.local_search(self.pb, routes, lens, finish, dirty, self.loc, *self.bufs, self.budget,
                                              self.con)
            if converged:
                return True
            if self.out_of_time():
                return False


def _score(finish: np.ndarray, con: tuple | None) -> tuple[float, float]:
    """An individual's rank: (makespan, sum of finish times); constrained: (J, sum) (:func:`mk.score`)."""
    if con is None:
        return finish.max(), finish.sum()
    return mk.score(finish, con)


def _search(state: PlanningState, rng: np.random.Generator, *, population: int, generations: int,
            time_limit_s: float | None, warm_start) -> tuple[np.ndarray, np.ndarray, int, int, np.ndarray]:
    """Run the memetic search; returns (flat, lengths, generations done, evaluations, history)."""
    t0 = time.perf_counter()
    deadline = None if time_limit_s is None else t0 + float(time_limit_s)
    arr = state.arrays
    m, p = arr.capable.shape
    pb = _problem_tuple(arr, candidate_lists(arr.dist_tt))
    con = mk.constraints(state) if state.constrained else None  # None: the min-max specialisation
    ls = _LocalSearch(pb, m, p, deadline, con)
    units = np.zeros(max(p + 1, 64), dtype=np.int64)  # unit scratch of the constrained kernels
    pop_routes = np.zeros((population, m, p), dtype=np.int64)
    pop_lens = np.zeros((population, m), dtype=np.int64)
    pop_finish = np.zeros((population, m))
    pop_span = np.zeros(population)
    pop_sum = np.zeros(population)
    greedy = greedy_flat(arr) if con is None else greedy_flat(arr, state.precedence)
    pop_routes[0], pop_lens[0] = _to_matrix(*greedy, p)
    first_random = 1
    if warm_start is not None and population > 1:
        pop_routes[1], pop_lens[1] = _to_matrix(*state.to_flat(warm_start), p)
        first_random = 2
    elif warm_start is not None:  # a single individual: keep the better of greedy and the warm start
        flat, lengths = state.to_flat(warm_start)
        if state.objective(warm_start) < state.objective(state.from_flat(*greedy)):
            pop_routes[0], pop_lens[0] = _to_matrix(flat, lengths, p)
    dirty = np.ones(m, dtype=np.bool_)
    built = 0
    for k in range(population):  # build and improve one individual at a time, so the clock can stop it
        if k >= first_random and con is None:
            mk.random_insertion(rng, pb, pop_routes[k], pop_lens[k], pop_finish[k])
        elif k >= first_random:
            mk.random_plan(rng, pb, pop_routes[k], pop_lens[k], pop_finish[k], con, units, ls.bufs[0])
        else:
            for a in range(m):
                pop_finish[k, a] = mk._rt(pb, a, pop_routes[k, a], pop_lens[k, a])
        dirty[:] = True
        ls.run(pop_routes[k], pop_lens[k], pop_finish[k], dirty)
        pop_span[k], pop_sum[k] = _score(pop_finish[k], con)
        built = k + 1
        if ls.out_of_time():
            break
    for k in range(built, population):  # out of time: the rest copy the best so far
        best = int(np.lexsort((pop_sum[:built], pop_span[:built]))[0])
        pop_routes[k], pop_lens[k], pop_finish[k] = pop_routes[best], pop_lens[best], pop_finish[best]
        pop_span[k], pop_sum[k] = pop_span[best], pop_sum[best]
    evaluations = built
    history = []
    child_routes = np.zeros((m, p), dtype=np.int64)
    child_lens = np.zeros(m, dtype=np.int64)
    child_finish = np.zeros(m)
    removed = np.zeros(p, dtype=np.bool_)
    where = np.zeros(max(p + 1, 64), dtype=np.int64)
    max_removed = max(3, p // 8)
    done = 0
    optimal_at = _proven_optimal(arr) if con is None else -np.inf  # J has no such bound here
    stopped = ls.out_of_time() or pop_span[:built].min() <= optimal_at  # proven optimal: nothing left to gain
    while p > 0 and done < generations and not stopped:
        for _ in range(population):
            if ls.out_of_time():
                stopped = True
                break
            mk.make_child(rng, pb, pop_routes, pop_lens, pop_finish, pop_span, pop_sum, MAX_MUTATIONS, max_removed,
                          child_routes, child_lens, child_finish, dirty, ls.bufs[0], removed, where, con, units)
            ls.run(child_routes, child_lens, child_finish, dirty)
            mk.offer_child(pop_routes, pop_lens, pop_finish, pop_span, pop_sum, child_routes, child_lens,
                           child_finish, con)
            evaluations += 1
        else:
            done += 1
            history.append(pop_span.min())
            if history[-1] <= optimal_at:
                break
    best = int(np.lexsort((pop_sum, pop_span))[0])
    lengths = pop_lens[best].copy()
    flat = np.concatenate([pop_routes[best, a, :lengths[a]] for a in range(m)]) if m else np.zeros(0, np.int64)
    return flat.astype(np.int64), lengths, done, evaluations, np.asarray(history, dtype=np.float64)


def _search_sync(state: PlanningState, rng: np.random.Generator, *, population: int, generations: int,
                 time_limit_s: float | None, warm_start) -> tuple[np.ndarray, np.ndarray, int, int, np.ndarray]:
    """:func:`_search` for states with synchronized tasks (module docstring); same return values."""
    from planners import _sync_kernels as sk
    from planners import sync

    t0 = time.perf_counter()
    deadline = None if time_limit_s is None else t0 + float(time_limit_s)
    arr = state.arrays
    m, p = arr.capable.shape
    nearest = candidate_lists(arr.dist_tt)
    pb = sync.planner_problem(state, sync.near_matrix(nearest))
    need = state.task_robots_required.astype(np.int64).copy()
    kk = need.copy()
    work = sync.scratch(state)
    budget = _UNLIMITED_WORK if deadline is None else LS_CHUNK_WORK // 100  # candidates between clock checks

    def out_of_time() -> bool:
        return deadline is not None and time.perf_counter() >= deadline

    cursor = np.zeros(2, dtype=np.int64)

    def improve(routes: np.ndarray, lens: np.ndarray) -> tuple[float, float]:
        cursor[:] = 0
        while True:
            cj, cs, _, converged = sk.local_search(pb, routes, lens, kk, work, budget, cursor)
            if converged or out_of_time():
                return cj, cs

    pop: list[tuple[np.ndarray, np.ndarray, float, float]] = []
    routes, lens, _ = greedy_sync_routes(state)
    seeds = [(routes, lens)]
    if warm_start is not None:
        seeds.append(_to_matrix(*state.to_flat(warm_start), p))
    for routes, lens in seeds:
        routes = np.ascontiguousarray(routes[:, :p] if routes.shape[1] >= p else np.pad(routes, ((0, 0), (0, p))))
        lens = lens.copy()
        cj, cs = improve(routes, lens)
        pop.append((routes, lens, cj, cs))
    unit_of = np.arange(p)  # precedence groups move whole: unit_of[t] is the group's first task, else t
    members: dict[int, list[int]] = {}
    if state.scenario.has_precedence:
        pre = state.precedence
        for g in range(pre.n_groups):
            group = pre.group_members[pre.group_start[g]:pre.group_start[g + 1]].tolist()
            unit_of[group] = group[0]
            members[group[0]] = group

    def shuffled_units(tasks: np.ndarray) -> np.ndarray:
        """``tasks`` with their whole precedence groups, units in random order, each group in topological order."""
        units = np.unique(unit_of[tasks]) if len(tasks) else np.zeros(0, np.int64)
        rng.shuffle(units)
        return np.array([t for u in units.tolist() for t in members.get(u, [u])], dtype=np.int64)

    def construct() -> None:
        """Append a randomised construction (tasks in random order, each slot where the plan costs least)."""
        routes = np.zeros((m, p), dtype=np.int64)
        lens = np.zeros(m, dtype=np.int64)
        kk[:] = 0
        ok, _ = sk.recreate(pb, routes, lens, kk, need, shuffled_units(np.arange(p)), work)
        kk[:] = need
        if not ok:  # precedence left a task no place: mutate a copy of the best instead
            best = min(pop, key=lambda ind: (ind[2], ind[3]))
            routes, lens = best[0].copy(), best[1].copy()
        cj, cs = improve(routes, lens)
        pop.append((routes, lens, cj, cs))

    max_removed = max(3, p // 8)
    history: list[float] = []
    evaluations = len(pop)
    done = 0
    step = 0
    stopped = out_of_time()
    while p > 0 and done < generations and not stopped:
        for _ in range(population):
            if out_of_time():
                stopped = True
                break
            step += 1
            if len(pop) < population and step % 2:  # the population fills up while children are already made
                construct()
                evaluations += 1
                continue
            a, b = rng.integers(0, len(pop), size=2)
            parent = pop[a] if (pop[a][2], pop[a][3]) <= (pop[b][2], pop[b][3]) else pop[b]
            routes, lens = parent[0].copy(), parent[1].copy()
            busy = np.flatnonzero(lens)
            if rng.random() < 0.5 and len(busy):  # a whole route (its tasks' slots on other robots too)
                a = int(busy[rng.integers(0, len(busy))])
                removed = shuffled_units(routes[a, :lens[a]].copy())
            else:  # a random task and its nearest tasks
                seed_task = int(rng.integers(0, p))
                n_removed = int(rng.integers(1, max_removed + 1))
                removed = shuffled_units(np.concatenate([[seed_task], nearest[seed_task, :n_removed - 1]]).astype(np.int64))
            sk.ruin(removed, routes, lens, kk)
            ok, _ = sk.recreate(pb, routes, lens, kk, need, removed, work)
            kk[:] = need
            evaluations += 1
            if not ok:
                continue
            cj, cs = improve(routes, lens)
            worst = max(range(len(pop)), key=lambda i: (pop[i][2], pop[i][3]))
            if sk.better(cj, cs, pop[worst][2], pop[worst][3]) and not any(
                    ind[2] == cj and ind[3] == cs for ind in pop):
                pop[worst] = (routes, lens, cj, cs)
        else:
            done += 1
            history.append(min(ind[2] for ind in pop))
    best = min(pop, key=lambda ind: (ind[2], ind[3]))
    lengths = best[1].copy()
    flat = np.concatenate([best[0][a, :lengths[a]] for a in range(m)]) if m else np.zeros(0, np.int64)
    return flat.astype(np.int64), lengths, done, evaluations, np.asarray(history, dtype=np.float64)


@cache
def _warm_up_sync() -> None:
    _search_sync(tiny_state(sync=True), np.random.default_rng(0), population=2, generations=1, time_limit_s=None,
                 warm_start=None)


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
    if state.has_sync:
        _warm_up_sync()
    else:
        _warm_up(state.constrained)
    t0 = time.perf_counter()
    search = _search_sync if state.has_sync else _search
    flat, lengths, done, evaluations, history = search(state, rng, population=int(population),
                                                        generations=int(generations), time_limit_s=time_limit_s,
                                                        warm_start=warm_start)
    seconds = time.perf_counter() - t0
    return make_plan(state, state.from_flat(flat, lengths), "memetic", seconds=seconds, generations=done,
                     population=int(population), evaluations=evaluations, history=history)
