"""Regret insertion for min-max routing: the fast constructive planner (``--planner greedy``).

Every unassigned task is scored, for every capable live robot, by the robot's finish
time after cheapest insertion of the task into its route. Each step inserts the task
with the largest regret (second-best minus best finish time; infinite when only one
robot can do it, ties to the larger best finish) into its best robot, then re-scores
only that robot's column. Deterministic, no randomness, O(p^2 m L) in numba.

With precedence (:func:`regret_insertion_groups`), a group of linked tasks is one unit:
its robot must hold every capability it needs, and it is scored and inserted as a whole
by :func:`planners._kernels.insert_group` (its tasks in topological order, each at its
cheapest position after its predecessors), so every plan keeps each group on one robot in
order. States without pending precedence take the plain kernel unchanged. The score is
the robot's finish time in both cases, also for objectives with a sum term (a constructive
heuristic; the search planners optimise the scenario's objective).

With synchronized tasks (a pending task needs ``k >= 2`` robots, :mod:`planners.sync`), two
constructions run and the better plan by ``(J, sum of finish times)`` is returned:

- *append* (:func:`planners._sync_kernels.greedy`): each step takes, over the tasks whose
  precedence predecessors are placed, the task that can finish first when appended to the
  routes of the ``k`` allowed robots that can arrive first (its common start is the ``k``-th
  earliest arrival; a task after a precedence predecessor goes to that task's robot), and
  appends it to those routes. Every robot serves its tasks in the one global order of the
  steps, so this plan never deadlocks.
- *insertion* (:func:`planners._sync_kernels.recreate`): synchronized tasks first (most robots
  first), then the others farthest first (distance from the nearest allowed robot); each slot
  of a task goes, one after another, where the whole plan costs least among the route ends and
  the places next to one of its :data:`NEIGHBORS` nearest tasks (:func:`candidate_lists`:
  granular, as the memetic's moves), every candidate timed by the synchronized schedule (a
  deadlocking candidate is never taken).

``work`` then counts (task, robot) arrivals plus insertion candidates evaluated.
"""

from __future__ import annotations

import time
from functools import cache

import numpy as np
from numba import njit

from planners import _kernels
from planners._memetic_kernels import nearest_tasks
from planners.problem import (
    Plan,
    PlanningState,
    PrecedenceArrays,
    ProblemArrays,
    make_plan,
    tiny_state,
)

NEIGHBORS = 16  # granular neighbourhoods: a task goes next to one of its k nearest tasks only


def candidate_lists(dist_tt: np.ndarray, k: int = NEIGHBORS) -> np.ndarray:
    """(p, min(k, p - 1)) int64: each task's k nearest other tasks, ordered by (distance, index)."""
    p = dist_tt.shape[0]
    k = min(k, p - 1)
    if k <= 0:
        return np.zeros((p, 0), dtype=np.int64)
    return nearest_tasks(np.ascontiguousarray(dist_tt), k)


@njit(cache=True)
def _top_two(cost, j):
    """(best, second best, robot of best) of column ``j`` of ``cost`` (m, p), robots scanned in order."""
    f1 = np.inf
    f2 = np.inf
    a1 = -1
    for a in range(cost.shape[0]):
        c = cost[a, j]
        if c < f1:
            f2 = f1
            f1 = c
            a1 = a
        elif c < f2:
            f2 = c
    return f1, f2, a1


