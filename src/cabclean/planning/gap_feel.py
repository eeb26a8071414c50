"""A gap or a drop felt as the pad reaches it, and crossed slowly (issues 32 and 30).

As the pad's leading cells pass over a gap, they lose their support: the normal force they
carried moves to the cells behind, so the centre of pressure moves behind the pad's centre along
its motion, by up to a cell pitch's share of the pad's length (at a 1.9 cm gap at 0.24 m/s, a
centre of pressure 6 mm behind and the normal force sagging by a fifth, seed 1's trial 36 of the
soak). That shows within 20-30 ms of the leading edge reaching the gap, some 60 ms before those
cells, sprung out into the gap, meet its far wall. ``cop_behind_m`` is that offset from the
filtered wrench about S (moments on the pad face, Eq. 8-11); beyond ``task.gap_feel_offset_m``
``GapFeel`` slows the pass to ``task.edge_speed_m_s`` within ``task.gap_feel_brake_s`` (past
the raster's own bounds, which would take 0.4 s) and may ease the set point, until the pad has
travelled its length and ``CROSSING_MARGIN_M`` past the last such reading. The touch map's
cells under the leading edge are marked as felt edges, so that the passes beside slow there from
their start (``planning.pace``). A curved surface the moment loops follow moves the centre of
pressure by the loops' lag only (``pace.felt_lag_s``: at most 1.5 mm at the default front's
headlights at 0.1 m/s); a step up moves it ahead.
"""

from __future__ import annotations

import math

import numpy as np

from cabclean.config import TaskConfig
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.linalg import mat_vec
from cabclean.planning.touch_map import TouchMap

CROSSING_MARGIN_M = 0.02  # the crossing lasts the pad's length and this beyond the last felt loss
MARK_STEP_M = 0.005  # the felt edge is marked at points this far apart across the pad


@kernel(args(VEC, VEC, MAT, "float64"), inline=True)
def cop_behind_m(
    wrench_S: np.ndarray, v_0: np.ndarray, R_0S: np.ndarray, least_force_n: float
) -> float:
    """How far behind the pad's centre, along its motion ``v_0`` (world), its centre of pressure
    lies: ``(-M_y, M_x) / F_z`` on the tool's face from the wrench about S; 0 with a normal
    force under ``least_force_n`` or the pad at rest."""
    if wrench_S[2] < least_force_n:
        return 0.0
    v_S = mat_vec(R_0S.T, v_0)
    speed_m_s = math.hypot(v_S[0], v_S[1])
    if speed_m_s < 1e-6:
        return 0.0
    ahead_m = (-wrench_S[4] * v_S[0] + wrench_S[3] * v_S[1]) / (wrench_S[2] * speed_m_s)
    return -ahead_m


class GapFeel:
    """A sweep's feel for gaps ahead: whether the pad is crossing one, and the set point's share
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
        self.crossing_m = pad_width_m + CROSSING_MARGIN_M
        self.left_m = 0.0  # what is left of the crossing
        self.felt = 0  # crossings begun
        self.R_held_0: np.ndarray | None = None  # the pad's orientation as the crossing began
        self._share = (0.0, 1.0, 1.0, 1.0)  # a smoothstep: start, from, to, duration

    @property
    def crossing(self) -> bool:
        """Whether the pad is crossing a gap felt ahead."""
        return self.left_m > 0.0

    def step(
        self, t_s: float, dt_s: float, wrench_S: np.ndarray, v_0: np.ndarray, p_0S: np.ndarray,
        R_0S: np.ndarray,
    ) -> bool:  # fmt: skip
        """One sweep step, the reference moving at ``v_0``: whether a crossing begins."""
        if self.crossing:
            self.left_m = max(self.left_m - float(np.linalg.norm(v_0)) * dt_s, 0.0)
            if not self.crossing:
                self._share = (t_s, self.share(t_s), 1.0, self.release_s)
        if cop_behind_m(wrench_S, v_0, R_0S, self.least_force_n) <= self.offset_m:
            return False
        begins = not self.crossing
        self.left_m = self.crossing_m
        self._mark(v_0, p_0S, R_0S)
        if begins:
            self.felt += 1
            self.R_held_0 = R_0S.copy()
            self._share = (t_s, self.share(t_s), self.force_share, self.brake_s)
        return begins

    def share(self, t_s: float) -> float:
        """The set point's share at ``t_s``."""
        t0_s, share_0, share_1, duration_s = self._share
        x = min(max((t_s - t0_s) / duration_s, 0.0), 1.0)
        return share_0 + (share_1 - share_0) * x * x * (3.0 - 2.0 * x)

    def _mark(self, v_0: np.ndarray, p_0S: np.ndarray, R_0S: np.ndarray) -> None:
        """Mark the touch map's cells under the pad's leading edge as felt edges."""
        normal_0 = R_0S[:, 2]
        along_0 = v_0 - np.dot(v_0, normal_0) * normal_0
        along_0 = along_0 / np.linalg.norm(along_0)
        across_0 = np.cross(normal_0, along_0)
        steps = round(2.0 * self.half_width_m / MARK_STEP_M)
        offsets_m = np.linspace(-self.half_width_m, self.half_width_m, steps + 1)
        lead_0 = p_0S + self.half_width_m * along_0
        self.touch_map.mark_edge(lead_0 + offsets_m[:, None] * across_0)
