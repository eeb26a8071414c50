"""The true surface: a depth map over the reference plane, and its MuJoCo heightfield.

Only the simulator sees this module (docs/design.md): the controller knows the reference plane,
never the surface. A surface is a depth map ``d(u, v) >= 0`` along the plane normal n (metres, away
from the robot) over plane coordinates u (across) and v (up); its points are

    P(u, v) = origin + u e_u + v e_v + d(u, v) n,

and its unit normal pointing into the surface is ``normalize(n - d_u e_u - d_v e_v)``.

Every kind of ``surface.kind`` becomes a depth field with an analytic gradient (``cab_front``,
``plane``, ``cylinder``, ``wavy``) or a bilinear grid with central-difference gradients
(``heightmap``, ``mesh``). ``add_surface`` turns any of them into a MuJoCo heightfield whose top
lies exactly on P(u, v) at its grid points.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple, Protocol

import mujoco
import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from cabclean.config import CabFrontConfig, RegionConfig, SurfaceConfig
from cabclean.prior import ReferencePlane

FloatArray = npt.NDArray[np.float64]

SURFACE_GEOM = "surface"  # name of the surface geom in the MuJoCo model
SURFACE_HFIELD = "surface_hfield"  # name of its hfield asset
HFIELD_BASE_M = 0.05  # thickness of the heightfield's solid base behind its deepest point
LEAN_BLEND_M = 0.30  # cab front: length over which the lean-back blends in, centred on its start
WINDSCREEN_EDGE_M = 0.02  # cab front: width of the smooth edge of the windscreen step
MESH_SUFFIXES = (".stl", ".obj", ".ply")
DEFECT_EDGE_M = 0.01  # width of the smooth edge of a step or gap (one default heightfield cell)
# Contact impedance that grows from 0 at first touch to 0.95 over 1 mm of penetration. MuJoCo's
# default starts at 0.9: a light sprung sponge cell pressed on with it falls into a relaxation
# oscillation (a one-step loss of contact every ~13 ms, an 80 Hz chatter of the contact force)
# that a graded onset removes.
CONTACT_SOLIMP = [0.0, 0.95, 0.001, 0.5, 2.0]

_MIN_SEARCH_STEP_M = 0.005  # grid step of the search for the cab front's nearest point
_RAY_CANDIDATES_PER_BATCH = 2_000_000  # bounds the memory of the mesh ray cast
_BARYCENTRIC_TOL = 1e-9  # rays through a shared edge or vertex hit at least one triangle


class SurfaceError(ValueError):
    """An unusable surface; the one-line message names the configuration key at fault."""


class Extent(NamedTuple):
    """A rectangle in plane coordinates (metres): where a surface is defined."""

    u_min_m: float
    u_max_m: float
    v_min_m: float
    v_max_m: float

    @property
    def width_m(self) -> float:
        return self.u_max_m - self.u_min_m

    @property
    def height_m(self) -> float:
        return self.v_max_m - self.v_min_m

    @property
    def center_uv_m(self) -> tuple[float, float]:
        return 0.5 * (self.u_min_m + self.u_max_m), 0.5 * (self.v_min_m + self.v_max_m)


class DepthField(Protocol):
    """A depth map d(u, v) along n and its gradient, vectorised over arrays of one shape."""

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """Depth in metres at points (u, v); ``u`` and ``v`` have the same shape."""
        ...

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The partial derivatives (d_u, d_v), dimensionless, at points (u, v)."""
        ...


