"""Ink or soil over the target region, and its removal under the pad (Preston's law).

Soil clings to the paint until the pad presses on it harder than an adhesion pressure p0
(``soil.pressure_threshold_pa``); above it, each metre the pad slides takes off a fraction
``k (p - p0)`` of the layer (``soil.removal_per_pa_m`` = k), Preston's law of wear on the excess
pressure. p is the true contact pressure of each sponge cell: the normal force the surface
carries on that cell (its touch sensor) over the cell's face, the patch of sponge the cell
stands for (the small sphere that touches in MuJoCo is only its collision proxy). The
defaults (p0 = 1000 Pa, k = 0.5 / (Pa m)) make the force matter: the 20 N default spreads
2000 Pa over the 10 cm pad, so a point passed by its five cells loses about 50 layers' worth
and the edges where the pad starts or stops (slid over only a few millimetres) come clean too,
while half that force barely exceeds p0 and leaves soil behind.

The soil lives on a grid of square cells in plane coordinates: ``cell_m`` wide (``soil.cell_m``),
column j centred at ``u0_m + (j + 0.5) cell_m``, row i at ``v0_m + (i + 0.5) cell_m``. It holds
the cells whose centres lie in the region, anchored at its (u_min, v_max) corner: the top row
ends on the region's top, the edge the plan's pads reach and no further (the wash line's
margin), and a height that is not a whole number of cells leaves the bottom row up to half a
cell over or short of the bottom edge (the last column likewise at u_max). A whole number of
cells (within ``WHOLE_CELLS_M``) puts the grid's (u_min, v_min) corner on the region's.
``remaining`` is 1.0 where the soil is untouched and 0.0 where it is gone.

Images follow one orientation everywhere, that of a camera on the robot looking along +n: row 0
at the top (largest v), column 0 at the left, which is the largest u (u = world y runs to the
robot's left).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
import numpy.typing as npt

from cabclean.config import RegionConfig, SoilConfig
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.sim.surfaces import Extent, FloatArray, Surface

SOIL_EVERY = 5  # physics steps between two wipes of the pad (the loop's, compiled or not)

INK_RGB = (20, 30, 120)  # dark blue ink
PAINT_RGB = (215, 215, 210)  # the clean, light grey paint
SOIL_TEXTURE = "soil"  # name of the texture in the MuJoCo model
SOIL_MATERIAL = "soil"  # name of the material to put on the surface geom
COVERED_BELOW = 0.5  # a cell counts as cleaned once less than this much soil remains
WHOLE_CELLS_M = 1e-9  # a region's height within this of a whole number of cells is one


class SoilGrids(NamedTuple):
    """A soil map's bordered grids, which ``wipe`` works on in place, and its parameters."""

    removed: np.ndarray  # (n_v + 2, n_u + 2) soil taken off so far
    pressed: np.ndarray  # (n_v + 2, n_u + 2) 1.0 once pressed above the threshold
    uv_at_index0_m: np.ndarray  # (2,) where index (0, 0) of the bordered grids lies
    cell_m: float
    pressure_threshold_pa: float
    removal_per_pa_m: float


