"""The paper's planner-only approach as a policy: every robot declines every task."""

from __future__ import annotations

import numpy as np

from policies.base import DECLINE, BidPolicy


class PlannerOnlyPolicy(BidPolicy):
    """The paper's planner-only team (Section VI-B a): every failure calls the planner.

    It does not negotiate (:attr:`negotiates` is False, so :func:`~policies.run_episode`
    plays the env's planner-only protocol, which also re-plans a failure whose task list
    is empty); asked for bids anyway it declines everything.
    """

    negotiates = False

    def bids(self, obs: np.ndarray) -> np.ndarray:
        return np.full(obs.shape[0], DECLINE)
