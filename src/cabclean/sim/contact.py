"""One contact per sponge cell: each cell's sphere meets the plane tangent to the heightfield at
the point of the heightfield nearest to it (issue 14, a cheaper sponge contact).

MuJoCo meets a sphere with a heightfield prism by prism, and a cell pressed on the surface
overlaps two to six of the 10 mm grid's triangular prisms: 90 contacts for 25 cells, nearly all
of them the same contact repeated on coplanar faces, and each costs collision, constraint rows
and solver time. Here each cell's sphere meets instead one plane of its own, a mocap body that
``CellPlanes.place`` puts, before every physics step, through the nearest point of the
heightfield's triangles to the sphere's centre, normal to the direction from that point to the
centre. On a face that is the face's plane; over an edge or a corner the normal turns with the
sphere as the prism's own contact normal does. The pair's parameters are those MuJoCo would
give the cell and the heightfield (``mixed_pair_parameters``), so the contact is as stiff, as
damped and as rough as before; the heightfield stays in the world for the rest of the tool and
for the eye.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from cabclean.jit import MAT, VEC, args, kernel

PLANE_PREFIX = "cell_plane"
PLANE_AWAY_M = 1.0  # where a plane waits, behind the surface, while its cell is out of reach
REACH_MARGIN_M = 0.002  # beyond the sphere's radius: a cell moves far less in one step


@dataclass(frozen=True)
class PairParameters:
    """What MuJoCo's contact between two geoms uses (``mj_contactParam``'s mix of the two)."""

    condim: int
    friction: tuple[float, float, float, float, float]  # slide, slide, spin, roll, roll
    solref: tuple[float, float]
    solimp: tuple[float, float, float, float, float]
    margin: float
    gap: float


def mixed_pair_parameters(geom_a: mujoco.MjsGeom, geom_b: mujoco.MjsGeom) -> PairParameters:
    """The parameters MuJoCo mixes for two geoms of equal priority with standard ``solref``.

    The larger condim, friction (each of slide, spin and roll), margin and gap; ``solref`` and
    ``solimp`` weighted by ``solmix`` (``_solmix``).
    """
    if geom_a.priority != geom_b.priority or min(geom_a.solref[0], geom_b.solref[0]) <= 0:
        raise ValueError(
            f"geoms {geom_a.name!r} and {geom_b.name!r}: only equal priorities and standard "
            "solref are mixed here"
        )
    solmix_a, solmix_b = _solmix(geom_a), _solmix(geom_b)
    total = solmix_a + solmix_b
    mix = 0.5 if total < mujoco.mjMINVAL else solmix_a / total
    slide, spin, roll = np.maximum(geom_a.friction, geom_b.friction).tolist()
    solref = mix * np.asarray(geom_a.solref) + (1 - mix) * np.asarray(geom_b.solref)
    solimp = mix * np.asarray(geom_a.solimp) + (1 - mix) * np.asarray(geom_b.solimp)
    return PairParameters(
        condim=max(geom_a.condim, geom_b.condim),
        friction=(slide, slide, spin, roll, roll),
        solref=(float(solref[0]), float(solref[1])),
        solimp=tuple(float(x) for x in solimp),  # type: ignore[arg-type]
        margin=max(geom_a.margin, geom_b.margin),
        gap=max(geom_a.gap, geom_b.gap),
    )


def _solmix(geom: mujoco.MjsGeom) -> float:
    """The geom's weight in the mix of ``solref`` and ``solimp``: its ``solmix`` up to MuJoCo
    4.0; 4.1 took the attribute away and weighs the two geoms equally, as equal ``solmix`` do."""
    return float(getattr(geom, "solmix", 1.0))


def plane_name(index: int) -> str:
    return f"{PLANE_PREFIX}{index}"


def add_cell_planes(spec: mujoco.MjSpec, cell_geoms: list[str], surface_geom: str) -> None:
    """A mocap plane for each cell's contact sphere, and the pair that alone lets them meet.

    The planes collide with nothing else and are not drawn (group 5, clear). The cells'
    spheres must not meet the heightfield themselves (``tool.CELL_COLLISION_BITS``).
    """
    surface = spec.geom(surface_geom)
    for index, name in enumerate(cell_geoms):
        sphere = spec.geom(name)
        body = spec.worldbody.add_body(name=plane_name(index), mocap=True, pos=[0, 0, -10.0])
        body.add_geom(
            name=plane_name(index), type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.02, 0.02, 0.01],
            contype=0, conaffinity=0, group=5, rgba=[0, 0, 0, 0],
        )  # fmt: skip
        mixed = mixed_pair_parameters(sphere, surface)
        spec.add_pair(
            name=plane_name(index), geomname1=name, geomname2=plane_name(index),
            condim=mixed.condim, friction=list(mixed.friction), solref=list(mixed.solref),
            solimp=list(mixed.solimp), margin=mixed.margin, gap=mixed.gap,
        )  # fmt: skip


class HeightfieldGrid(NamedTuple):
    """A heightfield geom's samples and frame H, as ``tangent_planes`` and ``nearest_in_H``
    read them."""

    p_0H: np.ndarray  # (3,)
    R_0H: np.ndarray  # (3, 3)
    heights_m: np.ndarray  # (rows, cols) the samples' tops in H
    dx_m: float
    dy_m: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel, surface_geom: str) -> HeightfieldGrid:
        hfield_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, surface_geom)
        hfield = model.geom_dataid[hfield_geom]
        nrow, ncol = int(model.hfield_nrow[hfield]), int(model.hfield_ncol[hfield])
        size_x, size_y, size_z, _ = model.hfield_size[hfield]
        start = model.hfield_adr[hfield]
        elevation = model.hfield_data[start : start + nrow * ncol].reshape(nrow, ncol)
        R_0H = np.zeros(9)
        mujoco.mju_quat2Mat(R_0H, model.geom_quat[hfield_geom])
        return cls(
            np.array(model.geom_pos[hfield_geom], dtype=float), R_0H.reshape(3, 3),
            np.ascontiguousarray(elevation, dtype=float) * size_z, 2.0 * size_x / (ncol - 1),
            2.0 * size_y / (nrow - 1),
        )  # fmt: skip


class TangentPlaneArrays(NamedTuple):
    """What ``tangent_planes`` places the cells' planes with, in its order, for one ``MjData``."""

    geom_xpos_0: np.ndarray  # (geoms, 3) the data's
    spheres: np.ndarray  # (cells,) int64 the cells' sphere geoms
    p_0H: np.ndarray  # (3,) the heightfield's frame H
    R_0H: np.ndarray  # (3, 3)
    heights_m: np.ndarray  # (rows, cols)
    dx_m: float
    dy_m: float
    reach_m: float
    plane_pos_0: np.ndarray  # (cells, 3) the planes' mocap positions in the data
    plane_quat: np.ndarray  # (cells, 4)