@njit(cache=True)
def regret_insertion(dist_tt, dist_from_start, dist_to_end, empty_cost, speed, duration, ready, capable):
    """Returns (flat, lengths, work): routes as concatenated local indices, per-robot lengths, and
    :data:`WORK_UNIT` steps (insertion positions evaluated + regret-table entries read).

    Each task's best and second-best finish times are cached and re-scanned over the robots only
    when the robot that just changed was among them or now enters them: the same choices as
    re-scanning every task at every step, in O(p m) less time per step. ``work`` still counts the
    plain algorithm's steps (m table entries per task and step), so the ``work`` latency model
    keeps its calibration and its results.
    """
    m, p = capable.shape
    work = 0
    routes = np.zeros((m, p), dtype=np.int64)
    lengths = np.zeros(m, dtype=np.int64)
    cost = np.full((m, p), np.inf)
    pos = np.zeros((m, p), dtype=np.int64)
    for a in range(m):
        for j in range(p):
            if capable[a, j]:
                pos[a, j], cost[a, j] = _kernels.best_insertion(a, routes[a], 0, j, dist_tt, dist_from_start, dist_to_end,
                                                               empty_cost, speed, duration, ready)
                work += 1
    first = np.empty(p)
    second = np.empty(p)
    first_robot = np.empty(p, dtype=np.int64)
    for j in range(p):
        first[j], second[j], first_robot[j] = _top_two(cost, j)
    assigned = np.zeros(p, dtype=np.bool_)
    for _ in range(p):
        best_j = -1
        best_regret = -1.0
        best_first = 0.0
        best_a = -1
        for j in range(p):
            if assigned[j]:
                continue
            work += m
            f1 = first[j]
            f2 = second[j]
            regret = f2 - f1 if f2 < np.inf else np.inf
            if best_j < 0 or regret > best_regret or (regret == best_regret and f1 > best_first):
                best_j, best_regret, best_first, best_a = j, regret, f1, first_robot[j]
        j, a = best_j, best_a
        if a < 0:  # every cost of task j is inf (no capable robot): pos[-1, j] would be the last robot's
            raise ValueError("regret_insertion: a task no live robot can do")
        at = pos[a, j]
        n = lengths[a]
        for i in range(n, at, -1):
            routes[a, i] = routes[a, i - 1]
        routes[a, at] = j
        lengths[a] = n + 1
        assigned[j] = True
        # Re-score robot a's column: _kernels.best_insertion written out with the route's time computed once
        # (same operations, so the same values; a call per task costs more than the insertion itself).
        route = routes[a]
        n = lengths[a]
        base = _kernels.route_time(a, route, n, dist_tt, dist_from_start, dist_to_end, empty_cost, speed, duration,
                                   ready)
        first_task = route[0]
        last = route[n - 1]
        for k in range(p):
            if not assigned[k] and capable[a, k]:
                was_top = first_robot[k] == a or cost[a, k] <= second[k]
                row = dist_tt[k]
                best_pos = 0
                best_delta = dist_from_start[a, k] + row[first_task] - dist_from_start[a, first_task]
                for at in range(1, n):
                    u = route[at - 1]
                    w = route[at]
                    delta = row[u] + row[w] - dist_tt[u, w]
                    if delta < best_delta:
                        best_delta = delta
                        best_pos = at
                delta = row[last] + dist_to_end[a, k] - dist_to_end[a, last]
                if delta < best_delta:
                    best_delta = delta
                    best_pos = n
                pos[a, k] = best_pos
                cost[a, k] = base + best_delta / speed[a] + duration[k]
                work += n + 1
                if was_top or cost[a, k] <= second[k]:
                    first[k], second[k], first_robot[k] = _top_two(cost, k)
    flat = np.empty(p, dtype=np.int64)
    at = 0
    for a in range(m):
        flat[at:at + lengths[a]] = routes[a, :lengths[a]]
        at += lengths[a]
    return flat, lengths, work


WORK_UNIT = "greedy steps (insertion positions evaluated + regret-table entries read)"
SYNC_WORK_UNIT = "greedy steps (task-robot arrivals + insertion candidates evaluated)"  # states with synchronized tasks
"""What :attr:`Plan.work <planners.problem.Plan.work>` counts for ``greedy``."""


@njit(cache=True)
def _unit_work(u, n_groups, n_route, group_start):
    """Insertion positions :func:`_unit_score` evaluates for unit ``u`` in a route of ``n_route`` tasks (each task
    of a group scans its whole growing route, an upper bound on its precedence window): its ``work``."""
    if u >= n_groups:
        return n_route + 1
    s = group_start[u + 1] - group_start[u]
    return s * (n_route + 1) + s * (s - 1) // 2


@njit(cache=True)
def _unit_score(a, u, n_groups, single, routes, lengths, buf, dist_tt, dist_from_start, dist_to_end, empty_cost,
                speed, duration, ready, group_of, group_start, group_members, pred_start, pred_list, succ_start,
                succ_list):
    """(position for a single task or -1, finish time of robot ``a`` after inserting unit ``u``)."""
    if u >= n_groups:
        return _kernels.best_insertion(a, routes[a], lengths[a], single[u - n_groups], dist_tt, dist_from_start,
                                       dist_to_end, empty_cost, speed, duration, ready)
    _, t = _kernels.insert_group(a, routes[a], lengths[a], u, buf, dist_tt, dist_from_start, dist_to_end, empty_cost,
                                 speed, duration, ready, group_of, group_start, group_members, pred_start, pred_list,
                                 succ_start, succ_list)
    return -1, t


