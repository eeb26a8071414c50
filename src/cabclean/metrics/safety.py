"""The force that matters for safety: peaks of the true contact force against the limit.

The supervisor stops a trial when the F/T force it reads (before its low-pass filter) passes
``safety.force_limit_factor`` x the set point; but what a panel, a sponge or a person feels is
the true force at the contact, the whole of it: a pad that snags on an edge pushes sideways as
well as along the normal, and the wrist sees such an impact late. These figures say how far the
true force went and for how long it stayed above the limit, over the whole trial (approach,
transition and retract included).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class LimitStats(NamedTuple):
    """One force signal against a limit, newtons and seconds."""

    max_n: float
    max_fraction: float  # max_n / limit_n
    over_limit_s: float  # total time above the limit
    longest_over_limit_s: float  # the longest single stretch above it


def limit_stats(force_n: np.ndarray, limit_n: float, sample_s: float) -> LimitStats | None:
    """Peak of ``force_n`` (N,) against ``limit_n``; samples ``sample_s`` apart, NaN left out.

    A stretch of k consecutive samples above the limit counts as k samples' time.
    """
    finite = np.isfinite(force_n)
    if not finite.any():
        return None
    over = np.where(finite, force_n, -np.inf) > limit_n
    edges = np.flatnonzero(np.diff(np.r_[0, over.astype(np.int8), 0]))
    runs = edges[1::2] - edges[::2]  # lengths of the stretches above the limit
    max_n = float(np.max(force_n[finite]))
    return LimitStats(
        max_n=max_n,
        max_fraction=max_n / limit_n,
        over_limit_s=float(over.sum()) * sample_s,
        longest_over_limit_s=float(runs.max(initial=0)) * sample_s,
    )
