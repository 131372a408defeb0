"""The one interface every re-allocation strategy implements, baseline or learned.

A policy maps the live robots' observations of the task under negotiation to their
bids (the env's action, ``Box(-1, 1, (1,), float32)``): a bid <= 0 declines, the
highest positive bid among capable robots wins, no positive bid calls the planner.

:class:`Policy` is the small SB3-like API (``act``, ``reset``); :class:`BidPolicy` is
the base of the hand-written baselines: it stacks the observations into one
``(robots, features)`` matrix, asks the subclass for one bid per row and returns the
bids in the env's action format. Features are looked up by name in
:data:`glocal_env.observation.FEATURES` (:func:`feature_index`), never by position.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

import numpy as np

DECLINE = np.float32(-1.0)  # the bid of a robot that does not want (or cannot take) the task


def feature_index(name: str) -> int:
    """Position of feature ``name`` in the env's vector observation.

    Raises:
        ValueError: ``name`` is not one of ``glocal_env.observation.FEATURES``.
    """
    from glocal_env.observation import FEATURES

    if name not in FEATURES:
        raise ValueError(f"feature: {name!r} is not an observation feature; known: {', '.join(FEATURES)}")
    return FEATURES.index(name)


class Policy(ABC):
    """A re-allocation strategy: observations of the robots -> their bids.

    Subclasses implement :meth:`act`; :meth:`reset` is called at the start of every
    episode (stateless policies need not override it).

    Attributes:
        negotiates: ``False`` for a team that never negotiates and calls the planner on every
            failure (planner-only): :func:`~policies.run_episode` then resets the env with
            ``options={"negotiate": False}`` and :meth:`act` is never asked for a bid.
        decision_features: ``True`` for a policy whose :meth:`act` reads the decision features
            (``glocal_env.observation.DECISION_FEATURES``): the env computes them only when
            asked, and :func:`~policies.run_episode` asks for them.
    """

    negotiates: bool = True
    decision_features: bool = False

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode; ``seed`` seeds any random draws of the policy."""
        return None

    @abstractmethod
    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Bids for one negotiation round.

        Args:
            observations: agent name -> its observation (the env's float32 vector).

        Returns:
            agent name -> bid, an array of shape (1,) float32 in [-1, 1], for every
            agent in ``observations``.
        """


class BidPolicy(Policy):
    """A policy that bids row by row on the stacked observation matrix.

    Subclasses implement :meth:`bids`.
    """

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not isinstance(observations, Mapping):
            raise TypeError(f"observations: expected a dict agent -> array, got {type(observations).__name__}")
        if not observations:
            return {}
        try:
            obs = np.array(list(observations.values()), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"observations: expected equal-length float vectors (obs_mode='vector'): {exc}") from None
        if obs.ndim != 2:
            raise ValueError(f"observations: expected 1-D vectors per agent, got shape {obs.shape[1:]}")
        bids = np.asarray(self.bids(obs)).clip(-1.0, 1.0).astype(np.float32, copy=False)
        if bids.shape != obs.shape[:1]:
            raise ValueError(f"bids: {type(self).__name__}.bids returned shape {bids.shape}, expected ({obs.shape[0]},)")
        return dict(zip(observations, bids.reshape(-1, 1)))  # each bid a (1,) view

    @abstractmethod
    def bids(self, obs: np.ndarray) -> np.ndarray:
        """(r,) bids in [-1, 1] from the (r, features) float64 observation matrix."""