@njit(cache=True)
def regret_insertion_groups(dist_tt, dist_from_start, dist_to_end, empty_cost, speed, duration, ready, capable,
                            group_of, group_start, group_members, pred_start, pred_list, succ_start, succ_list):
    """:func:`regret_insertion` over units: precedence groups (inserted whole) and the other single tasks.

    Returns (flat, lengths, work), ``work`` counted as :func:`regret_insertion` counts it (insertion positions
    evaluated, :func:`_unit_work`, + m table entries per unassigned unit and step)."""
    m, p = capable.shape
    work = 0
    n_groups = group_start.shape[0] - 1
    single = np.flatnonzero(group_of < 0)
    n_units = n_groups + single.shape[0]
    unit_ok = np.zeros((m, n_units), dtype=np.bool_)
    for a in range(m):
        for g in range(n_groups):
            ok = True
            for k in range(group_start[g], group_start[g + 1]):
                ok = ok and capable[a, group_members[k]]
            unit_ok[a, g] = ok
        for i in range(single.shape[0]):
            unit_ok[a, n_groups + i] = capable[a, single[i]]
    routes = np.zeros((m, p + 1), dtype=np.int64)
    lengths = np.zeros(m, dtype=np.int64)
    buf = np.zeros(p + 1, dtype=np.int64)
    cost = np.full((m, n_units), np.inf)
    pos = np.zeros((m, n_units), dtype=np.int64)
    for a in range(m):
        for u in range(n_units):
            if unit_ok[a, u]:
                work += _unit_work(u, n_groups, 0, group_start)
                pos[a, u], cost[a, u] = _unit_score(a, u, n_groups, single, routes, lengths, buf, dist_tt,
                                                    dist_from_start, dist_to_end, empty_cost, speed, duration, ready,
                                                    group_of, group_start, group_members, pred_start, pred_list,
                                                    succ_start, succ_list)
    assigned = np.zeros(n_units, dtype=np.bool_)
    for _ in range(n_units):
        best_u = -1
        best_regret = -1.0
        best_first = 0.0
        best_a = -1
        for u in range(n_units):
            if assigned[u]:
                continue
            work += m
            f1, f2, a1 = _top_two(cost, u)
            regret = f2 - f1 if f2 < np.inf else np.inf
            if best_u < 0 or regret > best_regret or (regret == best_regret and f1 > best_first):
                best_u, best_regret, best_first, best_a = u, regret, f1, a1
        u, a = best_u, best_a
        if a < 0:  # a unit no live robot can do: the planning state's feasibility check lets none through
            raise ValueError("regret_insertion_groups: a unit without a capable robot")
        if u >= n_groups:
            lengths[a] = _kernels.insert_at(routes[a], lengths[a], single[u - n_groups], pos[a, u])
        else:
            n, _ = _kernels.insert_group(a, routes[a], lengths[a], u, buf, dist_tt, dist_from_start, dist_to_end,
                                         empty_cost, speed, duration, ready, group_of, group_start, group_members,
                                         pred_start, pred_list, succ_start, succ_list)
            routes[a, :n] = buf[:n]
            lengths[a] = n
        assigned[u] = True
        for v in range(n_units):
            if not assigned[v] and unit_ok[a, v]:
                work += _unit_work(v, n_groups, lengths[a], group_start)
                pos[a, v], cost[a, v] = _unit_score(a, v, n_groups, single, routes, lengths, buf, dist_tt,
                                                    dist_from_start, dist_to_end, empty_cost, speed, duration, ready,
                                                    group_of, group_start, group_members, pred_start, pred_list,
                                                    succ_start, succ_list)
    flat = np.empty(p, dtype=np.int64)
    at = 0
    for a in range(m):
        flat[at:at + lengths[a]] = routes[a, :lengths[a]]
        at += lengths[a]
    return flat, lengths, work


