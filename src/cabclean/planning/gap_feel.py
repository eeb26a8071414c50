"""A gap or a drop felt as the pad reaches it, and crossed slowly (issues 32 and 30).

As the pad's leading cells pass over a gap, they lose their support: the normal force they
carried moves to the cells behind, and the centre of pressure moves behind the pad's centre
along its motion (by a cell pitch's share of the pad's length once the leading column carries
nothing). In seed 1's trial 36 of the soak (a 1.9 cm gap 3 cm deep at 0.24 m/s) it passes 3 mm
27 ms after the leading column's force begins to fall and 63 ms before those cells, sprung out
into the gap, jam on its far wall. They jam because the moment loops, nulling the moment, tilt
the pad nose down into the gap (6 deg); a slower pass (0.04 m/s) or a lower force alone still
jams. ``cop_behind_m`` is that offset from the filtered wrench about S (Eq. 8-11); beyond
``task.gap_feel_offset_m`` the touch map's cells from the pad's leading edge to
``MARK_AHEAD_M`` ahead of it, across its width, are marked as a felt gap (an infinite lag, as a
told panel gap's, ``TouchMap.mark_gaps``). The pad crosses a gap while a cell so marked lies
within ``REACH_MARGIN_M`` of its footprint (``gap_under_pad``): from its first feel, on a pass
back over it and on the passes beside, which reach it marked. As a crossing begins (``GapFeel``)
the pass brakes to ``task.edge_speed_m_s`` within ``task.gap_feel_brake_s`` (past the raster's
own bounds, which would take 0.4 s), the set point eases to ``task.gap_feel_force_share`` of
itself and the moment loops hold the pad's tilt (``control.hybrid.held_tilt_wrench``); the
edge pace (``planning.pace``) slows the passes beside from further still. A step up moves the
centre of pressure ahead, and a curve the moment loops follow moves it by their lag only
(``pace.felt_lag_s``).

A gap drops the leading cells whichever way the pad crosses it; a step only going down it. So
the ground felt rising ahead (the centre of pressure as far ahead of the centre, out of a
crossing) is kept where the leading edge met it, and a support lost within ``STEP_MATCH_M`` of
such a place along the motion and a pad width across it, met moving the other way, is that
step's edge going down, not a gap: nothing is marked. On the default front a top patch's first
pass climbs out of the windscreen recess over its side edge (4.0 mm ahead) and the pass below
drops back in (3.1 mm behind), which alone read as a gap.
"""

from __future__ import annotations

import math

import numpy as np

from cabclean.config import TaskConfig
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import mat_vec
from cabclean.planning.free_motion import smoothstep
from cabclean.planning.touch_map import TouchMap, cell_window

REACH_MARGIN_M = 0.01  # a marked cell this far beyond the pad's footprint is a gap crossed ...
MARK_AHEAD_M = 0.03  # ... whose marks reach this far ahead of the leading edge that felt it
MARK_STEP_M = 0.005  # between the points marked
STEP_MATCH_M = 0.04  # a support lost this near (along) where ground rose the other way: a step


@kernel(args(VEC, VEC, MAT, MAT, "float64"), inline=True)
def cop_behind_m(
    wrench_S: np.ndarray, uv_dot_m_s: np.ndarray, R_0P: np.ndarray, R_0S: np.ndarray,
    least_force_n: float,
) -> float:  # fmt: skip
    """How far behind the pad's centre, along its motion ``uv_dot_m_s`` on the plane of axes
    ``R_0P``, its centre of pressure lies: ``(-M_y, M_x) / F_z`` on the tool's face from the
    wrench about S; 0 with a normal force under ``least_force_n`` or the pad at rest."""
    if wrench_S[2] < least_force_n:
        return 0.0
    v_S = mat_vec(R_0S.T, mat_vec(R_0P[:, :2], uv_dot_m_s))
    speed_m_s = math.hypot(v_S[0], v_S[1])
    if speed_m_s < 1e-6:
        return 0.0
    ahead_m = (-wrench_S[4] * v_S[0] + wrench_S[3] * v_S[1]) / (wrench_S[2] * speed_m_s)
    return -ahead_m


