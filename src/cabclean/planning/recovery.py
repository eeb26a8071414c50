"""Recovery from a stop in contact (issue 32): re-approach slower, else skip the stretch.

A safety stop in a contact phase (approach, contact, sweep) for a snag, a force limit, a joint
too fast, a lost contact or torques at their limits is recoverable: the pad met something it may
pass slower, or pass by. Every other stop (the sensor, a joint limit, the wash line, the region,
no contact, a driver's stop, an interrupt, the time budget, anything in a free move) ends the
job as before.

After the abort's retract the patch's raster goes on from a *place*: the point along its path
(metres from its start) where the pad centre stopped first. Up to ``task.recovery.tries`` times
the pad re-approaches half a pad width before the place, the approach slower and the force ramp
longer (``gentle_task``), and sweeps at ``RETRY_SPEED_FACTOR`` of its speed up to the place's
skip point: a pad width and ``task.recovery.skip_m`` past the place, where the stopped pad's
trailing edge lies ``skip_m`` beyond its leading edge. A stop before that point is the same place
again; once its tries are spent the pad lands again at the skip point, and the ``skip_m``
stretch of the pass between the two pads is reported skipped. A stop past it is a new place.
Every stop a recovery answers moves the pad on or spends a try, so a patch ends.
"""

from __future__ import annotations

import math
from itertools import pairwise
from typing import Literal, NamedTuple

import numpy as np

from cabclean.config import RecoveryConfig, TaskConfig
from cabclean.planning.raster import RasterPlan, timed_raster

RECOVERABLE = frozenset({
    "sideways force (a snag)", "force limit", "joint too fast", "contact lost",
    "torques saturated",
})  # fmt: skip  # names of ``stop_reasons.STOP_REASONS``
CONTACT_PHASES = ("approach", "contact", "sweep")  # where a stop may be recovered from
RETRY_SPEED_FACTOR = 0.5  # a retry sweeps the stretch it stopped on at this share of the speed
GENTLE_FACTOR = 2.0  # a recovery's approach is this much slower, its force ramp this much longer
SHORTEST_REST_M = 0.005  # a raster's rest shorter than this is nothing left to clean


class Stop(NamedTuple):
    """A stop as recovery sees it: its kind, its phase and where along the raster it came."""

    kind: str | None  # the name of its ``stop_reasons`` pattern
    phase: str  # ``cabclean.log.PHASES``'s name
    along_m: float  # the pad centre's reference on the patch's raster path, from its start


class Place(NamedTuple):
    """Where a patch's sweep stopped first, and the re-approaches made there since."""

    along_m: float
    tries: int


class Action(NamedTuple):
    """What the patch does after a recoverable stop: where its raster goes on from."""

    kind: Literal["retry", "skip"]
    resume_m: float  # along the raster's path
    slow_until_m: float  # a retry sweeps slower up to here (a skip: ``resume_m``)
    place: Place  # the place after this action


def recoverable(stop: Stop) -> bool:
    """Whether ``stop`` is one a patch may retract from and go on after."""
    return stop.kind in RECOVERABLE and stop.phase in CONTACT_PHASES


def next_action(
    stop: Stop, place: Place | None, recovery: RecoveryConfig, pad_width_m: float
) -> Action | None:
    """The patch's answer to ``stop``, its last place ``place`` (None: none yet): a retry while
    the place has tries left, else a skip past it; None when the job must end (the stop is not
    recoverable, or ``recovery.tries`` is 0)."""
    if recovery.tries == 0 or not recoverable(stop):
        return None
    if place is None or stop.along_m >= skip_point_m(place, recovery, pad_width_m):
        place = Place(stop.along_m, 0)  # a new place: the pad got past the last one
    skip_m = skip_point_m(place, recovery, pad_width_m)
    if place.tries < recovery.tries:
        back_m = max(place.along_m - 0.5 * pad_width_m, 0.0)
        return Action("retry", back_m, skip_m, place._replace(tries=place.tries + 1))
    return Action("skip", skip_m, skip_m, place)


def skip_point_m(place: Place, recovery: RecoveryConfig, pad_width_m: float) -> float:
    """Where a skip lands the pad centre: a pad width and ``skip_m`` past the place."""
    return place.along_m + pad_width_m + recovery.skip_m


def gentle_task(task: TaskConfig) -> TaskConfig:
    """The task a recovery's supervisor runs: its approach slower, its force ramp longer."""
    return task.model_copy(
        update={
            "approach_speed_m_s": task.approach_speed_m_s / GENTLE_FACTOR,
            "force_ramp_s": task.force_ramp_s * GENTLE_FACTOR,
        }
    )