class CellPlanes:
    """Puts each cell's plane where its sphere meets the heightfield, before a physics step.

    The spheres' centres are those of the last kinematics (the step before): at 0.2 m/s a cell
    is 0.2 mm further on, and the plane of the nearest point barely turns in that.
    """

    def __init__(self, model: mujoco.MjModel, cell_geoms: list[str], surface_geom: str) -> None:
        geom = mujoco.mjtObj.mjOBJ_GEOM
        self._spheres = np.array(
            [mujoco.mj_name2id(model, geom, name) for name in cell_geoms], dtype=np.int64
        )
        mocap = [
            int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)])
            for name in map(plane_name, range(len(cell_geoms)))
        ]
        if mocap != list(range(mocap[0], mocap[0] + len(mocap))):
            raise ValueError("the cells' planes must be consecutive mocap bodies")
        self._mocap = slice(mocap[0], mocap[0] + len(mocap))
        grid = HeightfieldGrid.from_model(model, surface_geom)
        self._p_0H, self._R_0H, self._heights_m = grid.p_0H, grid.R_0H, grid.heights_m
        self._dx_m, self._dy_m = grid.dx_m, grid.dy_m
        self._reach_m = float(model.geom_size[self._spheres, 0].max()) + REACH_MARGIN_M
        self._data: mujoco.MjData | None = None
        self._geom_xpos = self._mocap_pos = self._mocap_quat = np.zeros((0, 3))

    def arrays(self, data: mujoco.MjData) -> TangentPlaneArrays:
        """What ``place`` places the planes with in ``data``, for a kernel that places them
        itself (``sim.fast_sweep``)."""
        return TangentPlaneArrays(
            data.geom_xpos, self._spheres, self._p_0H, self._R_0H, self._heights_m, self._dx_m,
            self._dy_m, self._reach_m, data.mocap_pos[self._mocap], data.mocap_quat[self._mocap],
        )  # fmt: skip

    def place(self, data: mujoco.MjData) -> None:
        """Move the planes to the spheres' nearest points (call before ``mj_step``/``mj_step1``)."""
        if self._data is not data:  # views of its buffers, made once per data
            self._data, self._geom_xpos = data, data.geom_xpos
            self._mocap_pos, self._mocap_quat = (
                data.mocap_pos[self._mocap],
                data.mocap_quat[self._mocap],
            )
        tangent_planes(
            self._geom_xpos, self._spheres, self._p_0H, self._R_0H, self._heights_m, self._dx_m,
            self._dy_m, self._reach_m, self._mocap_pos, self._mocap_quat,
        )  # fmt: skip


