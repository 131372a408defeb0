"""Re-allocation strategies behind one interface: ``policy.act(observations) -> bids``.

``make_policy("glocal" | "planner-only" | "minmax-auction" | "adaptive" | "learned" | "learned-adaptive" | "path.zip")``
builds one by name; ``run_episode(env, policy, seed)`` plays a whole mission.
``LearnedPolicy`` (stable-baselines3, the ``rl`` extra) is imported on first use.
"""

from __future__ import annotations

from typing import Any

from policies.adaptive import AdaptivePolicy
from policies.base import BidPolicy, Policy, feature_index
from policies.episode import run_episode
from policies.minmax_auction import MinMaxAuctionPolicy
from policies.planner_only import PlannerOnlyPolicy
from policies.registry import POLICY_NAMES, make_policy, register_policy
from policies.willingness import WillingnessPolicy


def __getattr__(name: str) -> Any:
    if name == "LearnedPolicy":
        from policies.learned import LearnedPolicy

        return LearnedPolicy
    raise AttributeError(f"module 'policies' has no attribute {name!r}")


__all__ = [
    "AdaptivePolicy",
    "POLICY_NAMES",
    "BidPolicy",
    "LearnedPolicy",
    "MinMaxAuctionPolicy",
    "PlannerOnlyPolicy",
    "Policy",
    "WillingnessPolicy",
    "feature_index",
    "make_policy",
    "register_policy",
    "run_episode",
]