class SoilMap:
    """The soil on the target region, removed where the pad presses and slides.

    ``apply_pad`` takes off ``removal_per_pa_m * (pressure - pressure_threshold_pa) * slide`` per
    step from every cell whose centre lies under a pad cell pressing harder than the threshold;
    what remains is never negative.
    """

    def __init__(self, region: RegionConfig, cfg: SoilConfig) -> None:
        self.region = region
        self.cell_m = cfg.cell_m
        self.pressure_threshold_pa = cfg.pressure_threshold_pa
        self.removal_per_pa_m = cfg.removal_per_pa_m
        n_u = _centres_within(region.u_max_m - region.u_min_m, cfg.cell_m)
        n_v = _centres_within(region.v_max_m - region.v_min_m, cfg.cell_m)
        self.u0_m = region.u_min_m
        below_m = region.v_max_m - region.v_min_m - n_v * cfg.cell_m  # the bottom's remainder
        self.v0_m = region.v_min_m + (below_m if abs(below_m) > WHOLE_CELLS_M else 0.0)
        self.initial_total = float(n_u * n_v)
        # The grid with a border of one cell on every side, where the cells of a pad that hangs
        # off the grid land (and are never reported). In border index units the centre of cell
        # (row i, column j) of the grid sits at (j + 1, i + 1).
        self._removed = np.zeros((n_v + 2, n_u + 2))  # soil taken off so far; may exceed 1
        self._pressed = np.zeros((n_v + 2, n_u + 2))  # 1.0 once pressed above the threshold
        self._uv_at_index0_m = np.array([self.u0_m, self.v0_m]) - 0.5 * cfg.cell_m

    @property
    def grids(self) -> SoilGrids:
        """The map's own grids, for a kernel that wipes them (``wipe``)."""
        return SoilGrids(
            self._removed, self._pressed, self._uv_at_index0_m, self.cell_m,
            self.pressure_threshold_pa, self.removal_per_pa_m,
        )  # fmt: skip

    @property
    def remaining(self) -> FloatArray:
        """Soil left per cell, (n_v, n_u): rows up v from v0_m, columns across u from u0_m."""
        return np.clip(1.0 - self._removed[1:-1, 1:-1], 0.0, None)

    @property
    def wiped(self) -> npt.NDArray[np.bool_]:
        """Cells ever pressed above the threshold, (n_v, n_u)."""
        return self._pressed[1:-1, 1:-1] > 0.0

    @property
    def covered_fraction(self) -> float:
        """Fraction of cells with less than ``COVERED_BELOW`` of their soil left."""
        return float(np.mean(self.remaining < COVERED_BELOW))

    @property
    def removed_fraction(self) -> float:
        """Fraction of the initial soil taken off."""
        return 1.0 - float(self.remaining.sum()) / self.initial_total

    def apply_pad(
        self,
        cells_uv_m: npt.ArrayLike,
        pressure_pa: npt.ArrayLike,
        slide_m: npt.ArrayLike,
        cell_side_m: float,
    ) -> None:
        """Wipe under the pad cells of one step.

        Pad cell k is a square of side ``cell_side_m`` centred at ``cells_uv_m[k]`` (plane
        coordinates, aligned with u and v), pressing with ``pressure_pa[k]`` and sliding
        ``slide_m[k]`` over the step. A soil cell lies under it when its centre is in the
        half-open square [u - s/2, u + s/2) x [v - s/2, v + s/2), so pad cells that tile the pad
        never count a soil cell twice. Removal adds up over pad cells and steps; clipping the
        total at zero equals clipping after every step, as removal only ever takes soil off.
        """
        wipe(
            self._removed, self._pressed, np.ascontiguousarray(cells_uv_m, dtype=float),
            np.ascontiguousarray(pressure_pa, dtype=float),
            np.ascontiguousarray(slide_m, dtype=float),
            self._uv_at_index0_m, self.cell_m, cell_side_m, self.pressure_threshold_pa,
            self.removal_per_pa_m,
        )  # fmt: skip

    def copied(self) -> SoilMap:
        """A copy that the map's later wiping leaves as it is now (a video frame's soil)."""
        snapshot = copy.copy(self)
        snapshot._removed = self._removed.copy()
        snapshot._pressed = self._pressed.copy()
        return snapshot

    def cleared(self) -> SoilMap:
        """A copy with all its soil taken off: the panel as clean paint, the images' reference."""
        clean = copy.copy(self)
        clean._removed = np.ones_like(self._removed)
        clean._pressed = np.zeros_like(self._pressed)
        return clean

    def remaining_at(self, u_m: FloatArray, v_m: FloatArray) -> FloatArray:
        """The soil left in the cells that contain points (u, v); 0 off the soil grid."""
        n_v, n_u = self.remaining.shape
        col = np.floor((u_m - self.u0_m) / self.cell_m).astype(int)
        row = np.floor((v_m - self.v0_m) / self.cell_m).astype(int)
        on_grid = (col >= 0) & (col < n_u) & (row >= 0) & (row < n_v)
        values = self.remaining[row.clip(0, n_v - 1), col.clip(0, n_u - 1)]
        return np.where(on_grid, values, 0.0)

    def texture_rgb(self, width_px: int, height_px: int) -> npt.NDArray[np.uint8]:
        """The region as seen from the robot, ink blended over paint by the soil left."""
        region = self.region
        extent = Extent(region.u_min_m, region.u_max_m, region.v_min_m, region.v_max_m)
        return soil_image_rgb(self, extent, width_px, height_px)

    def save(self, path: Path) -> None:
        """Write the map and its figures to a ``.npz`` file."""
        np.savez_compressed(
            path,
            remaining=self.remaining,
            wiped=self.wiped,
            cell_m=self.cell_m,
            u0_m=self.u0_m,
            v0_m=self.v0_m,
            initial=np.ones_like(self.remaining),
            covered_fraction=self.covered_fraction,
            removed_fraction=self.removed_fraction,
        )