@kernel(inline=True)
def _nearest_on_triangle(
    px: float, py: float, pz: float,
    ax: float, ay: float, az: float,
    bx: float, by: float, bz: float,
    cx: float, cy: float, cz: float,
) -> tuple[float, float, float]:  # fmt: skip
    """The point of triangle abc nearest to p, by the region of the triangle p projects into."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    d1 = abx * (px - ax) + aby * (py - ay) + abz * (pz - az)
    d2 = acx * (px - ax) + acy * (py - ay) + acz * (pz - az)
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    d3 = abx * (px - bx) + aby * (py - by) + abz * (pz - bz)
    d4 = acx * (px - bx) + acy * (py - by) + acz * (pz - bz)
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        return ax + t * abx, ay + t * aby, az + t * abz
    d5 = abx * (px - cx) + aby * (py - cy) + abz * (pz - cz)
    d6 = acx * (px - cx) + acy * (py - cy) + acz * (pz - cz)
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        return ax + t * acx, ay + t * acy, az + t * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + t * (cx - bx), by + t * (cy - by), bz + t * (cz - bz)
    scale = 1.0 / (va + vb + vc)
    v, w = vb * scale, vc * scale
    return ax + v * abx + w * acx, ay + v * aby + w * acy, az + v * abz + w * acz


@kernel(inline=True)
def _surface_under(
    px: float, py: float, heights_m: np.ndarray, dx_m: float, dy_m: float, size_x: float,
    size_y: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """The heightfield's top straight under (px, py) in frame H, and that triangle's normal;
    outside the grid, its nearest edge."""
    nrow, ncol = heights_m.shape
    u = min(max((px + size_x) / dx_m, 0.0), ncol - 1.0)
    v = min(max((py + size_y) / dy_m, 0.0), nrow - 1.0)
    c, r = min(int(u), ncol - 2), min(int(v), nrow - 2)
    fu, fv = u - c, v - r
    z00, z10 = heights_m[r, c], heights_m[r + 1, c]
    z01, z11 = heights_m[r, c + 1], heights_m[r + 1, c + 1]
    if fv >= fu:  # triangle (r, c) (r + 1, c) (r + 1, c + 1)
        slope_x, slope_y = (z11 - z10) / dx_m, (z10 - z00) / dy_m
    else:  # triangle (r, c) (r + 1, c + 1) (r, c + 1)
        slope_x, slope_y = (z01 - z00) / dx_m, (z11 - z01) / dy_m
    z = z00 + fu * dx_m * slope_x + fv * dy_m * slope_y
    norm = math.sqrt(slope_x * slope_x + slope_y * slope_y + 1.0)
    return z, -slope_x / norm, -slope_y / norm, 1.0 / norm


@kernel(inline=True)
def _nearest_in_square(
    px: float, py: float, pz: float, heights_m: np.ndarray, r: int, c: int, dx_m: float,
    dy_m: float, size_x: float, size_y: float, reach_m: float, best: tuple[float, ...],
) -> tuple[float, float, float, float]:  # fmt: skip
    """``best`` (d^2, qx, qy, qz), the nearest point found so far, or square (r, c)'s if one
    of its two triangles has a nearer one (``nearest_in_H``)."""
    y0, y1 = r * dy_m - size_y, (r + 1) * dy_m - size_y
    x0, x1 = c * dx_m - size_x, (c + 1) * dx_m - size_x
    z00, z10 = heights_m[r, c], heights_m[r + 1, c]
    z01, z11 = heights_m[r, c + 1], heights_m[r + 1, c + 1]
    best_d2, qx, qy, qz = best
    # the square's box: no point of its triangles is nearer than the box is
    gx = max(x0 - px, 0.0, px - x1)
    gy = max(y0 - py, 0.0, py - y1)
    gz = max(min(z00, z10, z01, z11) - pz, 0.0, pz - max(z00, z10, z01, z11))
    if gx * gx + gy * gy + gz * gz >= best_d2:
        return best_d2, qx, qy, qz  # nothing in it beats the nearest point found so far
    for half in range(2):
        if half == 0:
            ax, ay, az, bx, by, bz = x0, y0, z00, x0, y1, z10
        else:
            ax, ay, az, bx, by, bz = x0, y0, z00, x1, y0, z01
        cx, cy, cz = x1, y1, z11
        if max(az, bz, cz) < pz - reach_m:
            continue  # wholly below the sphere's reach
        nx, ny, nz = _nearest_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
        dist2 = (px - nx) ** 2 + (py - ny) ** 2 + (pz - nz) ** 2
        if dist2 < best_d2:
            best_d2 = dist2
            qx, qy, qz = nx, ny, nz
    return best_d2, qx, qy, qz


@kernel(inline=True)
def nearest_in_H(
    centre_0: np.ndarray, p_0H: np.ndarray, R_0H: np.ndarray, heights_m: np.ndarray,
    dx_m: float, dy_m: float, reach_m: float,
) -> tuple[float, float, float, float, float, float]:  # fmt: skip
    """The heightfield's point nearest a sphere's centre ``centre_0`` (world) and the way out
    there, both in frame H: (qx, qy, qz, nx, ny, nz).

    ``heights_m[r, c]`` is the top of sample (row r, column c) at x = c dx - size_x,
    y = r dy - size_y in the heightfield's frame H; MuJoCo cuts the square of rows r, r + 1 and
    columns c, c + 1 along its diagonal (r, c) (r + 1, c + 1) (``mjc_ConvexHField``). Only the
    triangles within ``reach_m`` of the centre are searched, the square under the centre
    first: its nearest point lets most of the others' boxes be passed over (6.2 triangles a
    cell against 9.7 in row order, on a patch's sweep). With none, the point is
    ``PLANE_AWAY_M`` beyond the reach straight behind the centre, the way out H's z; a centre
    under the surface is pushed out along the face above.
    """
    nrow, ncol = heights_m.shape
    size_x, size_y = 0.5 * dx_m * (ncol - 1), 0.5 * dy_m * (nrow - 1)
    d0, d1, d2 = centre_0[0] - p_0H[0], centre_0[1] - p_0H[1], centre_0[2] - p_0H[2]
    px = R_0H[0, 0] * d0 + R_0H[1, 0] * d1 + R_0H[2, 0] * d2
    py = R_0H[0, 1] * d0 + R_0H[1, 1] * d1 + R_0H[2, 1] * d2
    pz = R_0H[0, 2] * d0 + R_0H[1, 2] * d1 + R_0H[2, 2] * d2
    c_lo = max(0, math.floor((px - reach_m + size_x) / dx_m))
    c_hi = min(ncol - 1, math.ceil((px + reach_m + size_x) / dx_m))
    r_lo = max(0, math.floor((py - reach_m + size_y) / dy_m))
    r_hi = min(nrow - 1, math.ceil((py + reach_m + size_y) / dy_m))
    best = (math.inf, 0.0, 0.0, 0.0)  # d^2 and the point
    c_under = min(max(math.floor((px + size_x) / dx_m), c_lo), c_hi - 1)
    r_under = min(max(math.floor((py + size_y) / dy_m), r_lo), r_hi - 1)
    under = 1 if r_lo < r_hi and c_lo < c_hi else 0  # a square under it within the reach
    for others in range(2):  # the square under the centre, then the others in row order
        r_0, r_1 = (r_lo, r_hi) if others else (r_under, r_under + under)
        c_0, c_1 = (c_lo, c_hi) if others else (c_under, c_under + under)
        for r in range(r_0, r_1):
            for c in range(c_0, c_1):
                if not (others and r == r_under and c == c_under):
                    best = _nearest_in_square(
                        px, py, pz, heights_m, r, c, dx_m, dy_m, size_x, size_y, reach_m, best
                    )
    best_d2, qx, qy, qz = best
    under_z, ux, uy, uz = _surface_under(px, py, heights_m, dx_m, dy_m, size_x, size_y)
    if pz < under_z:  # under the surface: pushed out along the face above it
        return px, py, under_z, ux, uy, uz
    if best_d2 > reach_m * reach_m:  # out of reach: the point waits behind the sphere
        return px, py, pz - reach_m - PLANE_AWAY_M, 0.0, 0.0, 1.0
    out = max(math.sqrt(best_d2), 1e-12)
    return qx, qy, qz, (px - qx) / out, (py - qy) / out, (pz - qz) / out


@kernel(args(MAT, "int64[::1]", VEC, MAT, MAT, "float64", "float64", "float64", MAT, MAT))
def tangent_planes(
    geom_xpos_0: np.ndarray,
    spheres: np.ndarray,
    p_0H: np.ndarray,
    R_0H: np.ndarray,
    heights_m: np.ndarray,
    dx_m: float,
    dy_m: float,
    reach_m: float,
    plane_pos_0: np.ndarray,
    plane_quat: np.ndarray,
) -> None:
    """Each sphere's plane: through the heightfield's nearest point (``nearest_in_H``), its z
    along the way out; a sphere out of reach has its plane wait ``PLANE_AWAY_M`` beyond it."""
    for i in range(spheres.shape[0]):
        qx, qy, qz, nx, ny, nz = nearest_in_H(
            geom_xpos_0[spheres[i]], p_0H, R_0H, heights_m, dx_m, dy_m, reach_m
        )
        for k in range(3):
            plane_pos_0[i, k] = p_0H[k] + R_0H[k, 0] * qx + R_0H[k, 1] * qy + R_0H[k, 2] * qz
        wx = R_0H[0, 0] * nx + R_0H[0, 1] * ny + R_0H[0, 2] * nz
        wy = R_0H[1, 0] * nx + R_0H[1, 1] * ny + R_0H[1, 2] * nz
        wz = R_0H[2, 0] * nx + R_0H[2, 1] * ny + R_0H[2, 2] * nz
        # the quaternion turning world z onto the normal: about z x n by the angle between
        if wz > -1.0 + 1e-12:
            s = math.sqrt(2.0 * (1.0 + wz))
            plane_quat[i, 0], plane_quat[i, 1] = 0.5 * s, -wy / s
            plane_quat[i, 2], plane_quat[i, 3] = wx / s, 0.0
        else:
            plane_quat[i, 0], plane_quat[i, 1], plane_quat[i, 2], plane_quat[i, 3] = 0, 1, 0, 0


@kernel(args(MAT, MAT, "int64[::1]", VEC, "int64[::1]", "float64", "float64"), inline=True)
def contact_top_m(
    site_xpos: np.ndarray, site_xmat: np.ndarray, sites: np.ndarray, sensordata: np.ndarray,
    touch_adr: np.ndarray, radius_m: float, half_side_m: float,
) -> float:  # fmt: skip
    """Height (world z) of the highest face corner of a sponge cell in contact (its touch
    sensor reads a force); NaN when no cell touches.

    Each cell's site (``sites``, rows of ``MjData.site_xpos`` and ``site_xmat``) sits at its
    contact sphere's centre, ``radius_m`` behind its square face of side ``2 half_side_m``: a
    corner of the face rises ``radius_m z_z + half_side_m (|x_z| + |y_z|)`` above the site, with
    x, y, z the cell's axes in the world (the z row of its rotation is ``xmat[6:9]``).
    """
    top_m = -math.inf
    for k in range(sites.size):
        if sensordata[touch_adr[k]] <= 0.0:
            continue
        site = sites[k]
        corner_m = (
            site_xpos[site, 2]
            + radius_m * site_xmat[site, 8]
            + half_side_m * (abs(site_xmat[site, 6]) + abs(site_xmat[site, 7]))
        )
        top_m = max(top_m, corner_m)
    return top_m if top_m > -math.inf else math.nan


@kernel(args(VEC, "int64[::1]"), inline=True)
def links_force_n(sensordata: np.ndarray, link_adr: np.ndarray) -> float:
    """Magnitude of the net force of the arm's links on the surface: the sum of the contact
    sensors' net forces (3 each, world frame) at ``link_adr`` in ``sensordata``."""
    fx = fy = fz = 0.0
    for adr in link_adr:
        fx += sensordata[adr]
        fy += sensordata[adr + 1]
        fz += sensordata[adr + 2]
    return math.sqrt(fx * fx + fy * fy + fz * fz)