def greedy_flat(arrays: ProblemArrays, precedence: PrecedenceArrays | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Regret-insertion routes for a planning state's arrays, as (flat local indices, lengths).

    ``precedence`` (:attr:`PlanningState.precedence`) with pending groups selects the group-aware kernel.
    """
    return _greedy(arrays, precedence)[:2]


def _greedy(arrays: ProblemArrays, precedence: PrecedenceArrays | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """(flat, lengths, work) of the plain or the group-aware kernel."""
    a = arrays
    if precedence is not None and precedence.n_groups:
        c = precedence
        return regret_insertion_groups(a.dist_tt, a.dist_from_start, a.dist_to_end, a.empty_cost, a.speed, a.duration,
                                       a.ready, a.capable, c.group_of, c.group_start, c.group_members, c.pred_start,
                                       c.pred_list, c.succ_start, c.succ_list)
    return regret_insertion(a.dist_tt, a.dist_from_start, a.dist_to_end, a.empty_cost, a.speed, a.duration, a.ready,
                            a.capable)


def plan_greedy(state: PlanningState, *, seed=0, population=None, generations=None, time_limit_s=None,
                warm_start=None) -> Plan:
    """Regret-insertion plan for ``state``; deterministic, so ``seed`` and the budgets are ignored.

    A ``warm_start`` plan is returned instead when it is better. ``seconds`` excludes
    the one-time numba compilation / cache load; ``work`` counts :data:`WORK_UNIT`.
    """
    if state.has_sync:
        return _plan_greedy_sync(state, warm_start)
    _compile()
    t0 = time.perf_counter()
    flat, lengths, work = _greedy(state.arrays, state.precedence if state.scenario.has_precedence else None)
    routes = state.from_flat(flat, lengths)
    if warm_start is not None and state.objective(warm_start) < state.objective(routes):
        routes = warm_start
    return make_plan(state, routes, "greedy", seconds=time.perf_counter() - t0, work=int(work), work_unit=WORK_UNIT)



def greedy_sync_routes(state: PlanningState) -> tuple[np.ndarray, np.ndarray, int]:
    """(routes (m, p) local indices, lens (m,), work) of the construction for a state with synchronized tasks:
    the better (by ``(J, sum of finish times)``) of the append plan and the insertion plan (module docstring)."""
    from planners import _sync_kernels, sync

    p = state.n_pending
    pb = sync.planner_problem(state, sync.near_matrix(candidate_lists(state.arrays.dist_tt)))
    need = state.task_robots_required.astype(np.int64)
    appended, lens, work = _sync_kernels.greedy(pb, need)
    if int(lens.sum()) != int(need.sum()):  # PlanningState's checks make this unreachable
        raise ValueError("greedy: some task found no robots that can take it")
    m = appended.shape[0]
    arr = state.arrays
    reach = np.where(pb[12], arr.dist_from_start, np.inf).min(axis=0) if p else np.zeros(0)
    order = np.lexsort((np.arange(p), -reach, -need)).astype(np.int64)  # synchronized first, then farthest first
    inserted = np.zeros((m, max(p, 1)), np.int64)
    ins_lens = np.zeros(m, np.int64)
    kk = np.zeros(p, np.int64)
    scratch = sync.scratch(state)
    ok, evals = _sync_kernels.recreate(pb, inserted, ins_lens, kk, need, order, scratch)
    work += int(evals)
    kk[:] = need
    if ok:
        j_ins, s_ins = _sync_kernels.cost(pb, inserted, ins_lens, need, *scratch)
        j_app, s_app = _sync_kernels.cost(pb, appended, lens, need, *scratch)
        if _sync_kernels.better(j_ins, s_ins, j_app, s_app):
            return inserted, ins_lens, int(work)
    return appended, lens, int(work)


def _plan_greedy_sync(state: PlanningState, warm_start) -> Plan:
    _compile_sync()
    t0 = time.perf_counter()
    routes, lens, work = greedy_sync_routes(state)
    plan_routes = tuple(state.task_ids[routes[a, :lens[a]]].copy() for a in range(len(lens)))
    if warm_start is not None and state.objective(warm_start) < state.objective(plan_routes):
        plan_routes = warm_start
    return make_plan(state, plan_routes, "greedy", seconds=time.perf_counter() - t0, work=work,
                     work_unit=SYNC_WORK_UNIT)


@cache
def _compile_sync() -> None:
    greedy_sync_routes(tiny_state(sync=True))


@cache
def _compile() -> None:
    greedy_flat(tiny_state().arrays)
    state = tiny_state(precedence=True)
    greedy_flat(state.arrays, state.precedence)
