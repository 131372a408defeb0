"""A PPO policy trained with stable-baselines3 (``glocal train``), behind the common policy interface.

One network is shared by all robots (parameter sharing): each robot's bid is the network's
action for its own observation. At inference the bid is the policy's mean action
(``deterministic=True``, the default), so a checkpoint always gives the same bids for the same
observations. Needs the ``rl`` extra (torch + stable-baselines3) only.

The checkpoint is an SB3 ``PPO`` zip that also records the observation feature names it was
trained on (``glocal_features``); at load they must all be env features
(``glocal_env.observation.FEATURES``), and the policy feeds the network exactly those columns, by
name (so checkpoints trained before features were appended keep working),
and its bid mode (``glocal_bid_mode``, :func:`to_bids`): ``"decline"`` (the network's action is
the bid, so the policy may decline and call the planner) or ``"positive"`` (the action is mapped
strictly monotonically into (0, 1]: the policy only ranks the robots and never calls the planner
itself, which makes it independent of the planner's quality), or ``"decide"``: a *learned decider*
(``learned-adaptive``, :func:`load_adaptive`). A decide checkpoint reads one team-level vector per
round (:func:`team_observation` of :data:`TEAM_FEATURES`: the decision features plus the round's
team context, equal for every live robot) and its one action chooses for the whole team:
``> 0`` bid as the min-max auction (local repair), ``<= 0`` every robot declines (the planner is
called, blocking). In background re-planning (``background_replan = 1``) it does not ask the
network and bids as the min-max auction: the team repairs now and the plan requested in the
background anyway is adopted if shorter (what ``adaptive`` does there; the decider is trained on
blocking missions only, where declining is the only way to call the planner).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from policies.base import DECLINE, BidPolicy, feature_index
from policies.minmax_auction import MinMaxAuctionPolicy

DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "ppo_glocal.zip"
#: The learned decider shipped as ``learned-adaptive`` (``glocal train --bid-mode decide``, README).
ADAPTIVE_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "ppo_adaptive.zip"
_RL_HINT = "the learned policy needs torch and stable-baselines3: pip install glocal[rl]"
BID_MODES = ("decline", "positive", "decide")
_MIN_POSITIVE_BID = 1e-3
#: What a decider (bid mode ``"decide"``) sees: the observation features that are the same for
#: every live robot of a round (the task under negotiation, the team, the mission) and the five
#: decision features (``glocal_env.observation.DECISION_FEATURES``), all >= 0.
TEAM_FEATURES: tuple[str, ...] = ("team_finish", "task_duration", "tasks_left_in_round", "live_capable_robots",
                                  "mission_progress", "failures_so_far", "time_elapsed", "replan_cost",
                                  "repair_makespan", "replan_makespan", "background_replan", "planner_ratio")


def team_observation(obs: np.ndarray, features: tuple[str, ...] = TEAM_FEATURES) -> np.ndarray:
    """(len(features),) float32: the named columns of the (robots, FEATURES) observation matrix, as one vector.

    The features of :data:`TEAM_FEATURES` are equal for every live robot and 0 for a failed one
    (every feature is >= 0), so the column maxima are the team's values (zeros for no rows).
    """
    obs = np.asarray(obs)
    if obs.shape[0] == 0:
        return np.zeros(len(features), np.float32)
    return obs[:, [feature_index(name) for name in features]].max(axis=0).astype(np.float32)


def decided_bids(obs: np.ndarray, action: float) -> np.ndarray:
    """The team's bids for a decider's action: the min-max auction's if ``action > 0``, else all decline.

    ``obs`` is the (robots, FEATURES) observation matrix of the round; returns (robots,) bids.
    """
    if float(action) > 0.0:
        return _MINMAX.bids(np.asarray(obs, dtype=np.float64))
    return np.full(len(obs), DECLINE)


_MINMAX = MinMaxAuctionPolicy()


def to_bids(actions: np.ndarray, mode: str) -> np.ndarray:
    """The env bids for network actions in [-1, 1] (any shape) under bid mode ``mode``.

    ``"decline"``: the action itself. ``"positive"``: ``1e-3 + (1 - 1e-3) (a + 1) / 2``, strictly
    increasing, in [1e-3, 1], so every capable robot bids and the highest action wins.
    """
    a = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
    if mode == "decline":
        return a
    if mode == "positive":
        return (_MIN_POSITIVE_BID + (1.0 - _MIN_POSITIVE_BID) * (a + 1.0) / 2.0).astype(np.float32)
    raise ValueError(f"bid_mode: expected 'decline' or 'positive' for per-robot actions, got {mode!r} "
                     "(a 'decide' action is the team's: decided_bids)")


def from_bids(bids: np.ndarray, mode: str) -> np.ndarray:
    """The network actions that :func:`to_bids` maps to ``bids`` (clipped into [-1, 1]; under
    ``"positive"`` every bid below 1e-3, e.g. a decline, maps to -1)."""
    b = np.asarray(bids, dtype=np.float32)
    if mode == "positive":
        b = 2.0 * (b - _MIN_POSITIVE_BID) / (1.0 - _MIN_POSITIVE_BID) - 1.0
    elif mode != "decline":
        raise ValueError(f"bid_mode: expected 'decline' or 'positive' for per-robot actions, got {mode!r}")
    return np.clip(b, -1.0, 1.0).astype(np.float32)


def _ppo():
    try:
        from stable_baselines3 import PPO
    except ImportError as exc:
        raise ImportError(f"{_RL_HINT} ({exc})") from exc
    return PPO


class LearnedPolicy(BidPolicy):
    """Bids from a shared SB3 actor-critic policy.

    Args:
        model: a trained ``stable_baselines3.PPO``.
        deterministic: bid the mean action (True) or sample it (False, seeded by ``reset``).
    """

    def __init__(self, model: Any, *, deterministic: bool = True) -> None:
        if not hasattr(model, "policy") or not hasattr(model, "predict"):
            raise TypeError(f"model: expected a stable_baselines3 PPO model, got {type(model).__name__}")
        self.model = model
        self.deterministic = bool(deterministic)
        features = getattr(model, "glocal_features", None)
        self.features: tuple[str, ...] | None = None if features is None else tuple(features)
        self._columns: list[int] | None = None
        if self.features is not None:
            from glocal_env.observation import FEATURES

            self._columns = [FEATURES.index(name) for name in self.features]
        #: True if the checkpoint reads decision features (:attr:`Policy.decision_features`).
        self.decision_features = self._reads_decision_features()
        self.bid_mode: str = getattr(model, "glocal_bid_mode", "decline")
        if self.bid_mode not in BID_MODES:
            raise ValueError(f"bid_mode: expected one of {BID_MODES}, got {self.bid_mode!r}")
        if self.bid_mode == "decide" and (self.features is None or not self.decision_features):
            raise ValueError("checkpoint: a decider (bid mode 'decide') must read named decision features "
                             f"({', '.join(TEAM_FEATURES)}); this one reads "
                             f"{', '.join(self.features) if self.features else 'no named features'}")
        if self.bid_mode == "decide":
            self._background = feature_index("background_replan")
            self._ratio = feature_index("planner_ratio")

    def _reads_decision_features(self) -> bool:
        from glocal_env.observation import DECISION_FEATURES, FEATURES

        if self.features is not None:
            return any(name in DECISION_FEATURES for name in self.features)
        shape = getattr(self.model.observation_space, "shape", None) or (len(FEATURES),)
        return shape[0] > len(FEATURES) - len(DECISION_FEATURES)  # a checkpoint of the whole vector

    def reset(self, seed: int | None = None) -> None:
        if not self.deterministic and seed is not None:
            import torch

            torch.manual_seed(seed)

    def bids(self, obs: np.ndarray) -> np.ndarray:
        if self.bid_mode == "decide":
            return self._decide(obs)
        if self._columns is not None:
            if obs.shape[1] <= max(self._columns, default=-1):
                raise ValueError(f"observations: the checkpoint reads features {', '.join(self.features)} "
                                 f"(env vectors of {max(self._columns) + 1}+ values), got vectors of {obs.shape[1]}")
            obs = obs[:, self._columns]
        expected = self.model.observation_space.shape
        if obs.shape[1:] != expected:
            raise ValueError(f"observations: the checkpoint expects vectors of shape {expected}, got {obs.shape[1:]}")
        actions, _ = self.model.predict(obs.astype(np.float32), deterministic=self.deterministic)
        return to_bids(np.asarray(actions).reshape(len(obs)), self.bid_mode)

    def _decide(self, obs: np.ndarray) -> np.ndarray:
        """Bid mode ``"decide"`` (module docstring): one action for the team from :func:`team_observation`."""
        from glocal_env.observation import FEATURES

        if obs.shape[1] != len(FEATURES):
            raise ValueError(f"observations: a decider reads the env's vectors of {len(FEATURES)} features "
                             f"(glocal_env.observation.FEATURES), got vectors of {obs.shape[1]}")
        if obs.any() and obs[:, self._ratio].max() <= 0.0:  # planner_ratio > 0 whenever it is computed
            raise ValueError("observations: the decision features are 0; build the env with "
                             "decision_features=True (run_episode does it for this policy)")
        if obs[:, self._background].max() > 0.5:
            return decided_bids(obs, 1.0)  # background: repair now, the background plan later (both)
        team = team_observation(obs, self.features)[None, :]
        action, _ = self.model.predict(team, deterministic=self.deterministic)
        return decided_bids(obs, float(np.asarray(action).reshape(-1)[0]))

    def save(self, path: str | Path) -> Path:
        """Write the checkpoint (an SB3 zip; ``.zip`` is appended if missing); returns its path."""
        path = Path(path)
        if path.suffix != ".zip":
            path = path.with_name(path.name + ".zip")
        path.parent.mkdir(parents=True, exist_ok=True)
        if self.features is not None:
            self.model.glocal_features = tuple(self.features)
        self.model.glocal_bid_mode = self.bid_mode
        self.model.save(path)
        return path

    @classmethod
    def load(cls, path: str | Path, *, deterministic: bool = True, cache: bool = True) -> LearnedPolicy:
        """Load a checkpoint written by :meth:`save` or ``glocal train``.

        With ``cache`` (default), policies loaded from the same unchanged file (same size and
        modification time) in one process share one read-only model: an experiment makes a
        policy per mission, and reading a checkpoint takes ~0.1 s. Pass ``cache=False`` for a
        model of one's own (e.g. to train it further).

        Raises:
            FileNotFoundError: ``path`` does not exist.
            ValueError: ``path`` is not a readable SB3 PPO checkpoint, or it was trained on
                observation features the env does not have.
            ImportError: torch / stable-baselines3 are missing (``pip install glocal[rl]``).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"checkpoint: {path} does not exist (train one with `glocal train`)")
        stat = path.stat()
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
        model = _CACHE.get(key) if cache else None
        if model is None:
            model = _read_model(path)
            if cache:
                _CACHE.clear()  # keep one: experiments evaluate one checkpoint at a time
                _CACHE[key] = model
        return cls(model, deterministic=deterministic)