@dataclass(frozen=True)
class Surface:
    """The true surface over a reference plane (see the module docstring for the maths)."""

    kind: str
    plane: ReferencePlane
    extent: Extent
    field: DepthField

    def depth(self, u: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
        """Depth d(u, v) along n in metres, shape of ``u`` and ``v`` broadcast."""
        u_m, v_m = _broadcast(u, v)
        return self.field.depth(u_m, v_m)

    def spanned_depth(self, u: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
        """The depth of the surface a flat pad lies on: ``depth`` but over a panel gap, which
        a pad bridges, the panels' on either side."""
        u_m, v_m = _broadcast(u, v)
        field = self.field.base if isinstance(self.field, _PanelGapField) else self.field
        return field.depth(u_m, v_m)

    def point_0(self, u: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
        """World points P(u, v), shape (..., 3)."""
        u_m, v_m = _broadcast(u, v)
        uvd = np.stack([u_m, v_m, self.field.depth(u_m, v_m)], axis=-1)
        return self.plane.origin_m + uvd @ self.plane.R_0P.T

    def normal_0(self, u: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
        """World unit normals pointing into the surface (away from the robot), shape (..., 3)."""
        u_m, v_m = _broadcast(u, v)
        d_u, d_v = self.field.gradient(u_m, v_m)
        return self._normal_from_slopes(d_u, d_v)

    def fitted_normal_0(
        self, u: FloatArray, v: FloatArray, depth_m: FloatArray | None = None
    ) -> FloatArray:
        """Unit normal of the least-squares plane through the surface over each row's points.

        ``u``, ``v`` are (rows, points) plane coordinates (a flat pad's footprint, say); the
        plane ``d = c0 + c_u u + c_v v`` fits the depths there (``depth_m``, if the caller has
        them already). Shape (rows, 3), into the surface; NaN for a row whose points lie on a
        line (no plane to fit).
        """
        du = u - u.mean(axis=1, keepdims=True)  # centred: the slopes decouple from c0
        dv = v - v.mean(axis=1, keepdims=True)
        depth = self.field.depth(u, v) if depth_m is None else depth_m
        s_uu, s_vv, s_uv = (du * du).sum(1), (dv * dv).sum(1), (du * dv).sum(1)
        s_ud, s_vd = (du * depth).sum(1), (dv * depth).sum(1)
        det = s_uu * s_vv - s_uv * s_uv
        with np.errstate(divide="ignore", invalid="ignore"):
            flat = det <= 1e-12 * (s_uu + s_vv) ** 2
            d_u = np.where(flat, np.nan, (s_vv * s_ud - s_uv * s_vd) / det)
            d_v = np.where(flat, np.nan, (s_uu * s_vd - s_uv * s_ud) / det)
        return self._normal_from_slopes(d_u, d_v)

    def _normal_from_slopes(self, d_u: FloatArray, d_v: FloatArray) -> FloatArray:
        """World unit normal of a depth with slopes ``d_u``, ``d_v``, into the surface."""
        normal_P = np.stack([-d_u, -d_v, np.ones_like(d_u)], axis=-1)
        normal_P /= np.linalg.norm(normal_P, axis=-1, keepdims=True)
        return normal_P @ self.plane.R_0P.T


def _broadcast(u: npt.ArrayLike, v: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    u_m, v_m = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
    return u_m, v_m


# ----------------------------------------------------------------------------- analytic fields


@dataclass(frozen=True)
class _PlaneField:
    depth_m: float

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        return np.full_like(u, self.depth_m)

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        return np.zeros_like(u), np.zeros_like(v)


@dataclass(frozen=True)
class _CylinderField:
    """A vertical cylinder convex towards the robot, its axis at u = center_u_m."""

    center_u_m: float
    radius_m: float
    offset_m: float

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        value, _ = _circle_depth(u - self.center_u_m, self.radius_m)
        return self.offset_m + value

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        _, slope = _circle_depth(u - self.center_u_m, self.radius_m)
        return slope, np.zeros_like(v)


@dataclass(frozen=True)
class _WavyField:
    """Egg-crate bumps: depth in [offset, offset + 2 amplitude], nearest at the patch centre."""

    center_u_m: float
    center_v_m: float
    amplitude_m: float
    wavelength_m: float
    offset_m: float

    def _phases(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        k_per_m = 2.0 * np.pi / self.wavelength_m
        return k_per_m * (u - self.center_u_m), k_per_m * (v - self.center_v_m), k_per_m

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        phase_u, phase_v, _ = self._phases(u, v)
        return self.offset_m + self.amplitude_m * (1.0 - np.cos(phase_u) * np.cos(phase_v))

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        phase_u, phase_v, k_per_m = self._phases(u, v)
        scale = self.amplitude_m * k_per_m
        return (
            scale * np.sin(phase_u) * np.cos(phase_v),
            scale * np.cos(phase_u) * np.sin(phase_v),
        )


@dataclass(frozen=True)
class _CabFrontField:
    """A parametric cab front; ``shift_m`` is added to the raw sum of its features.

    Raw depth = plan curvature (a circle across u) + lean-back above ``slope_start_m`` (a
    quadratic blend of length ``LEAN_BLEND_M``, so the slope has no kink) + the windscreen
    recess (a step with a smooth edge ``WINDSCREEN_EDGE_M`` wide) - two headlight domes.
    """

    cab: CabFrontConfig
    shift_m: float = 0.0

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        cab = self.cab
        plan, _ = _circle_depth(u, cab.plan_radius_m)
        lean, _ = _lean_depth(v, cab)
        screen, _, _ = _windscreen_weight(u, v, cab)
        lights, _, _ = _headlight_height(u, v, cab)
        return self.shift_m + plan + lean + cab.windscreen_recess_m * screen - lights

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        cab = self.cab
        _, plan_u = _circle_depth(u, cab.plan_radius_m)
        _, lean_v = _lean_depth(v, cab)
        _, screen_u, screen_v = _windscreen_weight(u, v, cab)
        _, lights_u, lights_v = _headlight_height(u, v, cab)
        d_u = plan_u + cab.windscreen_recess_m * screen_u - lights_u
        d_v = lean_v + cab.windscreen_recess_m * screen_v - lights_v
        return d_u, d_v


def _circle_depth(offset_m: FloatArray, radius_m: float) -> tuple[FloatArray, FloatArray]:
    """Depth of a circle of radius ``radius_m`` behind its nearest point, and its slope."""
    root = np.sqrt(radius_m**2 - offset_m**2)
    return radius_m - root, offset_m / root


def _lean_depth(v: FloatArray, cab: CabFrontConfig) -> tuple[FloatArray, FloatArray]:
    """Depth added by leaning back by ``slope_deg`` above ``slope_start_m``, and d/dv."""
    tan_lean = np.tan(np.radians(cab.slope_deg))
    half_blend_m = 0.5 * LEAN_BLEND_M
    rise_m = np.clip(v - cab.slope_start_m, -half_blend_m, None)
    in_blend = rise_m < half_blend_m
    ramp = np.where(in_blend, (rise_m + half_blend_m) ** 2 / (2.0 * LEAN_BLEND_M), rise_m)
    ramp_slope = np.where(in_blend, (rise_m + half_blend_m) / LEAN_BLEND_M, 1.0)
    return tan_lean * ramp, tan_lean * ramp_slope


def _smoothstep(x_m: FloatArray, width_m: float) -> tuple[FloatArray, FloatArray]:
    """A C1 step from 0 (x <= -width/2) to 1 (x >= width/2), and its derivative."""
    t = np.clip(x_m / width_m + 0.5, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t), 6.0 * t * (1.0 - t) / width_m


def _windscreen_weight(
    u: FloatArray, v: FloatArray, cab: CabFrontConfig
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """1 inside the windscreen, 0 outside, smooth across its edge; with d/du and d/dv."""
    across, across_slope = _smoothstep(cab.windscreen_half_width_m - np.abs(u), WINDSCREEN_EDGE_M)
    above, above_slope = _smoothstep(v - cab.windscreen_bottom_m, WINDSCREEN_EDGE_M)
    below, below_slope = _smoothstep(cab.windscreen_top_m - v, WINDSCREEN_EDGE_M)
    weight = across * above * below
    d_u = -np.sign(u) * across_slope * above * below
    d_v = across * (above_slope * below - above * below_slope)
    return weight, d_u, d_v


def _headlight_height(
    u: FloatArray, v: FloatArray, cab: CabFrontConfig
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """How far the two headlight domes stand out towards the robot, with d/du and d/dv.

    Each dome is ``bulge (1 - (rho / radius)^2)^2`` within its radius: flat-topped and with a
    smooth (C1) rim.
    """
    height = np.zeros_like(u)
    d_u = np.zeros_like(height)
    d_v = np.zeros_like(height)
    radius2 = cab.headlight_radius_m**2
    for center_u_m in (-cab.headlight_u_m, cab.headlight_u_m):
        du_m = u - center_u_m
        dv_m = v - cab.headlight_v_m
        falloff = np.clip(1.0 - (du_m**2 + dv_m**2) / radius2, 0.0, None)
        height = height + cab.headlight_bulge_m * falloff**2
        slope = -4.0 * cab.headlight_bulge_m * falloff / radius2
        d_u = d_u + slope * du_m
        d_v = d_v + slope * dv_m
    return height, d_u, d_v


def _minimum_depth(field: DepthField, extent: Extent) -> float:
    """The smallest depth over ``extent``: a grid search polished by a bounded local search."""
    u_axis = axis_samples(extent.u_min_m, extent.u_max_m, _MIN_SEARCH_STEP_M)
    v_axis = axis_samples(extent.v_min_m, extent.v_max_m, _MIN_SEARCH_STEP_M)
    u_grid, v_grid = np.meshgrid(u_axis, v_axis)
    depth = field.depth(u_grid, v_grid)
    row, col = np.unravel_index(np.argmin(depth), depth.shape)

    def objective(uv: FloatArray) -> tuple[float, FloatArray]:
        u_m, v_m = np.asarray(uv[0]), np.asarray(uv[1])
        d_u, d_v = field.gradient(u_m, v_m)
        return float(field.depth(u_m, v_m)), np.array([float(d_u), float(d_v)])

    result = minimize(
        objective,
        x0=np.array([u_axis[col], v_axis[row]]),
        jac=True,
        method="L-BFGS-B",
        bounds=[(extent.u_min_m, extent.u_max_m), (extent.v_min_m, extent.v_max_m)],
    )
    return min(float(result.fun), float(depth[row, col]))


# ----------------------------------------------------------------------------- grid fields


@dataclass(frozen=True)
class _GridField:
    """Bilinear interpolation of depths on a regular grid (rows up v, columns across u).

    ``layers[..., 0]`` holds the depth, ``layers[..., 1:]`` its central-difference gradient
    (d_u, d_v), interpolated the same way so the normal varies smoothly. Queries outside the
    grid are clamped to its edge.
    """

    u0_m: float
    v0_m: float
    du_m: float
    dv_m: float
    layers: FloatArray  # (n_v, n_u, 3)

    @classmethod
    def from_depths(cls, extent: Extent, depth_m: FloatArray) -> _GridField:
        n_v, n_u = depth_m.shape
        du_m = extent.width_m / (n_u - 1)
        dv_m = extent.height_m / (n_v - 1)
        grad_v, grad_u = np.gradient(depth_m, dv_m, du_m)
        layers = np.stack([depth_m, grad_u, grad_v], axis=-1)
        return cls(extent.u_min_m, extent.v_min_m, du_m, dv_m, layers)

    def _interpolate(self, u: FloatArray, v: FloatArray) -> FloatArray:
        n_v, n_u, _ = self.layers.shape
        col_f = np.clip((u - self.u0_m) / self.du_m, 0.0, n_u - 1)
        row_f = np.clip((v - self.v0_m) / self.dv_m, 0.0, n_v - 1)
        col = np.minimum(col_f.astype(int), n_u - 2)
        row = np.minimum(row_f.astype(int), n_v - 2)
        t_u = (col_f - col)[..., None]
        t_v = (row_f - row)[..., None]
        lower = (1.0 - t_u) * self.layers[row, col] + t_u * self.layers[row, col + 1]
        upper = (1.0 - t_u) * self.layers[row + 1, col] + t_u * self.layers[row + 1, col + 1]
        return (1.0 - t_v) * lower + t_v * upper

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        return self._interpolate(u, v)[..., 0]

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        values = self._interpolate(u, v)
        return values[..., 1], values[..., 2]


def axis_samples(start_m: float, stop_m: float, step_m: float) -> FloatArray:
    """Evenly spaced samples from start to stop inclusive (either way), at most ``step_m`` apart."""
    count = int(np.ceil(abs(stop_m - start_m) / step_m - 1e-9)) + 1
    return np.linspace(start_m, stop_m, max(count, 2))


def _existing_file(cfg: SurfaceConfig, suffixes: tuple[str, ...]) -> Path:
    if cfg.file is None:
        raise SurfaceError(f"surface.file: required for surface.kind '{cfg.kind}'")
    path = Path(cfg.file)
    if path.suffix.lower() not in suffixes:
        raise SurfaceError(
            f"surface.file: '{path.name}' has the wrong suffix for surface.kind '{cfg.kind}' "
            f"(expected {', '.join(suffixes)})"
        )
    if not path.is_file():
        raise SurfaceError(f"surface.file: no such file '{path}'")
    return path


def _checked_depths(depth_m: FloatArray, cfg: SurfaceConfig, what: str) -> FloatArray:
    """Offset depths, refused if any is not finite or lies in front of the reference plane."""
    if not np.all(np.isfinite(depth_m)):
        raise SurfaceError(f"surface.file: {what} holds NaN or infinite values")
    depth_m = depth_m + cfg.depth_offset_m
    if depth_m.min() < 0.0:
        raise SurfaceError(
            f"surface.file: {what} reaches {depth_m.min():.4f} m, in front of the reference "
            "plane (depths must be >= 0)"
        )
    return depth_m


def _load_depth_map(cfg: SurfaceConfig) -> FloatArray:
    path = _existing_file(cfg, (".npy",))
    try:
        raw = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise SurfaceError(f"surface.file: cannot read '{path}' ({exc})") from exc
    if not np.issubdtype(raw.dtype, np.integer) and not np.issubdtype(raw.dtype, np.floating):
        raise SurfaceError(f"surface.file: '{path.name}' holds {raw.dtype}, not real numbers")
    if raw.ndim != 2 or min(raw.shape) < 2:
        raise SurfaceError(
            f"surface.file: '{path.name}' has shape {raw.shape}; a depth map is 2-D, "
            "at least 2 x 2 (rows up the height, columns across the width)"
        )
    return _checked_depths(raw.astype(float), cfg, f"'{path.name}'")


def _load_mesh_triangles_P(cfg: SurfaceConfig, plane: ReferencePlane) -> FloatArray:
    """The mesh's triangles in plane coordinates (u, v, depth), shape (n, 3, 3)."""
    import trimesh  # here, not above: 0.8 s of every run's start, and only a mesh needs it

    path = _existing_file(cfg, MESH_SUFFIXES)
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for a bad file
        raise SurfaceError(f"surface.file: cannot read mesh '{path}' ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise SurfaceError(f"surface.file: '{path.name}' holds no triangles")
    return plane.to_plane(np.asarray(mesh.triangles, dtype=float))


def _index_range(
    low_m: FloatArray, high_m: FloatArray, axis: FloatArray
) -> tuple[npt.NDArray[np.int_], npt.NDArray[np.int_]]:
    """First and last index of a regular ``axis``'s samples in [low, high]; none if last < first."""
    step_m = axis[1] - axis[0]
    first = np.ceil((low_m - axis[0]) / step_m - 1e-6).astype(int).clip(0, None)
    last = np.floor((high_m - axis[0]) / step_m + 1e-6).astype(int).clip(None, len(axis) - 1)
    return first, last


def _cast_rays_along_normal(
    triangles_P: FloatArray,
    u_axis: FloatArray,
    v_axis: FloatArray,
    candidates_per_batch: int = _RAY_CANDIDATES_PER_BATCH,
) -> FloatArray:
    """Depth of the nearest triangle along n for every grid point (NaN where none is hit).

    All rays run parallel to n, so ray casting reduces to rasterising each triangle's (u, v)
    projection onto the grid and interpolating its depth barycentrically. Each triangle is
    tested against the grid points in its bounding box, in batches of whole triangles of about
    ``candidates_per_batch`` (triangle, grid point) pairs, which bound the memory.
    """
    corner = triangles_P[:, 0]
    edge_b = triangles_P[:, 1] - corner
    edge_c = triangles_P[:, 2] - corner
    det = edge_b[:, 0] * edge_c[:, 1] - edge_b[:, 1] * edge_c[:, 0]
    size2 = np.abs(edge_b[:, :2]).max(axis=1) * np.abs(edge_c[:, :2]).max(axis=1)
    faces_n = np.abs(det) > 1e-12 * size2  # a triangle parallel to n is never hit face-on
    col_lo, col_hi = _index_range(
        triangles_P[:, :, 0].min(axis=1), triangles_P[:, :, 0].max(axis=1), u_axis
    )
    row_lo, row_hi = _index_range(
        triangles_P[:, :, 1].min(axis=1), triangles_P[:, :, 1].max(axis=1), v_axis
    )
    n_cols = (col_hi - col_lo + 1).clip(0, None)
    counts = np.where(faces_n, n_cols * (row_hi - row_lo + 1).clip(0, None), 0)

    nearest = np.full(len(v_axis) * len(u_axis), np.inf)
    ends = np.cumsum(counts)
    cuts = np.searchsorted(ends, np.arange(candidates_per_batch, ends[-1], candidates_per_batch))
    for batch in np.split(np.arange(len(counts)), cuts):
        batch_counts = counts[batch]
        tri = np.repeat(batch, batch_counts)
        # each pair's index within its own triangle's bounding box: starts count from the batch's
        batch_starts = np.cumsum(batch_counts) - batch_counts
        offset = np.arange(len(tri)) - np.repeat(batch_starts, batch_counts)
        row = row_lo[tri] + offset // n_cols[tri]
        col = col_lo[tri] + offset % n_cols[tri]
        rel_u = u_axis[col] - corner[tri, 0]
        rel_v = v_axis[row] - corner[tri, 1]
        s = (rel_u * edge_c[tri, 1] - rel_v * edge_c[tri, 0]) / det[tri]
        t = (edge_b[tri, 0] * rel_v - edge_b[tri, 1] * rel_u) / det[tri]
        hit = (s >= -_BARYCENTRIC_TOL) & (t >= -_BARYCENTRIC_TOL) & (s + t <= 1 + _BARYCENTRIC_TOL)
        depth = corner[tri, 2] + s * edge_b[tri, 2] + t * edge_c[tri, 2]
        np.minimum.at(nearest, row[hit] * len(u_axis) + col[hit], depth[hit])
    nearest[np.isinf(nearest)] = np.nan
    return nearest.reshape(len(v_axis), len(u_axis))


# ----------------------------------------------------------------------------- builders


def _patch_extent(cfg: SurfaceConfig) -> Extent:
    """The width_m x height_m patch centred at (center_u_m, center_v_m)."""
    for key, value in (("width_m", cfg.width_m), ("height_m", cfg.height_m)):
        if not value > 0.0:
            raise SurfaceError(f"surface.{key}: must be positive, got {value}")
    half_u, half_v = 0.5 * cfg.width_m, 0.5 * cfg.height_m
    return Extent(
        cfg.center_u_m - half_u,
        cfg.center_u_m + half_u,
        cfg.center_v_m - half_v,
        cfg.center_v_m + half_v,
    )


def _build_cab_front(cfg: SurfaceConfig, plane: ReferencePlane) -> tuple[DepthField, Extent]:
    cab = cfg.cab_front
    if cab.height_m <= cab.bottom_m:
        raise SurfaceError("surface.cab_front.height_m: must exceed surface.cab_front.bottom_m")
    if cab.plan_radius_m <= 0.5 * cab.width_m:
        raise SurfaceError("surface.cab_front.plan_radius_m: must exceed half the cab width")
    extent = Extent(-0.5 * cab.width_m, 0.5 * cab.width_m, cab.bottom_m, cab.height_m)
    raw = _CabFrontField(cab)
    field: DepthField = replace(raw, shift_m=cfg.depth_offset_m - _minimum_depth(raw, extent))
    if cab.panel_gap_u_m or cab.panel_gap_v_m:
        _check_panel_gaps(cab, extent, cfg.resolution_m)
        field = _PanelGapField(field, cab)
    return field, extent


def _check_panel_gaps(cab: CabFrontConfig, extent: Extent, resolution_m: float) -> None:
    """Refuse a panel gap off the front, or one the heightfield's grid cannot hold."""
    for key, values, low_m, high_m in (
        ("panel_gap_u_m", cab.panel_gap_u_m, extent.u_min_m, extent.u_max_m),
        ("panel_gap_v_m", cab.panel_gap_v_m, extent.v_min_m, extent.v_max_m),
    ):
        for value in values:
            if not low_m < value < high_m:
                raise SurfaceError(
                    f"surface.cab_front.{key}: {value} m lies off the front "
                    f"({low_m:.3f}..{high_m:.3f} m)"
                )
    if resolution_m > 0.5 * cab.panel_gap_width_m:
        raise SurfaceError(
            f"surface.resolution_m: {resolution_m} m cannot hold panel gaps "
            f"{cab.panel_gap_width_m} m wide (surface.cab_front.panel_gap_width_m); at most "
            f"half their width, {0.5 * cab.panel_gap_width_m:g} m, puts a grid point on each "
            "gap's floor"
        )


def _build_plane(cfg: SurfaceConfig, plane: ReferencePlane) -> tuple[DepthField, Extent]:
    return _PlaneField(cfg.depth_offset_m), _patch_extent(cfg)


def _build_cylinder(cfg: SurfaceConfig, plane: ReferencePlane) -> tuple[DepthField, Extent]:
    extent = _patch_extent(cfg)
    if cfg.width_m >= 2.0 * cfg.cylinder_radius_m:
        raise SurfaceError(
            f"surface.width_m: the patch ({cfg.width_m} m) must be narrower than the cylinder "
            f"(2 x surface.cylinder_radius_m = {2.0 * cfg.cylinder_radius_m} m)"
        )
    return _CylinderField(cfg.center_u_m, cfg.cylinder_radius_m, cfg.depth_offset_m), extent


def _build_wavy(cfg: SurfaceConfig, plane: ReferencePlane) -> tuple[DepthField, Extent]:
    field = _WavyField(
        cfg.center_u_m,
        cfg.center_v_m,
        cfg.wavy_amplitude_m,
        cfg.wavy_wavelength_m,
        cfg.depth_offset_m,
    )
    return field, _patch_extent(cfg)


def _build_heightmap(cfg: SurfaceConfig, plane: ReferencePlane) -> tuple[DepthField, Extent]:
    extent = _patch_extent(cfg)
    return _GridField.from_depths(extent, _load_depth_map(cfg)), extent


def _build_mesh(cfg: SurfaceConfig, plane: ReferencePlane) -> tuple[DepthField, Extent]:
    extent = _patch_extent(cfg)
    triangles_P = _load_mesh_triangles_P(cfg, plane)
    u_axis = axis_samples(extent.u_min_m, extent.u_max_m, cfg.resolution_m)
    v_axis = axis_samples(extent.v_min_m, extent.v_max_m, cfg.resolution_m)
    depth_m = _cast_rays_along_normal(triangles_P, u_axis, v_axis, _RAY_CANDIDATES_PER_BATCH)
    missed = np.argwhere(np.isnan(depth_m))
    if len(missed):
        row, col = missed[0]
        raise SurfaceError(
            f"surface.file: the mesh does not cover the patch: {len(missed)} rays along n miss it, "
            f"e.g. at u = {u_axis[col]:.3f} m, v = {v_axis[row]:.3f} m"
        )
    return _GridField.from_depths(extent, _checked_depths(depth_m, cfg, "the mesh")), extent


_BUILDERS: dict[str, Callable[[SurfaceConfig, ReferencePlane], tuple[DepthField, Extent]]] = {
    "cab_front": _build_cab_front,
    "plane": _build_plane,
    "cylinder": _build_cylinder,
    "wavy": _build_wavy,
    "heightmap": _build_heightmap,
    "mesh": _build_mesh,
}


def build_surface(surface_cfg: SurfaceConfig, plane: ReferencePlane) -> Surface:
    """The true surface that ``surface_cfg`` describes, over ``plane``.

    Kinds and their extents:

    - ``cab_front``: the parametric cab front of ``surface.cab_front`` over the whole front
      (u in +-width/2, v from bottom to height), shifted so its nearest point has depth
      ``depth_offset_m``, then its panel gaps (``panel_gap_*``, none by default) cut in.
    - ``plane``, ``cylinder``, ``wavy``: the width_m x height_m patch centred at
      (center_u_m, center_v_m). ``wavy`` is ``offset + A (1 - cos(k du) cos(k dv))`` with
      ``k = 2 pi / wavelength``: its peak-to-peak depth is twice ``wavy_amplitude_m``.
    - ``heightmap``: a ``.npy`` depth map over that patch, columns across u (column 0 at the
      patch's u_min), rows up v (row 0 lowest), metres along n; bilinear in between.
    - ``mesh``: an STL, OBJ or PLY file in WORLD coordinates, ray cast along n from the plane
      at ``resolution_m`` over the patch; the nearest hit counts, every ray must hit.

    ``depth_offset_m`` is added to every kind's depth.
    """
    field, extent = _BUILDERS[surface_cfg.kind](surface_cfg, plane)
    if surface_cfg.step_m != 0.0 or surface_cfg.gap_width_m > 0.0:
        field = _DefectField(field, surface_cfg)
    return Surface(kind=surface_cfg.kind, plane=plane, extent=extent, field=field)


@dataclass(frozen=True)
class _DefectField:
    """Surface faults on top of any kind: a step across u and a gap (issue 7).

    Beyond ``step_u_m`` the surface lies ``step_m`` deeper (negative: nearer the robot), like
    the windscreen's edge; between ``gap_u_m`` and ``gap_u_m + gap_width_m`` it drops away by
    ``gap_depth_m``, like the joint between two panels. Edges are ``DEFECT_EDGE_M`` wide.
    """

    base: DepthField
    cfg: SurfaceConfig

    def _defects(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        c = self.cfg
        step, step_rate = _smoothstep(u - c.step_u_m, DEFECT_EDGE_M)
        depth = c.step_m * step
        rate = c.step_m * step_rate
        if c.gap_width_m > 0.0:
            rise, rise_rate = _smoothstep(u - c.gap_u_m, DEFECT_EDGE_M)
            fall, fall_rate = _smoothstep(u - c.gap_u_m - c.gap_width_m, DEFECT_EDGE_M)
            depth = depth + c.gap_depth_m * (rise - fall)
            rate = rate + c.gap_depth_m * (rise_rate - fall_rate)
        return depth, rate

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        return self.base.depth(u, v) + self._defects(u)[0]

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        d_u, d_v = self.base.gradient(u, v)
        return d_u + self._defects(u)[1], d_v


@dataclass(frozen=True)
class _PanelGapField:
    """Panel gaps cut into the cab front (issue 30): rectangular grooves along v at each
    ``panel_gap_u_m`` and along u at each ``panel_gap_v_m``, ``panel_gap_width_m`` wide, their
    floors ``panel_gap_depth_m`` behind the panels (where two cross, still that deep).

    The walls are sheer: the depth steps at ``|u - u_gap| = width / 2``, the gradient is the
    panels' on either side, and the heightfield's grid turns each wall into a slope one cell wide.
    """

    base: DepthField
    cab: CabFrontConfig

    def in_gap(self, u: FloatArray, v: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether each point (u, v) lies inside a gap (strictly between its walls)."""
        half_m = 0.5 * self.cab.panel_gap_width_m
        inside = np.zeros(np.shape(u), dtype=bool)
        for u_gap_m in self.cab.panel_gap_u_m:
            inside |= np.abs(u - u_gap_m) < half_m
        for v_gap_m in self.cab.panel_gap_v_m:
            inside |= np.abs(v - v_gap_m) < half_m
        return inside

    def depth(self, u: FloatArray, v: FloatArray) -> FloatArray:
        return self.base.depth(u, v) + self.cab.panel_gap_depth_m * self.in_gap(u, v)

    def gradient(self, u: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        return self.base.gradient(u, v)


# ----------------------------------------------------------------------------- MuJoCo


def R_0H(plane: ReferencePlane) -> FloatArray:
    """Orientation of the heightfield frame H: x = -e_u, y = e_v, z = -n (its top faces the robot).

    Seen from the robot (looking along +n), H's x runs to the right and y up.
    """
    e_u, e_v, n = plane.R_0P.T
    return np.column_stack([-e_u, e_v, -n])


def add_surface(
    spec: mujoco.MjSpec,
    surface: Surface,
    resolution_m: float,
    friction: float,
    time_constant_s: float,
    material: str | None = None,
) -> str:
    """Add the surface to ``spec.worldbody`` as a heightfield geom; return the geom's name.

    MuJoCo puts hfield sample (row r, column c) at local x = -size0 + 2 size0 c / (ncol - 1),
    y = -size1 + 2 size1 r / (nrow - 1), z = elevation[r, c] size2, with the elevations scaled to
    [0, 1]. With frame H (``R_0H``) centred on the extent at depth d_max, column c samples
    u = u_max - c du and row r samples v = v_min + r dv; the elevation is d_max - d, so the top of
    the heightfield at each sample is exactly P(u, v). Collision bits: contype 1, conaffinity 2
    (the arm and the pad cells use 2 and 1, so they touch the surface but not each other).
    ``solref = (time_constant_s, 1)``; the friction is set on purpose since MuJoCo takes the
    larger of two geoms' values. Pass ``material`` to paint it (see ``soil.add_soil_texture``).
    """
    extent = surface.extent
    u_cols = axis_samples(extent.u_max_m, extent.u_min_m, resolution_m)
    v_rows = axis_samples(extent.v_min_m, extent.v_max_m, resolution_m)
    depth_m = surface.depth(u_cols[None, :], v_rows[:, None])
    depth_max_m = float(depth_m.max())
    span_m = depth_max_m - float(depth_m.min())
    elevation = (depth_max_m - depth_m) / span_m if span_m > 0.0 else np.zeros_like(depth_m)
    spec.add_hfield(
        name=SURFACE_HFIELD,
        size=[0.5 * extent.width_m, 0.5 * extent.height_m, max(span_m, 1e-6), HFIELD_BASE_M],
        nrow=len(v_rows),
        ncol=len(u_cols),
        userdata=elevation.ravel(),
    )
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R_0H(surface.plane).ravel())
    geom = spec.worldbody.add_geom(
        name=SURFACE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=SURFACE_HFIELD,
        pos=surface.plane.to_world(*extent.center_uv_m, depth_max_m),
        quat=quat,
        friction=[friction, 0.005, 0.0001],
        solref=[time_constant_s, 1.0],
        solimp=CONTACT_SOLIMP,
        condim=3,
        contype=1,
        conaffinity=2,
        group=0,
    )
    if material is not None:
        geom.material = material
    return SURFACE_GEOM


class RegionKeys(NamedTuple):
    """The keys that set a region's sides, bottom and top: named when it leaves the surface."""

    sides: str = "task.region"
    bottom: str = "task.region"
    top: str = "task.region"
    what: str = ""  # what the region is, when not task.region itself


PATCH_REGION_KEYS = RegionKeys()


def check_region_on_surface(
    surface: Surface,
    region: RegionConfig,
    wash_line_m: float,
    margin_m: float,
    keys: RegionKeys = PATCH_REGION_KEYS,
) -> None:
    """Refuse a region above the wash line, or one that leaves the surface grown by a margin;
    the message names the key in ``keys`` that set the edge at fault."""
    extent = surface.extent
    if region.v_max_m > wash_line_m:
        raise SurfaceError(
            f"task.region.v_max_m: {region.v_max_m} m lies above the wash line "
            f"(surface.wash_line_m = {wash_line_m} m)"
        )
    off_sides = (
        region.u_min_m - margin_m < extent.u_min_m or region.u_max_m + margin_m > extent.u_max_m
    )
    off_bottom = region.v_min_m - margin_m < extent.v_min_m
    off_top = region.v_max_m + margin_m > extent.v_max_m
    if off_sides or off_bottom or off_top:
        key = keys.sides if off_sides else keys.bottom if off_bottom else keys.top
        raise SurfaceError(
            f"{key}: {keys.what}u {region.u_min_m:g}..{region.u_max_m:g} m, v "
            f"{region.v_min_m:g}..{region.v_max_m:g} m (+ {margin_m} m margin) leaves the "
            f"surface, which spans u {extent.u_min_m:.3f}..{extent.u_max_m:.3f} m, "
            f"v {extent.v_min_m:.3f}..{extent.v_max_m:.3f} m"
        )