@kernel(args(MAT, "float64", "float64", "float64", VEC, MAT, VEC, "float64"), inline=True)
def gap_under_pad(
    lag_s: np.ndarray, u0_m: float, v0_m: float, cell_m: float, map_origin_0: np.ndarray,
    R_0M: np.ndarray, p_0S: np.ndarray, reach_m: float,
) -> bool:  # fmt: skip
    """Whether a cell of the touch map marked as a gap (an infinite lag) has its centre within
    ``reach_m`` of S along either of the map's axes."""
    centre = mat_vec(R_0M.T, p_0S - map_origin_0)
    rows, cols = lag_s.shape
    row_0, row_1, col_0, col_1 = cell_window(centre, reach_m, u0_m, v0_m, cell_m, rows, cols)
    for row in range(row_0, row_1):
        if abs(v0_m + (row + 0.5) * cell_m - centre[1]) > reach_m:
            continue
        for col in range(col_0, col_1):
            if (
                math.isinf(lag_s[row, col])
                and abs(u0_m + (col + 0.5) * cell_m - centre[0]) <= reach_m
            ):
                return True
    return False


class GapFeel:
    """A sweep's feel for gaps: whether the pad is crossing one, and the set point's share
    meanwhile (``task.gap_feel``)."""

    def __init__(self, touch_map: TouchMap, task: TaskConfig, pad_width_m: float) -> None:
        self.touch_map = touch_map
        self.offset_m = task.gap_feel_offset_m
        self.least_force_n = task.contact_threshold_n
        self.slow_rate = min(task.edge_speed_m_s / task.speed_m_s, 1.0)
        self.brake_s = task.gap_feel_brake_s
        self.force_share = task.gap_feel_force_share
        self.release_s = 0.5 * task.force_ramp_s
        self.half_width_m = 0.5 * pad_width_m
        self.reach_m = self.half_width_m + REACH_MARGIN_M
        self.crossing = False  # whether a gap lies under the pad
        self.felt = 0  # gaps felt (crossings begun by the feel)
        self.R_held_0: np.ndarray | None = None  # the pad's orientation as the crossing began
        self._share = (0.0, 1.0, 1.0, 1.0)  # a smoothstep: start, from, to, duration
        self._risen: list[np.ndarray] = []  # the leading edge's (u, v) and way where ground rose

    def steady_at(self, t_s: float) -> bool:
        """Whether at ``t_s`` it neither crosses nor eases the set point: a compiled sweep's
        step needs only ``cop_behind_m`` and ``gap_under_pad`` (``sim.fast_sweep``)."""
        return not self.crossing and self.share(t_s) == 1.0

    def step(
        self, t_s: float, wrench_S: np.ndarray, uv_dot_m_s: np.ndarray, R_0P: np.ndarray,
        p_0S: np.ndarray, R_0S: np.ndarray,
    ) -> bool:  # fmt: skip
        """One sweep step, the reference moving at ``uv_dot_m_s`` on the plane of axes ``R_0P``:
        whether a crossing begins. Out of one, with the set point whole, a support lost ahead
        marks the gap, unless it is a step's edge felt rising the other way (ground rising
        ahead is kept for that); in one the held tilt keeps the centre of pressure off, and
        while the set point is eased or ramps back the moments settle (at half of 10 N, 0.02
        N m reads 4 mm): neither marks anything."""
        was_crossing = self.crossing
        if not was_crossing and self.share(t_s) == 1.0:
            behind_m = cop_behind_m(wrench_S, uv_dot_m_s, R_0P, R_0S, self.least_force_n)
            if abs(behind_m) > self.offset_m:
                lead_uv_m, along_uv = self._leading_edge(R_0P[:, :2] @ uv_dot_m_s, p_0S, R_0S)
                if behind_m < 0.0:  # the ground rises ahead: where, and which way
                    self._risen.append(np.concatenate([lead_uv_m, along_uv]))
                elif not self._step_down(lead_uv_m, along_uv):
                    self.felt += 1
                    self._mark(R_0P[:, :2] @ uv_dot_m_s, p_0S, R_0S)
        touch = self.touch_map
        self.crossing = gap_under_pad(
            touch.lag_s, touch.u0_m, touch.v0_m, touch.cell_m, touch.plane.origin_m,
            touch.plane.R_0P, p_0S, self.reach_m,
        )  # fmt: skip
        if self.crossing and not was_crossing:
            self.R_held_0 = R_0S.copy()
            self._share = (t_s, self.share(t_s), self.force_share, self.brake_s)
        elif was_crossing and not self.crossing:
            self._share = (t_s, self.share(t_s), 1.0, self.release_s)
        return self.crossing and not was_crossing

    def share(self, t_s: float) -> float:
        """The set point's share at ``t_s``."""
        t0_s, share_0, share_1, duration_s = self._share
        x = (t_s - t0_s) / duration_s
        if x >= 1.0:
            return share_1  # exactly: ``steady_at`` asks for a whole set point
        return share_0 + (share_1 - share_0) * smoothstep(x)

    def _leading_edge(
        self, v_0: np.ndarray, p_0S: np.ndarray, R_0S: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The pad's leading edge's centre on the touch map's plane, (u, v), and the unit way
        it moves there."""
        along_0 = _along_face(v_0, R_0S)
        plane = self.touch_map.plane
        lead_uv_m = plane.to_plane((p_0S + self.half_width_m * along_0)[None])[0, :2]
        along_uv = plane.R_0P[:, :2].T @ along_0
        return lead_uv_m, along_uv / np.linalg.norm(along_uv)

    def _step_down(self, lead_uv_m: np.ndarray, along_uv: np.ndarray) -> bool:
        """Whether ground was felt rising near the leading edge, moving the other way: within
        ``STEP_MATCH_M`` along the motion and a pad width across it."""
        if not self._risen:
            return False
        risen = np.array(self._risen)
        offset_m = risen[:, :2] - lead_uv_m
        along_m = offset_m @ along_uv
        across_m = offset_m[:, 0] * along_uv[1] - offset_m[:, 1] * along_uv[0]
        back = risen[:, 2:] @ along_uv < 0.0
        near = (np.abs(along_m) <= STEP_MATCH_M) & (np.abs(across_m) <= 2.0 * self.half_width_m)
        return bool(np.any(back & near))

    def _mark(self, v_0: np.ndarray, p_0S: np.ndarray, R_0S: np.ndarray) -> None:
        """Mark the touch map's cells from the pad's leading edge to ``MARK_AHEAD_M`` ahead of
        it, across its width, as a felt gap."""
        along_0 = _along_face(v_0, R_0S)
        across_0 = np.cross(R_0S[:, 2], along_0)
        across_m = np.linspace(
            -self.half_width_m, self.half_width_m, round(2.0 * self.half_width_m / MARK_STEP_M) + 1
        )
        ahead_m = np.linspace(0.0, MARK_AHEAD_M, round(MARK_AHEAD_M / MARK_STEP_M) + 1)
        lead_0 = p_0S + self.half_width_m * along_0
        offsets_0 = ahead_m[:, None, None] * along_0 + across_m[None, :, None] * across_0
        self.touch_map.mark_edge((lead_0 + offsets_0).reshape(-1, 3))


def _along_face(v_0: np.ndarray, R_0S: np.ndarray) -> np.ndarray:
    """The unit way along the pad's face of the world velocity ``v_0``."""
    normal_0 = R_0S[:, 2]
    along_0 = v_0 - np.dot(v_0, normal_0) * normal_0
    return along_0 / np.linalg.norm(along_0)