_CACHE: dict[tuple[str, int, int], Any] = {}


def _read_model(path: Path) -> Any:
    """The PPO model in ``path``, validated (see :meth:`LearnedPolicy.load` for the errors)."""
    PPO = _ppo()
    try:
        model = PPO.load(path, device="cpu")
    except Exception as exc:  # zipfile, pickle, torch errors: all mean a corrupt file
        raise ValueError(f"checkpoint: {path} is not a readable stable-baselines3 PPO checkpoint "
                         f"({type(exc).__name__}: {exc})") from None
    features = getattr(model, "glocal_features", None)
    if features is not None:
        from glocal_env.observation import FEATURES

        missing = [name for name in features if name not in FEATURES]
        if missing:
            raise ValueError(f"checkpoint: {path} was trained on features the env does not have "
                             f"({', '.join(missing)}; the env has {', '.join(FEATURES)}); retrain with `glocal train`")
    return model


def load_default(**kwargs: Any) -> LearnedPolicy:
    """The checkpoint shipped with the package (``policies/checkpoints/ppo_glocal.zip``)."""
    return LearnedPolicy.load(DEFAULT_CHECKPOINT, **kwargs)


def load_adaptive(**kwargs: Any) -> LearnedPolicy:
    """The learned decider shipped with the package (``learned-adaptive``, ``policies/checkpoints/ppo_adaptive.zip``).

    Raises:
        ValueError: the file is not a decider (bid mode ``"decide"``).
    """
    policy = LearnedPolicy.load(ADAPTIVE_CHECKPOINT, **kwargs)
    if policy.bid_mode != "decide":
        raise ValueError(f"checkpoint: {ADAPTIVE_CHECKPOINT} is not a decider (bid mode {policy.bid_mode!r}, "
                         "expected 'decide'); retrain it with `glocal train --bid-mode decide`")
    return policy
