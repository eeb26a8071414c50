"""Where a flat sprung pad at rest lies on a step, against the plane fitted under it.

The verdict judges the tool's tilt from the plane fitted to the surface under the pad's cells
(``true_pad_n*``). A pad whose cells all touch and press like linear springs has no moment
about its centre exactly when its face is parallel to that plane (the least-squares residuals
are orthogonal to the cell offsets). On a step deeper than the pad's squash, the cells over the
lower side lift off, and the pad at rest no longer lies parallel to the fitted plane. This
script finds, for logged sweep poses of a finished trial, the pose of a rigid pad of
``tool.pad_cells`` x ``tool.pad_cells`` unilateral springs (``tool.pad_stiffness_n_m`` shared
among them) pressing with ``task.force_n`` and no moment on the true surface, and prints the
angle between its face's normal and the fitted plane's: the tilt a pad in static equilibrium
would show, with no controller involved, beside the tilt the trial measured.

    python benchmarks/step_tilt.py RUN_DIR [--above-deg 2.0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from cabclean.config import load_config
from cabclean.log import PHASES, read_log
from cabclean.metrics.alignment import tilt_rad
from cabclean.prior import vertical_plane
from cabclean.sim.surfaces import Surface, build_surface


def cell_offsets_m(pad_width_m: float, cells: int) -> np.ndarray:
    """Cell centres (cells^2, 2) in tool x, y: a square grid filling the pad."""
    pitch_m = pad_width_m / cells
    along = (np.arange(cells) - 0.5 * (cells - 1)) * pitch_m
    x, y = np.meshgrid(along, along)
    return np.column_stack([x.ravel(), y.ravel()])


def surface_along_axis_m(
    surface: Surface, cells_0: np.ndarray, z_0: np.ndarray, iterations: int = 3
) -> np.ndarray:
    """Distance along the tool axis from each cell point to the surface (fixed-point on depth)."""
    plane = surface.plane
    t_m = np.zeros(len(cells_0))
    for _ in range(iterations):
        points_0 = cells_0 + t_m[:, None] * z_0
        u, v, depth = plane.to_plane(points_0).T
        t_m += (surface.depth(u, v) - depth) / float(z_0 @ plane.normal)
    return t_m


def resting_normal_0(
    offsets_m: np.ndarray, surface_m: np.ndarray, squash_m: float, axes_0: np.ndarray
) -> np.ndarray:
    """The face normal of the pad at rest: sum of compressions = n squash, no moment."""

    def residual(params: np.ndarray) -> np.ndarray:
        d, a, b = params
        compression = np.maximum(d + a * offsets_m[:, 0] + b * offsets_m[:, 1] - surface_m, 0.0)
        return np.array(
            [
                compression.sum() - len(offsets_m) * squash_m,
                1e2 * compression @ offsets_m[:, 0],
                1e2 * compression @ offsets_m[:, 1],
            ]
        )

    start = np.array([float(np.mean(surface_m)) + squash_m, 0.0, 0.0])
    _, a, b = least_squares(residual, start, xtol=1e-12, ftol=1e-12).x
    x_0, y_0, z_0 = axes_0
    normal_0 = z_0 - a * x_0 - b * y_0
    return normal_0 / np.linalg.norm(normal_0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument(
        "--above-deg", type=float, default=2.0, help="poses whose measured tilt is above this"
    )
    args = parser.parse_args()
    config = load_config(args.run_dir / "config.yaml")
    surface = build_surface(config.surface, vertical_plane())
    log = read_log(args.run_dir / "trial.parquet")
    sweep = log["phase"] == PHASES.index("sweep")
    z_0 = log.stack("zx", "zy", "zz")
    fitted_0 = log.stack("true_pad_nx", "true_pad_ny", "true_pad_nz")
    measured_deg = np.degrees(tilt_rad(z_0, fitted_0))
    rows = np.flatnonzero(sweep & (measured_deg > args.above_deg))
    if rows.size == 0:
        parser.error(f"{args.run_dir}: no sweep pose tilted more than {args.above_deg} deg")
    offsets_m = cell_offsets_m(config.tool.pad_width_m, config.tool.pad_cells)
    squash_m = config.task.force_n / config.tool.pad_stiffness_n_m
    x_0 = log.stack("xx", "xy", "xz")
    p_0 = log.stack("px_m", "py_m", "pz_m")
    resting_deg = np.empty(rows.size)
    for k, row in enumerate(rows):
        y_0 = np.cross(z_0[row], x_0[row])
        cells_0 = p_0[row] + offsets_m[:, :1] * x_0[row] + offsets_m[:, 1:] * y_0
        surface_m = surface_along_axis_m(surface, cells_0, z_0[row])
        resting_0 = resting_normal_0(offsets_m, surface_m, squash_m, (x_0[row], y_0, z_0[row]))
        resting_deg[k] = np.degrees(tilt_rad(resting_0[None], fitted_0[row][None]))[0]
    worst = int(np.argmax(measured_deg[rows]))
    print(
        f"{rows.size} sweep poses tilted over {args.above_deg} deg from the fitted plane; "
        f"measured max {measured_deg[rows][worst]:.2f} deg at (x, y, z) = "
        f"({', '.join(f'{c:.3f}' for c in p_0[rows[worst]])}) m, where a pad at rest lies "
        f"{resting_deg[worst]:.2f} deg from it; a pad at rest over these poses: median "
        f"{np.median(resting_deg):.2f} deg, max {resting_deg.max():.2f} deg"
    )


if __name__ == "__main__":
    main()
