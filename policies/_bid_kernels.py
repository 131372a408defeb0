"""Numba kernels of the baseline policies' bids (imported on first use: :func:`policies.base.bid_kernels`).

One pass over the (r, features) float64 matrix, the same arithmetic as the numpy expression
each docstring gives (so the same bids to the bit): on the ~10 rows of a round a handful of
numpy calls cost more than the arithmetic.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from policies.base import DECLINE


@njit(cache=True)
def willingness(obs, capable, distance, w):
    """``WillingnessPolicy.bids``: ``np.where(obs[:, capable] > 0.5, 0.5 * (w + 1 / (1 + np.maximum(obs[:, distance],
    0))), -1)``."""
    out = np.empty(obs.shape[0])
    for i in range(obs.shape[0]):
        if obs[i, capable] > 0.5:
            d = obs[i, distance]
            if d < 0.0:  # np.maximum(d, 0.0); NaN stays NaN
                d = 0.0
            out[i] = 0.5 * (w + 1.0 / (1.0 + d))
        else:
            out[i] = DECLINE
    return out


@njit(cache=True)
def minmax(obs, capable, finish, insertion):
    """``MinMaxAuctionPolicy.bids``: ``np.where(obs[:, capable] > 0.5, 1 / (1 + np.maximum(obs[:, finish]
    + obs[:, insertion], 0)), -1)``."""
    out = np.empty(obs.shape[0])
    for i in range(obs.shape[0]):
        if obs[i, capable] > 0.5:
            f = obs[i, finish] + obs[i, insertion]
            if f < 0.0:  # np.maximum(f, 0.0); NaN stays NaN
                f = 0.0
            out[i] = 1.0 / (1.0 + f)
        else:
            out[i] = DECLINE
    return out
