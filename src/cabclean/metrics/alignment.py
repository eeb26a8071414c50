"""Alignment of the pad with the surface: the tilt between the tool axis and the true normal.

Not one of the paper's four criteria, but the condition behind them: the moment loops of Sec. 3.1
keep the pad flat so that it presses with its whole face, which the force and coverage figures of
Sec. 4 depend on. The true normal is ground truth that only the simulator logs.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class AngleStats(NamedTuple):
    """Mean and max of an angle over a log's finite samples, degrees, and where the max is."""

    mean_deg: float
    max_deg: float
    max_index: int  # index of the max among all the samples given, non-finite ones included
    samples: int  # the finite samples


def tilt_rad(tool_axis: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Angle between each tool axis and surface normal, both (N, 3) into the surface; shape (N,).

    Computed as atan2(|a x b|, a . b), accurate for small angles, for vectors of any length.
    """
    cross = np.linalg.norm(np.cross(tool_axis, normal), axis=-1)
    dot = np.einsum("nk,nk->n", tool_axis, normal)
    return np.arctan2(cross, dot)


def tilt_floor_rad(centre_normal: np.ndarray, fitted_normal: np.ndarray) -> np.ndarray:
    """The tilt from the centre normal of a pad lying flat on the surface; shape (N,).

    A flat pad resting on the surface under its cells takes the plane fitted to the surface
    there (``fitted_normal``, (N, 3)), so its tilt from the normal under its centre
    (``centre_normal``, (N, 3)) is the angle between the two normals: the geometric floor of
    the centre-normal tilt, which no flat pad can get below where the surface curves within its
    width. NaN where a fitted normal is (no plane to fit).
    """
    return tilt_rad(fitted_normal, centre_normal)


def angle_stats(angle_rad: np.ndarray) -> AngleStats | None:
    """Mean and max of ``angle_rad`` (N,) in degrees, NaN left out; None if none is finite."""
    finite = np.isfinite(angle_rad)
    if not finite.any():
        return None
    angle_deg = np.degrees(np.where(finite, angle_rad, -np.inf))
    max_index = int(np.argmax(angle_deg))
    return AngleStats(
        mean_deg=float(np.mean(angle_deg[finite])),
        max_deg=float(angle_deg[max_index]),
        max_index=max_index,
        samples=int(finite.sum()),
    )