def _centres_within(length_m: float, cell_m: float) -> int:
    """How many cells laid from one end of ``length_m`` have their centres within it."""
    return max(1, math.floor(length_m / cell_m + 0.5))


def soil_image_rgb(
    soil: SoilMap, extent: Extent, width_px: int, height_px: int
) -> npt.NDArray[np.uint8]:
    """An RGB image of ``extent`` as seen from the robot, shape (height_px, width_px, 3).

    Each pixel shows the soil cell under its centre: ink where the soil is full, paint where
    it is gone (and off the soil grid). In between, colour and brightness blend so that the
    pixel's chromaticity (``metrics.image.chromaticity``, brightness divided out) moves linearly
    from paint to ink: its ink index equals the soil left, and an image's half-ink line is the
    soil grid's half-soil line. (A plain RGB blend looks clean well before half the ink is gone,
    since the light paint dominates the mix.)
    """
    u_px = extent.u_max_m - (np.arange(width_px) + 0.5) * extent.width_m / width_px
    v_px = extent.v_max_m - (np.arange(height_px) + 0.5) * extent.height_m / height_px
    u_grid, v_grid = np.meshgrid(u_px, v_px)
    amount = soil.remaining_at(u_grid, v_grid)[..., None]
    ink = np.asarray(INK_RGB, float) + 1.0  # the +1 of metrics.image.chromaticity
    paint = np.asarray(PAINT_RGB, float) + 1.0
    chroma = amount * ink / ink.sum() + (1.0 - amount) * paint / paint.sum()
    brightness = amount * ink.sum() + (1.0 - amount) * paint.sum()
    return np.round(chroma * brightness - 1.0).astype(np.uint8)


@dataclass(frozen=True)
class SoilTexture:
    """A texture painting the soil over a whole surface, and the material that carries it."""

    texture: str
    material: str
    extent: Extent  # the surface's: the texture stretches once over the whole heightfield
    width_px: int
    height_px: int


def add_soil_texture(
    spec: mujoco.MjSpec, surface: Surface, soil: SoilMap, texel_m: float
) -> SoilTexture:
    """Add a texture showing ``soil`` over ``surface`` and a material for the surface geom.

    Pass ``SoilTexture.material`` to ``surfaces.add_surface``. MuJoCo's classic renderer maps a
    2-D texture on an hfield geom by object-plane texture generation: with ``texrepeat = (1, 1)``
    and ``texuniform`` off, one copy of the texture spans the geom's x and y extents, texture
    column 0 at local x = -size0 and row 0 at local y = +size1. In the hfield frame of
    ``surfaces.R_0H`` that is u_max and v_max: the texture is the surface as seen from the robot,
    which ``soil_image_rgb`` paints. ``texel_m`` is the texture's pixel size on the surface.
    """
    extent = surface.extent
    width_px = int(np.ceil(extent.width_m / texel_m - 1e-9))
    height_px = int(np.ceil(extent.height_m / texel_m - 1e-9))
    texture = spec.add_texture(
        name=SOIL_TEXTURE,
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=width_px,
        height=height_px,
        nchannel=3,
    )
    texture.data = soil_image_rgb(soil, extent, width_px, height_px).tobytes()
    material = spec.add_material(
        name=SOIL_MATERIAL, texrepeat=[1.0, 1.0], texuniform=False, rgba=[1.0, 1.0, 1.0, 1.0]
    )
    textures = list(material.textures)  # one name per texture role, empty when unused
    textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = SOIL_TEXTURE
    material.textures = textures
    return SoilTexture(SOIL_TEXTURE, SOIL_MATERIAL, extent, width_px, height_px)


