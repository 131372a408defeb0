"""Policies by name: the strategies an experiment or ``glocal simulate --approach`` can pick.

Built in: ``glocal`` (:class:`~policies.willingness.WillingnessPolicy`), ``planner-only``,
``minmax-auction``, ``adaptive`` (:class:`~policies.adaptive.AdaptivePolicy`), ``learned`` (the checkpoint shipped in the repo, loaded lazily from
``policies.learned``), and any path ending in ``.zip`` (an SB3 checkpoint,
``policies.learned.LearnedPolicy.load(path)``). :func:`register_policy` adds one's own.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from policies.adaptive import AdaptivePolicy
from policies.base import Policy
from policies.minmax_auction import MinMaxAuctionPolicy
from policies.planner_only import PlannerOnlyPolicy
from policies.willingness import WillingnessPolicy

PolicyFactory = Callable[..., Policy]


def _learned_default(**kwargs: Any) -> Policy:
    return importlib.import_module("policies.learned").load_default(**kwargs)


def _learned_checkpoint(path: str, **kwargs: Any) -> Policy:
    return importlib.import_module("policies.learned").LearnedPolicy.load(path, **kwargs)


_FACTORIES: dict[str, PolicyFactory] = {
    "glocal": WillingnessPolicy,
    "planner-only": PlannerOnlyPolicy,
    "minmax-auction": MinMaxAuctionPolicy,
    "adaptive": AdaptivePolicy,
    "learned": _learned_default,
}
CHECKPOINT_SUFFIX = ".zip"


class _Names(Sequence):
    """A live, read-only view of the registered names (includes later registrations)."""

    def __getitem__(self, i):  # type: ignore[override]
        return tuple(_FACTORIES)[i]

    def __len__(self) -> int:
        return len(_FACTORIES)

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(_FACTORIES))

    def __contains__(self, name: object) -> bool:
        return name in _FACTORIES

    def __repr__(self) -> str:
        return repr(tuple(_FACTORIES))


POLICY_NAMES: Sequence[str] = _Names()


def register_policy(name: str, factory: PolicyFactory, *, replace: bool = False) -> None:
    """Make ``make_policy(name, **kwargs)`` return ``factory(**kwargs)``.

    Args:
        name: the approach name (not ending in ``.zip``, which means a checkpoint path).
        factory: a :class:`Policy` subclass or any callable returning a Policy.
        replace: allow overriding an existing name.
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name: expected a non-empty string, got {name!r}")
    if name.endswith(CHECKPOINT_SUFFIX):
        raise ValueError(f"name: {name!r} ends in {CHECKPOINT_SUFFIX}, which is reserved for checkpoint paths")
    if not callable(factory):
        raise TypeError(f"factory: expected a callable returning a Policy, got {type(factory).__name__}")
    if name in _FACTORIES and not replace:
        raise ValueError(f"name: policy {name!r} is already registered (pass replace=True to override)")
    _FACTORIES[name] = factory


def make_policy(name: str, **kwargs: Any) -> Policy:
    """A fresh policy by approach name or checkpoint path (``*.zip``); ``kwargs`` go to its factory."""
    if not isinstance(name, str):
        raise TypeError(f"policy: expected a name or a checkpoint path, got {type(name).__name__}")
    if name.endswith(CHECKPOINT_SUFFIX):
        policy = _learned_checkpoint(name, **kwargs)
    elif name in _FACTORIES:
        policy = _FACTORIES[name](**kwargs)
    else:
        raise ValueError(f"policy: unknown policy {name!r}; known: {', '.join(_FACTORIES)}, or a *{CHECKPOINT_SUFFIX} checkpoint path")
    if not (callable(getattr(policy, "act", None)) and callable(getattr(policy, "reset", None))):
        raise TypeError(f"policy: the factory for {name!r} returned {type(policy).__name__}, which has no act()/reset()")
    return policy
