"""Coverage and cleanliness from the simulator's soil map (Sec. 4, third and fourth criteria).

The paper marks a region with ink, cleans it, and asks "how much of the region was covered" and
"how clean is the surface after". The simulator keeps the ink as a grid over the reference plane
(``soil.npz``): rows run up (v), columns across (u), the grid's lower-left corner at
(``u0_m``, ``v0_m``). A cell counts as covered once less than half its ink is left; cleanliness is
the share of all ink removed. Both are judged on the cells whose centres lie in the target region
and outside every feature excluded from it (``metrics.excluded``: a panel gap the pad bridges).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cabclean.config import RegionConfig
from cabclean.metrics.excluded import ExcludedStrips, excluded_cells

NO_STRIPS = ExcludedStrips()

CLEAN_BELOW = 0.5  # a cell with less ink left than this (1.0 = as soiled) counts as covered


@dataclass(frozen=True)
class SoilRecord:
    """The soil grid at the end of a trial (``soil.npz``); arrays have shape (rows v, cols u)."""

    remaining: np.ndarray  # ink left, 1.0 = as soiled, 0.0 = clean
    initial: np.ndarray  # ink at the start, 1.0 = soiled
    wiped: np.ndarray  # bool: the pad passed over the cell under load
    cell_m: float  # side of a square cell
    u0_m: float  # u of the grid's lower-left corner
    v0_m: float  # v of the grid's lower-left corner

    def __post_init__(self) -> None:
        if not self.remaining.shape == self.initial.shape == self.wiped.shape:
            raise ValueError("soil arrays remaining, initial and wiped differ in shape")
        if self.cell_m <= 0:
            raise ValueError("soil cell_m must be positive")


def load_soil(path: Path) -> SoilRecord:
    """Read a ``soil.npz`` written by the simulator.

    A file without ``initial`` is taken to have started fully soiled (ones everywhere).
    """
    with np.load(Path(path)) as data:
        remaining = np.asarray(data["remaining"], dtype=float)
        initial = data["initial"] if "initial" in data.files else np.ones_like(remaining)
        return SoilRecord(
            remaining=remaining,
            initial=np.asarray(initial, dtype=float),
            wiped=np.asarray(data["wiped"], dtype=bool),
            cell_m=float(data["cell_m"]),
            u0_m=float(data["u0_m"]),
            v0_m=float(data["v0_m"]),
        )


def region_cells(
    soil: SoilRecord, region: RegionConfig | None, excluded: ExcludedStrips = NO_STRIPS
) -> np.ndarray:
    """Bool mask of the cells whose centres lie in ``region`` (all cells when it is None) and
    in none of the ``excluded`` strips."""
    rows, cols = soil.remaining.shape
    outside = ~excluded_cells(excluded, (rows, cols), soil.u0_m, soil.v0_m, soil.cell_m)
    if region is None:
        return outside
    u_m = soil.u0_m + (np.arange(cols) + 0.5) * soil.cell_m
    v_m = soil.v0_m + (np.arange(rows) + 0.5) * soil.cell_m
    in_u = (u_m >= region.u_min_m) & (u_m <= region.u_max_m)
    in_v = (v_m >= region.v_min_m) & (v_m <= region.v_max_m)
    return in_v[:, None] & in_u[None, :] & outside


def covered_fraction(
    soil: SoilRecord, region: RegionConfig | None = None, excluded: ExcludedStrips = NO_STRIPS
) -> float:
    """Share of the soiled cells in the region left with less than half their ink (Sec. 4).

    NaN when the region holds no soiled cell.
    """
    soiled = region_cells(soil, region, excluded) & (soil.initial >= CLEAN_BELOW)
    if not soiled.any():
        return float("nan")
    return float(np.mean(soil.remaining[soiled] < CLEAN_BELOW))


def removed_fraction(
    soil: SoilRecord, region: RegionConfig | None = None, excluded: ExcludedStrips = NO_STRIPS
) -> float:
    """Cleanliness: 1 - (ink left) / (ink at the start), summed over the region (Sec. 4).

    NaN when the region held no ink.
    """
    cells = region_cells(soil, region, excluded)
    initial = float(np.sum(soil.initial[cells]))
    if initial <= 0.0:
        return float("nan")
    return 1.0 - float(np.sum(soil.remaining[cells])) / initial


def wiped_fraction(
    soil: SoilRecord, region: RegionConfig | None = None, excluded: ExcludedStrips = NO_STRIPS
) -> float:
    """Share of the region's cells the loaded pad passed over, whether or not the ink came off.

    Set against ``covered_fraction`` it separates gaps in the path from too little pressure.
    """
    cells = region_cells(soil, region, excluded)
    if not cells.any():
        return float("nan")
    return float(np.mean(soil.wiped[cells]))


def widest_gap_m(
    soil: SoilRecord, region: RegionConfig | None = None, excluded: ExcludedStrips = NO_STRIPS
) -> float:
    """Width of the widest strip of soiled cells left uncovered in the region (0 if none).

    The width is the side of the largest square of uncovered cells, in cells times ``cell_m``:
    a seam missed between two rasters, or a band along an edge, is as wide as its narrow side,
    whatever its length or shape (an L of two thin strips is as wide as the strips).
    """
    gaps = region_cells(soil, region, excluded) & (soil.initial >= CLEAN_BELOW)
    gaps &= soil.remaining >= CLEAN_BELOW
    side = 0
    while gaps.any():  # gaps: where a square of side + 1 cells, anchored there, is all gap
        side += 1
        gaps = gaps[:-1, :-1] & gaps[1:, :-1] & gaps[:-1, 1:] & gaps[1:, 1:]
    return soil.cell_m * side
