"""A reconfiguration move's reference in joint space: minimum-jerk legs through its postures.

The planner (``arm.branches``) gives the postures, from the one parked on the branch left to the
new branch's in front of the next patch, each leg straight in joint space and checked against
the vehicle's coarse shape. The arm comes to rest at each posture, so the reference follows the
checked legs exactly, whatever the timing.
"""

from __future__ import annotations

import numpy as np

from cabclean.planning.free_motion import minimum_jerk, move_duration_s

JOINT_MOVE_RATE_RAD_S = 0.8  # a leg's peak rate on its largest joint change


class JointMove:
    """Minimum-jerk legs from ``start_q_rad`` (where the arm is) through ``path_q_rad[1:]``."""

    def __init__(self, path_q_rad: np.ndarray, start_q_rad: np.ndarray, t0_s: float) -> None:
        self.postures_q_rad = np.vstack([start_q_rad, np.asarray(path_q_rad)[1:]])
        largest_rad = np.max(np.abs(np.diff(self.postures_q_rad, axis=0)), axis=1)
        durations_s = [move_duration_s(float(d), JOINT_MOVE_RATE_RAD_S) for d in largest_rad]
        self.ends_s = t0_s + np.cumsum(durations_s)
        self.durations_s = np.array(durations_s)

    @property
    def duration_s(self) -> float:
        return float(np.sum(self.durations_s))

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """The reference's posture, rates and accelerations at ``t_s``, and whether it ended."""
        leg = min(int(np.searchsorted(self.ends_s, t_s, side="right")), len(self.ends_s) - 1)
        duration_s = float(self.durations_s[leg])
        x = (t_s - (self.ends_s[leg] - duration_s)) / duration_s
        s, s_dot, s_ddot = minimum_jerk(x)
        start, delta = self.postures_q_rad[leg], np.diff(self.postures_q_rad, axis=0)[leg]
        done = t_s >= self.ends_s[-1]
        return start + s * delta, s_dot / duration_s * delta, s_ddot / duration_s**2 * delta, done
