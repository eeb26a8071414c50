"""The contact force during the sweep: the paper's first criterion (Sec. 4).

"The mean value of force should be equal to the desired contact force and it should remain roughly
constant during all sweep path": the mean and the RMS error against the task's set point say
whether the force is right, the standard deviation how smooth the interaction is. The set point is
the task's, not the supervisor's command of the moment: while the supervisor searches for a lost
contact it commands no force, and then ramps up from what it measures, yet the surface there was
still to be cleaned at the task's force. Samples are equally spaced in time (one log row every
``log_every`` steps), so sample statistics are time averages.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class ForceStats(NamedTuple):
    """Figures of one force signal over a set of samples, all in newtons."""

    setpoint_n: float  # the task's set point the figures are measured against
    mean_n: float
    std_n: float  # population standard deviation (a sinusoid of amplitude A gives A / sqrt(2))
    rms_error_n: float  # root mean square of force - set point, sample by sample
    max_n: float
    samples: int  # finite samples the figures come from


class PassForceStats(NamedTuple):
    """The force figures of one raster pass."""

    pass_index: int
    stats: ForceStats


def force_stats(force_n: np.ndarray, setpoint_n: float) -> ForceStats | None:
    """Mean, spread, RMS error and maximum of ``force_n`` (N,) against the set point (Sec. 4).

    Samples where the force is NaN (a sensor dropout, a log without ground truth) are left out;
    None when no sample is left. A lost contact counts with the force it had: zero.
    """
    force = force_n[np.isfinite(force_n)]
    if not force.size:
        return None
    return ForceStats(
        setpoint_n=float(setpoint_n),
        mean_n=float(np.mean(force)),
        std_n=float(np.std(force)),
        rms_error_n=float(np.sqrt(np.mean((force - setpoint_n) ** 2))),
        max_n=float(np.max(force)),
        samples=int(force.size),
    )


def per_pass_force_stats(
    force_n: np.ndarray, setpoint_n: float, pass_index: np.ndarray
) -> list[PassForceStats]:
    """``force_stats`` for each raster pass (``pass_index`` >= 0), in pass order (Sec. 4).

    A pass whose samples are all NaN is left out of the list.
    """
    finite_pass = np.isfinite(pass_index) & (pass_index >= 0)
    result = []
    for index in np.unique(pass_index[finite_pass]):
        rows = pass_index == index
        stats = force_stats(force_n[rows], setpoint_n)
        if stats is not None:
            result.append(PassForceStats(pass_index=int(index), stats=stats))
    return result
