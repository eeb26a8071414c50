"""The sponge cells' contact as explicit penalty forces (``sim.cell_contact: penalty``; issue 34,
item 1): no MuJoCo contact, no constraint row, for the cells.

Each cell's sphere (radius r, centre c) meets the plane tangent to the heightfield at its
nearest point q with the way out n (``contact.nearest_in_H``, what ``sim.cell_contact:
tangent_plane`` puts its mocap plane through). Its penetration is d = r - n . (c - q), and at
the contact point p = c - (r - d / 2) n (MuJoCo's midpoint) moving at v (the cell body's
``cvel`` carried to p) the surface pushes with

    F_n = max(0, k d - c_d (n . v))          (a spring-damper; d's rate is -n . v)
    F_t = -mu F_n v_t / (|v_t| + v_s)        (Coulomb's mu F_n well above the slip speed v_s)

with v_t = v - (n . v) n and mu the pair's slide friction (``contact.mixed_pair_parameters``).
The force goes to the cell's body as ``xfrc_applied``, with its moment about the body's centre
of mass (``xipos``, where MuJoCo applies it), computed after ``mj_step1`` (the step's kinematics
and velocities) and before ``mj_step2``, which integrates it and whose force sensors (the F/T
sensor's among them) carry it. After ``mj_step2`` ``penalty_sensed`` writes each cell's F_n
into its touch sensor's slot of ``sensordata`` and takes the cells' forces off the tool's net
contact sensor (the tool's force on the surface), so that every reader of the touch sensors
(the soil's pressure, ``contact.contact_top_m``) and the ground truth read the penalty forces
as they read MuJoCo's contacts, with no reader changed.

The constants (``sim.penalty_*``) and why:

- k = 1615 N/m: pressed at rest with 20 N on a plate (the ramp's end), a reference cell
  carries 0.800 N and sinks 0.495 mm into its plane (MuJoCo's soft contact, ``solref`` 11 ms
  mixed): 1615 N/m, so the penalty pad sinks as deep. (Sliding at 0.1 m/s the same cell sinks
  0.452 mm, 1770 N/m: MuJoCo's normal force is solved together with its friction's.)
- c_d = 4 N s/m: the cell (m = 0.01 kg) on k and its 120 N/m spring (1735 N/m in all) has
  omega = 417 rad/s, omega dt = 0.42 at 1 ms and 0.83 at 2 ms, within semi-implicit Euler's
  bound of 2; c_d gives it a damping ratio of 0.48, and c_d dt / m = 0.4 and 0.8, below 1, so
  the explicit damping neither diverges (bound 2) nor flips the sign of the velocity each step.
- v_s = 0.04 m/s: the reference's friction is MuJoCo's soft one, whose force on a sliding
  cell grows with its speed: 0.20, 0.25 and 0.32 F_n at 0.05, 0.1 and 0.3 m/s (its cone's mu
  0.35; measured on the patch's sweep at those speeds), which mu |v_t| / (|v_t| + v_s) gives
  with v_s = 0.0375, 0.040 and 0.028 m/s. 0.04 m/s matches the sweep's 0.1 m/s, and the patch's
  figures with it (BENCHMARKS.md). As |v_t| falls to 0 it is a viscous mu F_n / v_s, 8.75 N s/m
  a newton of F_n (175 N s/m over the pad at 20 N), explicit: b dt / m_eff stays below 2 for
  whatever the pad drags sideways (the tool on the arm's wrist) of 0.09 kg or more at 1 ms,
  0.18 kg at 2 ms. A small v_s makes it Coulomb's friction, smoothed only near rest; then
  the pad drags 40 % harder at 0.1 m/s than the reference and damps less, and the figures part
  (BENCHMARKS.md).

Where it differs from the reference: the friction never sticks (a cell at rest on the surface
creeps under a sideways force, at about v_s F_t / (mu F_n)), though MuJoCo's soft friction is
no hard stick either; the force is linear in d where MuJoCo's impedance grows over the first
mm (``surfaces.CONTACT_SOLIMP``); and the force is explicit, of the step's start, where
MuJoCo's solver finds its contacts' forces together with the step's accelerations. Writing
the forces into the sensors' slots, rather than handing their readers an array, leaves every
reader (the Python path's and the compiled sweep's) as it is.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from cabclean.config import SimConfig
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.sim.contact import REACH_MARGIN_M, HeightfieldGrid, TangentPlaneArrays, nearest_in_H


class PenaltyArrays(NamedTuple):
    """What ``penalty_forces`` and ``penalty_sensed`` read and write for one ``MjData``, after
    the heightfield's (``contact.TangentPlaneArrays``' first eight, the same)."""

    bodies: np.ndarray  # (cells,) int64 the cells' bodies
    roots: np.ndarray  # (cells,) int64 their root bodies, where ``cvel`` is taken
    xipos_0: np.ndarray  # (bodies, 3) the data's
    subtree_com_0: np.ndarray  # (bodies, 3)
    cvel: np.ndarray  # (bodies, 6)
    law: np.ndarray  # (5,) radius_m, k N/m, c N s/m, mu, slip speed m/s
    xfrc_applied: np.ndarray  # (bodies, 6)
    force_0: np.ndarray  # (cells, 3) each cell's force from the surface, world frame
    normal_n: np.ndarray  # (cells,) its normal part F_n


class CellPenalty:
    """Presses each cell's sphere out of the heightfield by ``penalty_forces``; its touch
    sensor and the tool's contact sensor then read the forces (``penalty_sensed``)."""

    def __init__(
        self, model: mujoco.MjModel, cell_geoms: list[str], surface_geom: str, friction: float,
        sim: SimConfig, touch_adr: np.ndarray, contact_force_adr: int,
    ) -> None:  # fmt: skip
        """``friction``: the slide friction of a cell's sphere and the surface
        (``mixed_pair_parameters``); ``touch_adr``, ``contact_force_adr``: the sensors'
        addresses in ``sensordata`` (``scene.Cell``)."""
        geom = mujoco.mjtObj.mjOBJ_GEOM
        self._spheres = np.array(
            [mujoco.mj_name2id(model, geom, name) for name in cell_geoms], dtype=np.int64
        )
        self._bodies = np.ascontiguousarray(model.geom_bodyid[self._spheres], dtype=np.int64)
        self._roots = np.ascontiguousarray(model.body_rootid[self._bodies], dtype=np.int64)
        self.grid = HeightfieldGrid.from_model(model, surface_geom)
        radius_m = float(model.geom_size[self._spheres, 0].max())
        self.reach_m = radius_m + REACH_MARGIN_M
        self._law = np.array([
            radius_m, sim.penalty_stiffness_n_m, sim.penalty_damping_ns_m, friction,
            sim.penalty_slip_speed_m_s,
        ])  # fmt: skip
        self._touch_adr = np.ascontiguousarray(touch_adr, dtype=np.int64)
        self._contact_force_adr = int(contact_force_adr)
        self._force_0 = np.zeros((len(cell_geoms), 3))
        self._normal_n = np.zeros(len(cell_geoms))

    @property
    def spheres(self) -> np.ndarray:
        return self._spheres

    @property
    def normal_n(self) -> np.ndarray:
        """Each cell's normal force of the last ``press`` (N)."""
        return self._normal_n

    def arrays(self, data: mujoco.MjData) -> PenaltyArrays:
        """The kernels' arrays in ``data``, for a kernel that calls them itself
        (``sim.fast_sweep``)."""
        return PenaltyArrays(
            self._bodies, self._roots, data.xipos, data.subtree_com, data.cvel, self._law,
            data.xfrc_applied, self._force_0, self._normal_n,
        )  # fmt: skip

    def surface_arrays(self, data: mujoco.MjData) -> TangentPlaneArrays:
        """The spheres and the heightfield as ``tangent_planes`` reads them, with no planes to
        place (``sim.fast_sweep`` runs either contact on them)."""
        grid = self.grid
        return TangentPlaneArrays(
            data.geom_xpos, self._spheres, grid.p_0H, grid.R_0H, grid.heights_m, grid.dx_m,
            grid.dy_m, self.reach_m, np.zeros((0, 3)), np.zeros((0, 4)),
        )  # fmt: skip

    def press(self, data: mujoco.MjData) -> None:
        """The surface's forces on the cells into ``xfrc_applied`` (after ``mj_step1``)."""
        grid = self.grid
        penalty_forces(
            data.geom_xpos, self._spheres, grid.p_0H, grid.R_0H, grid.heights_m, grid.dx_m,
            grid.dy_m, self.reach_m, *self.arrays(data),
        )  # fmt: skip

    def sense(self, data: mujoco.MjData) -> None:
        """The touch and contact sensors' slots of ``press``'s forces (after ``mj_step2``)."""
        penalty_sensed(
            data.sensordata, self._touch_adr, self._contact_force_adr, self._force_0,
            self._normal_n,
        )  # fmt: skip