def update_soil_texture(model: mujoco.MjModel, texture: SoilTexture, soil: SoilMap) -> int:
    """Write the soil's current image into ``model.tex_data``; return the texture's id.

    A renderer keeps its own copy on the GPU: upload it again with ``mujoco.mjr_uploadTexture``
    (or make a new ``mujoco.Renderer``) before rendering.
    """
    tex_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, texture.texture)
    image = soil_image_rgb(soil, texture.extent, texture.width_px, texture.height_px)
    start = int(model.tex_adr[tex_id])
    model.tex_data[start : start + image.size] = image.reshape(-1)
    return tex_id


@kernel(args(MAT, MAT, MAT, VEC, VEC, VEC, "float64", "float64", "float64", "float64"))
def wipe(
    removed: np.ndarray, pressed: np.ndarray, cells_uv_m: np.ndarray, pressure_pa: np.ndarray,
    slide_m: np.ndarray, uv_at_index0_m: np.ndarray, cell_m: float, cell_side_m: float,
    threshold_pa: float, removal_per_pa_m: float,
) -> None:  # fmt: skip
    """``SoilMap.apply_pad`` on the bordered grids, in place: each soil cell whose centre lies
    in a pressing pad cell's half-open square loses that cell's dose; off the grid, the border
    takes it."""
    half_side = 0.5 * cell_side_m / cell_m  # in soil cells
    last_row, last_col = removed.shape[0] - 1, removed.shape[1] - 1
    for k in range(cells_uv_m.shape[0]):
        excess_pa = pressure_pa[k] - threshold_pa
        if not excess_pa > 0.0:  # at or under the threshold, or not a number
            continue
        removal = removal_per_pa_m * excess_pa * slide_m[k]
        centre_u = (cells_uv_m[k, 0] - uv_at_index0_m[0]) / cell_m  # border index units
        centre_v = (cells_uv_m[k, 1] - uv_at_index0_m[1]) / cell_m
        for i in range(math.ceil(centre_v - half_side), math.ceil(centre_v + half_side)):
            row = min(max(i, 0), last_row)
            for j in range(math.ceil(centre_u - half_side), math.ceil(centre_u + half_side)):
                col = min(max(j, 0), last_col)
                removed[row, col] += removal
                pressed[row, col] = 1.0


@kernel(args(MAT, "int64[::1]", VEC, MAT), inline=True)
def sites_on_plane_uv(
    site_xpos: np.ndarray, sites: np.ndarray, origin_0: np.ndarray, R_0P: np.ndarray
) -> np.ndarray:
    """Plane coordinates (k, 2) of the sites ``sites`` (``MjData.site_xpos`` rows)."""
    uv_m = np.zeros((sites.size, 2))
    for k in range(sites.size):
        for j in range(3):  # R_0P^T (p - origin), its u and v rows
            offset_m = site_xpos[sites[k], j] - origin_0[j]
            uv_m[k, 0] += R_0P[j, 0] * offset_m
            uv_m[k, 1] += R_0P[j, 1] * offset_m
    return uv_m


@kernel(args(MAT, MAT), inline=True)
def distances_m(a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
    """Row by row, the distance between two sets of points (k, 2)."""
    out = np.empty(a_m.shape[0])
    for k in range(a_m.shape[0]):
        out[k] = math.sqrt((a_m[k, 0] - b_m[k, 0]) ** 2 + (a_m[k, 1] - b_m[k, 1]) ** 2)
    return out
