"""Trajectory errors in plane coordinates: the paper's mean projected trajectory error (Sec. 4).

"Given that the surface geometry is unknown we can not measure the trajectory error. Nevertheless,
we can compare the projection of the real trajectory with the reference two dimensional
trajectory": the contact path, projected onto the reference plane as (u, v), is compared with the
2-D raster polyline by spatial distance (how far the sponge strayed from the planned lines, whatever
its timing), and with the reference point of the same instant (how far it lagged or led).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

_POINTS_PER_CHUNK = 2048  # bounds the (points x segments) work arrays to a few megabytes


class ErrorStats(NamedTuple):
    """Mean and maximum of a distance signal, in metres."""

    mean_m: float
    max_m: float


def distance_to_polyline_m(points_uv_m: np.ndarray, vertices_uv_m: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest point of a polyline (Sec. 4, projected error).

    ``points_uv_m`` has shape (N, 2), ``vertices_uv_m`` shape (M, 2) with M >= 1 (one vertex is a
    point). Returns shape (N,). Each point is projected onto every segment, clamped to its ends;
    the smallest distance wins. Points are processed in chunks so memory stays bounded.
    """
    return nearest_on_polyline(points_uv_m, vertices_uv_m)[0]


def nearest_on_polyline(
    points_uv_m: np.ndarray, vertices_uv_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance (N,) of each point to a polyline and the index (N,) of its nearest segment."""
    vertices = np.asarray(vertices_uv_m, dtype=float).reshape(-1, 2)
    points = np.asarray(points_uv_m, dtype=float).reshape(-1, 2)
    if len(vertices) == 0:
        raise ValueError("the polyline needs at least one vertex")
    if len(vertices) == 1:
        vertices = np.vstack([vertices, vertices])
    starts = vertices[:-1]  # (S, 2)
    steps = vertices[1:] - starts  # (S, 2)
    length2 = np.einsum("sk,sk->s", steps, steps)
    safe_length2 = np.where(length2 > 0.0, length2, 1.0)
    distances = np.empty(len(points))
    segments = np.empty(len(points), dtype=int)
    for first in range(0, len(points), _POINTS_PER_CHUNK):
        chunk = points[first : first + _POINTS_PER_CHUNK]
        offsets = chunk[:, None, :] - starts[None, :, :]  # (n, S, 2)
        along = np.einsum("nsk,sk->ns", offsets, steps) / safe_length2
        along = np.clip(np.where(length2 > 0.0, along, 0.0), 0.0, 1.0)
        gaps = offsets - along[:, :, None] * steps[None, :, :]
        gap2 = np.einsum("nsk,nsk->ns", gaps, gaps)
        nearest = np.argmin(gap2, axis=1)
        segments[first : first + len(chunk)] = nearest
        distances[first : first + len(chunk)] = np.sqrt(gap2[np.arange(len(chunk)), nearest])
    return distances, segments


def tracking_error_m(points_uv_m: np.ndarray, reference_uv_m: np.ndarray) -> np.ndarray:
    """Distance of each point (N, 2) to the reference point of the same instant (N, 2) (Sec. 4)."""
    difference = np.asarray(points_uv_m, dtype=float) - np.asarray(reference_uv_m, dtype=float)
    return np.hypot(difference[:, 0], difference[:, 1])


def error_stats(errors_m: np.ndarray) -> ErrorStats | None:
    """Mean and maximum over the finite samples of ``errors_m``; None when there are none."""
    finite = errors_m[np.isfinite(errors_m)]
    if finite.size == 0:
        return None
    return ErrorStats(mean_m=float(np.mean(finite)), max_m=float(np.max(finite)))