class RasterPath:
    """A raster's polyline measured along its length, to cut it where a stop came."""

    def __init__(self, plan: RasterPlan) -> None:
        self.plan = plan
        lengths_m = np.linalg.norm(np.diff(plan.vertices_uv_m, axis=0), axis=1)
        self.start_m = np.concatenate([[0.0], np.cumsum(lengths_m)])  # of each vertex
        self.length_m = float(self.start_m[-1])

    def along_m(self, plan_t_s: float) -> float:
        """How far along the path the raster's reference is at its time ``plan_t_s``."""
        sample = self.plan.sample(plan_t_s)
        if sample.finished:
            return self.length_m
        i = int(np.searchsorted(self.plan.segment_start_s, max(plan_t_s, 0.0), "right")) - 1
        offset_m = float(np.hypot(*(sample.uv_m - self.plan.vertices_uv_m[i])))
        return float(self.start_m[i]) + offset_m

    def point_uv_m(self, along_m: float) -> tuple[np.ndarray, int]:
        """The path's point ``along_m`` from its start, and the segment it lies on."""
        along_m = min(max(along_m, 0.0), self.length_m)
        i = min(int(np.searchsorted(self.start_m, along_m, "right")) - 1, len(self.start_m) - 2)
        start, end = self.plan.vertices_uv_m[i], self.plan.vertices_uv_m[i + 1]
        fraction = (along_m - self.start_m[i]) / (self.start_m[i + 1] - self.start_m[i])
        return start + fraction * (end - start), i

    def rest(self, from_m: float, slow_until_m: float, task: TaskConfig) -> RasterPlan | None:
        """The raster from ``from_m`` along its path to its end, at ``RETRY_SPEED_FACTOR`` of
        ``task.speed_m_s`` up to ``slow_until_m`` and at the speed after; None if under
        ``SHORTEST_REST_M`` is left. Its segments keep their passes' numbers; the slow stretch
        ends at rest, as a segment does."""
        if self.length_m - from_m < SHORTEST_REST_M:
            return None
        cuts_m = [from_m] + [m for m in (slow_until_m,) if from_m < m < self.length_m]
        inner = [float(m) for m in self.start_m[1:] if m > cuts_m[-1] + 1e-9]
        along_m = np.array(cuts_m + inner)
        points = [self.point_uv_m(m) for m in along_m]
        vertices_uv_m = np.array([uv for uv, _ in points])
        middle_m = 0.5 * (along_m[:-1] + along_m[1:])
        segments = [self.point_uv_m(m)[1] for m in middle_m]
        keep = np.linalg.norm(np.diff(vertices_uv_m, axis=0), axis=1) > 1e-9
        speeds_m_s = np.where(
            middle_m < slow_until_m, RETRY_SPEED_FACTOR * task.speed_m_s, task.speed_m_s
        )
        vertices_uv_m = np.vstack([vertices_uv_m[:1], vertices_uv_m[1:][keep]])
        return timed_raster(
            vertices_uv_m, self.plan.segment_pass[segments][keep], speeds_m_s[keep],
            task.max_accel_m_s2, task.max_jerk_m_s3,
        )  # fmt: skip

    def pass_at(self, along_m: float) -> int:
        """The pass the path's point ``along_m`` belongs to (the raster's own numbering)."""
        return int(self.plan.segment_pass[self.point_uv_m(along_m)[1]])

    def stretch_outlines_uv_m(
        self, from_m: float, to_m: float, half_width_m: float
    ) -> list[np.ndarray]:
        """The strips a pad ``2 half_width_m`` wide sweeps with its centre on the path from
        ``from_m`` to ``to_m``, one rectangle (4, 2) per straight piece, not reaching past the
        pieces' ends."""
        cuts_m = [from_m] + [float(m) for m in self.start_m if from_m < m < to_m] + [to_m]
        outlines = []
        for a_m, b_m in pairwise(cuts_m):
            if b_m - a_m < 1e-9:
                continue
            a, _ = self.point_uv_m(a_m)
            b, _ = self.point_uv_m(b_m)
            along = (b - a) / math.hypot(*(b - a))
            across = half_width_m * np.array([-along[1], along[0]])
            outlines.append(np.array([a - across, b - across, b + across, a + across]))
        return outlines


def skipped_stretch_m(action: Action, pad_width_m: float) -> tuple[float, float]:
    """The stretch of path a skip leaves uncleaned: between the stopped pad's leading edge and
    the landing pad's trailing edge, along the path of their centres."""
    return action.place.along_m + 0.5 * pad_width_m, action.resume_m - 0.5 * pad_width_m
