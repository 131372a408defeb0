"""numba kernels of the memetic planner for constrained states: precedence and/or a sum term in the objective.

Used by :mod:`planners.memetic` when :attr:`PlanningState.constrained` (pending precedence
pairs, or ``objective_weights[1] > 0``); unconstrained states keep the min-max kernels of
:mod:`planners._memetic_kernels`, so they do not pay for these checks.

Terms. ``pb`` is the problem tuple ``(dist_tt, dist_from_start, dist_to_end, empty_cost,
speed, duration, ready, capable)`` of :class:`planners.problem.ProblemArrays`; ``pc`` is
``(group_of, group_start, group_members, pred_start, pred_list, succ_start, succ_list)`` of
:class:`planners.problem.PrecedenceArrays`. A *unit* is a precedence group (tasks linked by
pairs, always on one robot) or a task in no pair. ``J = w_max * max + w_sum * sum`` of the
live robots' finish times (:func:`planners._kernels.objective`).

Every operator keeps feasibility: units only go whole to a live robot holding all their
capabilities, and a task only sits after its predecessors.

- :func:`recreate`: insert removed units, in random order, each where ``J`` grows least
  (a group by :func:`planners._kernels.insert_group`);
- mutations (:func:`mutate`): ruin-and-recreate of a random set of units, of a task and its
  nearest neighbours (their units), or of a whole route; relocation of one random unit to
  a random capable robot;
- :func:`local_search`: inside each route, or-opt (segments of 1-3 tasks) and 2-opt, kept
  when the route's finish time drops and its order stays precedence-feasible; between
  routes, the relocation of a unit and the swap of two single tasks (each at its cheapest
  position), kept when ``J`` drops. Repeated until no move improves.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from planners import _kernels

EPS = 1e-9


@njit(cache=True, inline="always")
def _d(a, x, y, n_route, pb):
    """Distance between route positions' tasks, ``x = -1`` the robot's start, ``y = -2`` its route end."""
    dist_tt, dist_from_start, dist_to_end = pb[0], pb[1], pb[2]
    if x == -1:
        if y == -2:
            return pb[3][a]
        return dist_from_start[a, y]
    if y == -2:
        return dist_to_end[a, x]
    return dist_tt[x, y]


@njit(cache=True)
def route_finish(a, route, n, pb):
    return _kernels.route_time(a, route, n, pb[0], pb[1], pb[2], pb[3], pb[4], pb[5], pb[6])


@njit(cache=True)
def objective_with(finish, alive, w_max, w_sum, a, fa, b, fb):
    """J with robot ``a``'s finish replaced by ``fa`` and ``b``'s by ``fb`` (``b = -1``: only ``a``)."""
    top = 0.0
    total = 0.0
    for r in range(finish.shape[0]):
        if not alive[r]:
            continue
        f = finish[r]
        if r == a:
            f = fa
        elif r == b:
            f = fb
        top = max(top, f)
        total += f
    return w_max * top + w_sum * total


@njit(cache=True)
def unit_capable(a, t, pb, pc):
    """True when robot ``a`` can do the unit of task ``t`` (its whole group)."""
    capable = pb[7]
    g = pc[0][t]
    if g < 0:
        return capable[a, t]
    for k in range(pc[1][g], pc[1][g + 1]):
        if not capable[a, pc[2][k]]:
            return False
    return True


@njit(cache=True)
def has_groups(route, n, pc):
    for k in range(n):
        if pc[0][route[k]] >= 0:
            return True
    return False


@njit(cache=True)
def remove_unit(route, n, t, pc, out):
    """``route[:n]`` without the unit of task ``t``, into ``out``; returns the new length."""
    g = pc[0][t]
    k = 0
    for i in range(n):
        u = route[i]
        if u == t or (g >= 0 and pc[0][u] == g):
            continue
        out[k] = u
        k += 1
    return k


@njit(cache=True)
def insert_unit(a, route, n, t, pb, pc, out):
    """Copy ``route[:n]`` into ``out`` with the unit of task ``t`` inserted cheaply; returns (length, finish)."""
    g = pc[0][t]
    if g >= 0:
        return _kernels.insert_group(a, route, n, g, out, pb[0], pb[1], pb[2], pb[3], pb[4], pb[5], pb[6], pc[0],
                                     pc[1], pc[2], pc[3], pc[4], pc[5], pc[6])
    pos, f = _kernels.best_insertion(a, route, n, t, pb[0], pb[1], pb[2], pb[3], pb[4], pb[5], pb[6])
    for i in range(pos):
        out[i] = route[i]
    out[pos] = t
    for i in range(pos, n):
        out[i + 1] = route[i]
    return n + 1, f


@njit(cache=True)
def recreate(units, n_units, routes, lens, finish, pb, pc, alive, w_max, w_sum, buf):
    """Insert the units of tasks ``units[:n_units]`` (not in any route) in that order, each where J grows least."""
    m = lens.shape[0]
    for k in range(n_units):
        t = units[k]
        best_a = -1
        best_j = np.inf
        best_f = 0.0
        for a in range(m):
            if not alive[a] or not unit_capable(a, t, pb, pc):
                continue
            _, f = insert_unit(a, routes[a], lens[a], t, pb, pc, buf)
            j = objective_with(finish, alive, w_max, w_sum, a, f, -1, 0.0)
            if j < best_j:
                best_j, best_a, best_f = j, a, f
        n, _ = insert_unit(best_a, routes[best_a], lens[best_a], t, pb, pc, buf)
        routes[best_a, :n] = buf[:n]
        lens[best_a] = n
        finish[best_a] = best_f


@njit(cache=True)
def _take_units(tasks, n_tasks, routes, lens, finish, pb, pc, removed, units, buf):
    """Remove the units of ``tasks[:n_tasks]`` from their routes; their representatives go to ``units``
    (one task per unit); ``removed`` marks removed tasks. Returns the number of units."""
    m = lens.shape[0]
    n_units = 0
    for k in range(n_tasks):
        t = tasks[k]
        if removed[t]:
            continue
        for a in range(m):
            n = lens[a]
            found = False
            for i in range(n):
                if routes[a, i] == t:
                    found = True
                    break
            if found:
                g = pc[0][t]
                for i in range(n):
                    u = routes[a, i]
                    if u == t or (g >= 0 and pc[0][u] == g):
                        removed[u] = True
                nn = remove_unit(routes[a], n, t, pc, buf)
                routes[a, :nn] = buf[:nn]
                lens[a] = nn
                finish[a] = route_finish(a, routes[a], nn, pb)
                units[n_units] = t
                n_units += 1
                break
    return n_units


@njit(cache=True)
def random_plan(routes, lens, finish, pb, pc, alive, w_max, w_sum, units, buf):
    """A random feasible plan: every unit, in random order, where J grows least."""
    m, p = routes.shape[0], pb[5].shape[0]
    for a in range(m):
        lens[a] = 0
        finish[a] = route_finish(a, routes[a], 0, pb)
    order = np.random.permutation(p)
    seen = np.zeros(pc[1].shape[0], dtype=np.bool_)
    n_units = 0
    for t in order:
        g = pc[0][t]
        if g >= 0:
            if seen[g]:
                continue
            seen[g] = True
        units[n_units] = t
        n_units += 1
    recreate(units, n_units, routes, lens, finish, pb, pc, alive, w_max, w_sum, buf)


@njit(cache=True)
def mutate(kind, routes, lens, finish, pb, pc, alive, w_max, w_sum, near, max_removed, removed, tasks, units, buf):
    """Apply mutation ``kind`` (0 random ruin, 1 related ruin, 2 route ruin, 3 unit relocation) in place."""
    m, p = routes.shape[0], pb[5].shape[0]
    if p == 0:
        return
    removed[:] = False
    n_tasks = 0
    if kind == 0:
        k = 1 + np.random.randint(max_removed)
        for _ in range(k):
            tasks[n_tasks] = np.random.randint(p)
            n_tasks += 1
    elif kind == 1:
        seed = np.random.randint(p)
        k = 1 + np.random.randint(max_removed)
        tasks[0] = seed
        n_tasks = 1
        for i in range(min(k - 1, near.shape[1])):
            tasks[n_tasks] = near[seed, i]
            n_tasks += 1
    elif kind == 2:
        a = np.random.randint(m)
        for _ in range(m):
            if lens[a] > 0:
                break
            a = (a + 1) % m
        for i in range(lens[a]):
            tasks[n_tasks] = routes[a, i]
            n_tasks += 1
    else:
        t = np.random.randint(p)
        n_units = _take_units(np.array([t]), 1, routes, lens, finish, pb, pc, removed, units, buf)
        cand = 0
        for a in range(m):
            if alive[a] and unit_capable(a, t, pb, pc):
                cand += 1
        pick = np.random.randint(cand)
        for a in range(m):
            if alive[a] and unit_capable(a, t, pb, pc):
                if pick == 0:
                    n, f = insert_unit(a, routes[a], lens[a], t, pb, pc, buf)
                    routes[a, :n] = buf[:n]
                    lens[a] = n
                    finish[a] = f
                    break
                pick -= 1
        return
    n_units = _take_units(tasks, n_tasks, routes, lens, finish, pb, pc, removed, units, buf)
    perm = np.random.permutation(n_units)
    shuffled = units[:n_units][perm].copy()
    recreate(shuffled, n_units, routes, lens, finish, pb, pc, alive, w_max, w_sum, buf)


@njit(cache=True)
def _intra(a, routes, lens, finish, pb, pc, buf, where):
    """or-opt and 2-opt inside route ``a`` until neither lowers its finish time; True if changed."""
    changed = False
    speed = pb[4][a]
    improved = True
    while improved:
        improved = False
        n = lens[a]
        r = routes[a]
        grouped = has_groups(r, n, pc)
        # 2-opt: reverse r[i..j]
        for i in range(n - 1):
            if improved:
                break
            prev = r[i - 1] if i > 0 else -1
            for j in range(i + 1, n):
                nxt = r[j + 1] if j + 1 < n else -2
                delta = (_d(a, prev, r[j], n, pb) + _d(a, r[i], nxt, n, pb) - _d(a, prev, r[i], n, pb)
                         - _d(a, r[j], nxt, n, pb))
                if delta / speed < -EPS * (1.0 + finish[a]):
                    for k in range(n):
                        buf[k] = r[k]
                    for k in range(j - i + 1):
                        buf[i + k] = r[j - k]
                    if grouped and not _kernels.route_respects_precedence(buf, n, pc[0], pc[3], pc[4], where):
                        continue
                    r[:n] = buf[:n]
                    finish[a] = route_finish(a, r, n, pb)
                    improved = changed = True
                    break
        if improved:
            continue
        # or-opt: move r[i..i+s-1] before position q of the remaining route
        for s in range(1, 4):
            if improved:
                break
            for i in range(n - s + 1):
                if improved:
                    break
                prev = r[i - 1] if i > 0 else -1
                nxt = r[i + s] if i + s < n else -2
                gain = _d(a, prev, r[i], n, pb) + _d(a, r[i + s - 1], nxt, n, pb) - _d(a, prev, nxt, n, pb)
                for q in range(n - s + 1):
                    if q == i:
                        continue
                    u = -1
                    if q > 0:
                        u = r[q - 1] if q - 1 < i else r[q - 1 + s]
                    v = -2
                    if q < n - s:
                        v = r[q] if q < i else r[q + s]
                    cost = _d(a, u, r[i], n, pb) + _d(a, r[i + s - 1], v, n, pb) - _d(a, u, v, n, pb)
                    if (cost - gain) / speed < -EPS * (1.0 + finish[a]):
                        k = 0
                        rk = 0
                        for x in range(n):  # the route without the segment, the segment put back before rk == q
                            if i <= x < i + s:
                                continue
                            if rk == q:
                                for y in range(s):
                                    buf[k + y] = r[i + y]
                                k += s
                            buf[k] = r[x]
                            k += 1
                            rk += 1
                        if rk == q:
                            for y in range(s):
                                buf[k + y] = r[i + y]
                        if grouped and not _kernels.route_respects_precedence(buf, n, pc[0], pc[3], pc[4], where):
                            continue
                        r[:n] = buf[:n]
                        finish[a] = route_finish(a, r, n, pb)
                        improved = changed = True
                        break
    return changed


@njit(cache=True)
def local_search(routes, lens, finish, pb, pc, alive, w_max, w_sum, buf_a, buf_b, where):
    """Intra-route or-opt / 2-opt, then inter-route unit relocation and single-task swaps, until none improves J."""
    m = lens.shape[0]
    for a in range(m):
        if alive[a]:
            _intra(a, routes, lens, finish, pb, pc, buf_a, where)
    current = _kernels.objective(finish, alive, w_max, w_sum)
    improved = True
    while improved:
        improved = False
        for a in range(m):
            if improved:
                break
            if not alive[a]:
                continue
            for i in range(lens[a]):
                if improved:
                    break
                t = routes[a, i]
                g = pc[0][t]
                if g >= 0 and pc[2][pc[1][g]] != t:  # a group is moved once, from its first task
                    continue
                na = remove_unit(routes[a], lens[a], t, pc, buf_a)
                fa = route_finish(a, buf_a, na, pb)
                for b in range(m):
                    if b == a or not alive[b] or not unit_capable(b, t, pb, pc):
                        continue
                    nb, fb = insert_unit(b, routes[b], lens[b], t, pb, pc, buf_b)
                    j = objective_with(finish, alive, w_max, w_sum, a, fa, b, fb)
                    if j < current - EPS * (1.0 + current):
                        routes[a, :na] = buf_a[:na]
                        lens[a] = na
                        finish[a] = fa
                        routes[b, :nb] = buf_b[:nb]
                        lens[b] = nb
                        finish[b] = fb
                        _intra(a, routes, lens, finish, pb, pc, buf_a, where)
                        _intra(b, routes, lens, finish, pb, pc, buf_a, where)
                        current = _kernels.objective(finish, alive, w_max, w_sum)
                        improved = True
                        break
        if improved:
            continue
        # swaps of two single tasks between routes: from the longest route (min-max), from every route when J
        # has a sum term (a shorter route's savings count then)
        longest = -1
        for r in range(m):
            if alive[r] and (longest < 0 or finish[r] > finish[longest]):
                longest = r
        for a in range(m):
            if improved:
                break
            if not alive[a] or (w_sum == 0.0 and a != longest):
                continue
            for i in range(lens[a]):
                if improved:
                    break
                t = routes[a, i]
                if pc[0][t] >= 0:
                    continue
                na = remove_unit(routes[a], lens[a], t, pc, buf_a)
                for b in range(m):
                    if improved:
                        break
                    if b == a or not alive[b] or not pb[7][b, t]:
                        continue
                    for k in range(lens[b]):
                        u = routes[b, k]
                        if pc[0][u] >= 0 or not pb[7][a, u]:
                            continue
                        nb = remove_unit(routes[b], lens[b], u, pc, buf_b)
                        pos_a, fa = _kernels.best_insertion(a, buf_a, na, u, pb[0], pb[1], pb[2], pb[3], pb[4], pb[5],
                                                            pb[6])
                        pos_b, fb = _kernels.best_insertion(b, buf_b, nb, t, pb[0], pb[1], pb[2], pb[3], pb[4], pb[5],
                                                            pb[6])
                        j = objective_with(finish, alive, w_max, w_sum, a, fa, b, fb)
                        if j < current - EPS * (1.0 + current):
                            routes[a, :na] = buf_a[:na]
                            lens[a] = _kernels.insert_at(routes[a], na, u, pos_a)
                            finish[a] = fa
                            routes[b, :nb] = buf_b[:nb]
                            lens[b] = _kernels.insert_at(routes[b], nb, t, pos_b)
                            finish[b] = fb
                            _intra(a, routes, lens, finish, pb, pc, buf_a, where)
                            _intra(b, routes, lens, finish, pb, pc, buf_a, where)
                            current = _kernels.objective(finish, alive, w_max, w_sum)
                            improved = True
                            break
    return current


@njit(cache=True)
def init_population(seed, pop_routes, pop_lens, pop_finish, pop_j, first_random, pb, pc, alive, w_max, w_sum,
                    units, buf_a, buf_b, where):
    """Random feasible plans from index ``first_random`` on; every individual local-searched; J in ``pop_j``."""
    np.random.seed(seed)
    for k in range(pop_routes.shape[0]):
        if k >= first_random:
            random_plan(pop_routes[k], pop_lens[k], pop_finish[k], pb, pc, alive, w_max, w_sum, units, buf_a)
        pop_j[k] = local_search(pop_routes[k], pop_lens[k], pop_finish[k], pb, pc, alive, w_max, w_sum, buf_a, buf_b,
                                where)


@njit(cache=True)
def generation(seed, pop_routes, pop_lens, pop_finish, pop_j, pb, pc, alive, w_max, w_sum, near, max_removed,
               max_mutations, child_routes, child_lens, child_finish, removed, tasks, units, buf_a, buf_b, where):
    """One steady-state generation: ``population`` children (binary-tournament parent, 1..max_mutations
    mutations, local search); a child better than the worst individual, and not a duplicate of one, replaces it.
    Returns the number of children evaluated."""
    np.random.seed(seed)
    size = pop_routes.shape[0]
    for _ in range(size):
        x, y = np.random.randint(size), np.random.randint(size)
        parent = x if pop_j[x] <= pop_j[y] else y
        child_routes[:, :] = pop_routes[parent]
        child_lens[:] = pop_lens[parent]
        child_finish[:] = pop_finish[parent]
        for _ in range(1 + np.random.randint(max_mutations)):
            mutate(np.random.randint(4), child_routes, child_lens, child_finish, pb, pc, alive, w_max, w_sum, near,
                   max_removed, removed, tasks, units, buf_a)
        j = local_search(child_routes, child_lens, child_finish, pb, pc, alive, w_max, w_sum, buf_a, buf_b, where)
        worst = 0
        duplicate = False
        for k in range(size):
            if pop_j[k] > pop_j[worst]:
                worst = k
            if abs(pop_j[k] - j) <= EPS * (1.0 + j):
                duplicate = True
        if j < pop_j[worst] and not duplicate:
            pop_routes[worst] = child_routes
            pop_lens[worst] = child_lens
            pop_finish[worst] = child_finish
            pop_j[worst] = j
    return size


def search(state, rng: np.random.Generator, *, population: int, generations: int, time_limit_s: float | None,
           warm_start, max_mutations: int = 3) -> tuple[np.ndarray, np.ndarray, int, int, np.ndarray]:
    """The memetic search on a constrained state; returns (flat, lengths, generations done, evaluations,
    history of the best J per generation). The clock is read between individuals of the initial population and
    between generations (one local search is not interrupted: at n = 500 it takes a few seconds)."""
    import time

    from planners.greedy import greedy_flat

    t0 = time.perf_counter()
    arr, prec = state.arrays, state.precedence
    pb = (arr.dist_tt, arr.dist_from_start, arr.dist_to_end, arr.empty_cost, arr.speed, arr.duration, arr.ready,
          arr.capable)
    pc = (prec.group_of, prec.group_start, prec.group_members, prec.pred_start, prec.pred_list, prec.succ_start,
          prec.succ_list)
    w_max, w_sum = (float(w) for w in prec.weights)
    alive = arr.alive
    m, p = arr.capable.shape
    width = p + 1
    pop_routes = np.zeros((population, m, width), dtype=np.int64)
    pop_lens = np.zeros((population, m), dtype=np.int64)
    pop_finish = np.zeros((population, m))
    pop_j = np.zeros(population)

    def put(k: int, flat: np.ndarray, lengths: np.ndarray) -> None:
        at = 0
        for a in range(m):
            pop_routes[k, a, :lengths[a]] = flat[at:at + lengths[a]]
            at += lengths[a]
        pop_lens[k] = lengths
        for a in range(m):
            pop_finish[k, a] = route_finish(a, pop_routes[k, a], pop_lens[k, a], pb)

    put(0, *greedy_flat(arr, prec))
    first_random = 1
    if warm_start is not None:
        flat, lengths = state.to_flat(warm_start)
        if population > 1:
            put(1, flat, lengths)
            first_random = 2
        elif state.objective(warm_start) < state.objective(state.from_flat(*greedy_flat(arr, prec))):
            put(0, flat, lengths)
    units = np.zeros(width, dtype=np.int64)
    tasks = np.zeros(max(width, 64), dtype=np.int64)
    buf_a = np.zeros(width, dtype=np.int64)
    buf_b = np.zeros(width, dtype=np.int64)
    where = np.full(max(p, 1), -1, dtype=np.int64)
    removed = np.zeros(max(p, 1), dtype=np.bool_)
    k_near = min(max(p - 1, 0), 20)
    near = np.ascontiguousarray(np.argsort(arr.dist_tt, axis=1, kind="stable")[:, 1:1 + k_near]) if p else \
        np.zeros((0, 0), np.int64)
    built = 0
    for k in range(population):  # one individual at a time, so that a time limit holds inside the start too
        init_population(int(rng.integers(2**31)), pop_routes[k:k + 1], pop_lens[k:k + 1], pop_finish[k:k + 1],
                        pop_j[k:k + 1], 0 if k >= first_random else 1, pb, pc, alive, w_max, w_sum, units, buf_a,
                        buf_b, where)
        built = k + 1
        if time_limit_s is not None and time.perf_counter() - t0 >= time_limit_s:
            break
    best = int(np.argmin(pop_j[:built]))
    for k in range(built, population):  # out of time: the rest copy the best so far
        pop_routes[k], pop_lens[k], pop_finish[k], pop_j[k] = pop_routes[best], pop_lens[best], pop_finish[best], \
            pop_j[best]
    evaluations = built
    child_routes = np.zeros((m, width), dtype=np.int64)
    child_lens = np.zeros(m, dtype=np.int64)
    child_finish = np.zeros(m)
    max_removed = max(3, p // 8)
    history = []
    done = 0
    if p > 0:
        for _ in range(generations):
            if time_limit_s is not None and time.perf_counter() - t0 >= time_limit_s:
                break
            evaluations += generation(int(rng.integers(2**31)), pop_routes, pop_lens, pop_finish, pop_j, pb, pc, alive,
                                      w_max, w_sum, near, max_removed, max_mutations, child_routes, child_lens,
                                      child_finish, removed, tasks, units, buf_a, buf_b, where)
            done += 1
            history.append(pop_j.min())
    best = int(np.argmin(pop_j))
    lengths = pop_lens[best].copy()
    flat = np.concatenate([pop_routes[best, a, :lengths[a]] for a in range(m)]) if m else np.zeros(0, np.int64)
    return flat.astype(np.int64), lengths, done, evaluations, np.asarray(history, dtype=np.float64)