def no_penalty(data: mujoco.MjData) -> PenaltyArrays:
    """``PenaltyArrays`` of no cell, for ``sim.fast_sweep`` on the cells' planes."""
    empty = np.zeros(0, dtype=np.int64)
    return PenaltyArrays(
        empty, empty, data.xipos, data.subtree_com, data.cvel, np.zeros(5), data.xfrc_applied,
        np.zeros((0, 3)), np.zeros(0),
    )  # fmt: skip


@kernel(
    args(
        MAT, "int64[::1]", VEC, MAT, MAT, "float64", "float64", "float64", "int64[::1]",
        "int64[::1]", MAT, MAT, MAT, VEC, MAT, MAT, VEC,
    )
)  # fmt: skip
def penalty_forces(
    geom_xpos_0: np.ndarray, spheres: np.ndarray, p_0H: np.ndarray, R_0H: np.ndarray,
    heights_m: np.ndarray, dx_m: float, dy_m: float, reach_m: float, bodies: np.ndarray,
    roots: np.ndarray, xipos_0: np.ndarray, subtree_com_0: np.ndarray, cvel: np.ndarray,
    law: np.ndarray, xfrc_applied: np.ndarray, force_0: np.ndarray, normal_n: np.ndarray,
) -> None:  # fmt: skip
    """Each cell's F_n and F_t of the module's law into ``force_0``, ``normal_n`` and its
    body's row of ``xfrc_applied`` (force, then its moment about the body's ``xipos``)."""
    radius_m, k_n_m, c_ns_m, mu, slip_m_s = law[0], law[1], law[2], law[3], law[4]
    for i in range(spheres.shape[0]):
        body = bodies[i]
        for j in range(6):
            xfrc_applied[body, j] = 0.0
        force_0[i, 0] = force_0[i, 1] = force_0[i, 2] = 0.0
        normal_n[i] = 0.0
        centre = geom_xpos_0[spheres[i]]
        qx, qy, qz, nx, ny, nz = nearest_in_H(centre, p_0H, R_0H, heights_m, dx_m, dy_m, reach_m)
        # the way out and the nearest point in the world
        n0 = R_0H[0, 0] * nx + R_0H[0, 1] * ny + R_0H[0, 2] * nz
        n1 = R_0H[1, 0] * nx + R_0H[1, 1] * ny + R_0H[1, 2] * nz
        n2 = R_0H[2, 0] * nx + R_0H[2, 1] * ny + R_0H[2, 2] * nz
        q0 = p_0H[0] + R_0H[0, 0] * qx + R_0H[0, 1] * qy + R_0H[0, 2] * qz
        q1 = p_0H[1] + R_0H[1, 0] * qx + R_0H[1, 1] * qy + R_0H[1, 2] * qz
        q2 = p_0H[2] + R_0H[2, 0] * qx + R_0H[2, 1] * qy + R_0H[2, 2] * qz
        depth_m = radius_m - (n0 * (centre[0] - q0) + n1 * (centre[1] - q1) + n2 * (centre[2] - q2))
        if depth_m <= 0.0:
            continue
        inward_m = radius_m - 0.5 * depth_m  # the contact point p, from the centre
        p0, p1, p2 = centre[0] - inward_m * n0, centre[1] - inward_m * n1, centre[2] - inward_m * n2
        root = roots[i]
        rx, ry, rz = (
            p0 - subtree_com_0[root, 0],
            p1 - subtree_com_0[root, 1],
            p2 - subtree_com_0[root, 2],
        )
        wx, wy, wz = cvel[body, 0], cvel[body, 1], cvel[body, 2]
        vx = cvel[body, 3] + wy * rz - wz * ry
        vy = cvel[body, 4] + wz * rx - wx * rz
        vz = cvel[body, 5] + wx * ry - wy * rx
        v_n = vx * n0 + vy * n1 + vz * n2
        f_n = k_n_m * depth_m - c_ns_m * v_n
        if f_n <= 0.0:
            continue
        tx, ty, tz = vx - v_n * n0, vy - v_n * n1, vz - v_n * n2
        drag = mu * f_n / (math.sqrt(tx * tx + ty * ty + tz * tz) + slip_m_s)
        fx, fy, fz = f_n * n0 - drag * tx, f_n * n1 - drag * ty, f_n * n2 - drag * tz
        force_0[i, 0], force_0[i, 1], force_0[i, 2] = fx, fy, fz
        normal_n[i] = f_n
        ax, ay, az = p0 - xipos_0[body, 0], p1 - xipos_0[body, 1], p2 - xipos_0[body, 2]
        xfrc_applied[body, 0], xfrc_applied[body, 1], xfrc_applied[body, 2] = fx, fy, fz
        xfrc_applied[body, 3] = ay * fz - az * fy
        xfrc_applied[body, 4] = az * fx - ax * fz
        xfrc_applied[body, 5] = ax * fy - ay * fx


@kernel(args(VEC, "int64[::1]", "int64", MAT, VEC), inline=True)
def penalty_sensed(
    sensordata: np.ndarray, touch_adr: np.ndarray, contact_force_adr: int,
    force_0: np.ndarray, normal_n: np.ndarray,
) -> None:  # fmt: skip
    """Each cell's touch sensor reads its F_n (a touch sensor's sum of the normal forces of the
    contacts in its site); the tool's net contact sensor (its force on the surface, world
    frame, MuJoCo's contacts of the rest of the tool in it) less the cells' forces."""
    for k in range(touch_adr.size):
        sensordata[touch_adr[k]] = normal_n[k]
        for j in range(3):
            sensordata[contact_force_adr + j] -= force_0[k, j]
