"""A small graph helper shared by the scenario checks and the planners (private: no public API).

:func:`find_cycle` is the one cycle search behind :class:`scenarios.scenario.Scenario`'s precedence check
(``precedence: cycle a -> b -> ...``) and :func:`planners.problem.deadlock_cycle`.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping
from typing import TypeVar

N = TypeVar("N", bound=Hashable)
L = TypeVar("L")


def find_cycle(successors: Mapping[N, Iterable[tuple[N, L]]]) -> list[tuple[N, L]] | None:
    """One directed cycle of the graph ``successors`` (``node -> [(next node, edge label), ...]``), or ``None``.

    The cycle comes as ``[(node, label), ...]``: ``label`` is the edge's from ``node`` to the next entry's node
    (cyclically). The search is an iterative depth-first search, deterministic: roots in sorted order (the
    keys of ``successors``; nodes must sort), successors in the order given; the first edge back to a node on
    the current path closes the cycle reported. A node that is no key has no successors. Parallel edges and
    self-loops (a cycle of one entry) are allowed."""
    state: dict[N, int] = {}  # 1: on the DFS path, 2: done
    for root in sorted(successors):  # type: ignore[type-var]
        if state.get(root):
            continue
        path: list[tuple[N, L]] = []  # (node, label of the edge leaving it along the path)
        stack = [(root, iter(successors.get(root, ())))]
        state[root] = 1
        while stack:
            t, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[t] = 2
                stack.pop()
                if path:
                    path.pop()
                continue
            u, label = nxt
            if state.get(u) == 1:
                path.append((t, label))
                nodes = [x for x, _ in path]
                return path[nodes.index(u):]
            if not state.get(u):
                path.append((t, label))
                state[u] = 1
                stack.append((u, iter(successors.get(u, ()))))
    return None
