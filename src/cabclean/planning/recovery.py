"""Recovery from a stop in contact (issue 32): re-approach slower, else skip the stretch.

A safety stop in a contact phase (approach, contact, sweep) for a snag, a force limit, a joint
too fast, a lost contact, torques at their limits or the F/T sensor parting from the joint
torques' force (``safety.force_disagreement_factor``: the re-approach zeroes the sensor in free
air) is recoverable: the pad met something it may pass slower, or pass by. Every other stop
(the sensor, a joint limit, the wash line, the region, no contact, a driver's stop, an
interrupt, the time budget, anything in a free move) ends the job as before.

After the abort's retract the patch's raster goes on from a *place*: the point along its path
(metres from its start) where the pad centre stopped first. Its skip point lies a pad width and
``task.recovery.skip_m`` past it: a pad centred there has its trailing edge ``skip_m`` beyond
the stopped pad's leading edge. Up to ``task.recovery.tries`` times the pad tries the place
again, each approach slower and its force ramp longer (``gentle_task``), sweeping at
``RETRY_SPEED_FACTOR`` of the speed: the first try (and the third on) from half a pad width
before the place up to the skip point; the second from the other side, from the skip point back
to the place, then lifting off to go on from the skip point. A stop before the skip point (or
on the way back) is the same place again. Once its tries are spent the pad lands again at the
skip point, and the stretch between the centres of the pads that stopped on either side is
reported skipped: the pad never travelled it, though the pads at its ends wiped half a pad into
it (``skip_m`` is left between them when no try from the other side got nearer). A stop past
the skip point is a new place. A stop for the sensor parting from the joint torques' force goes
on from where it stopped, re-tared (``re-tare``), its place's tries kept. Every stop a recovery
answers moves the pad on or spends a try, so a patch ends.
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
    "torques saturated", "force sensor disagrees",
})  # fmt: skip  # names of ``stop_reasons.STOP_REASONS``
CONTACT_PHASES = ("approach", "contact", "sweep")  # where a stop may be recovered from
SENSOR_PARTED = "force sensor disagrees"  # the sensor's stop: nothing at the place to get past
RETRY_SPEED_FACTOR = 0.5  # a retry sweeps the stretch it stopped on at this share of the speed
GENTLE_FACTOR = 2.0  # a recovery's approach is this much slower, its force ramp this much longer
SHORTEST_REST_M = 0.005  # a raster's rest shorter than this is nothing left to clean


class Stop(NamedTuple):
    """A stop as recovery sees it: its kind, its phase and where along the raster it came."""

    kind: str | None  # the name of its ``stop_reasons`` pattern
    phase: str  # ``cabclean.log.PHASES``'s name
    along_m: float  # the pad centre's reference on the patch's raster path, from its start
    from_far_side: bool = False  # on a try from the other side, back towards its place


class Place(NamedTuple):
    """Where a patch's sweep stopped first, the tries made there since, and how near it a try
    from the other side got (the skip point until one did)."""

    along_m: float
    tries: int
    far_m: float


class Action(NamedTuple):
    """What the patch does after a recoverable stop: where its raster goes on from."""

    kind: Literal["retry", "other side", "skip", "re-tare"]
    resume_m: float  # along the raster's path
    slow_until_m: float  # a retry sweeps slower up to here (else: ``resume_m``)
    place: Place  # the place after this action
    back_to_m: float | None = None  # from the other side: back from ``resume_m`` to here first


def recoverable(stop: Stop) -> bool:
    """Whether ``stop`` is one a patch may retract from and go on after."""
    return stop.kind in RECOVERABLE and stop.phase in CONTACT_PHASES


def next_action(
    stop: Stop, place: Place | None, recovery: RecoveryConfig, pad_width_m: float
) -> Action | None:
    """The patch's answer to ``stop``, its last place ``place`` (None: none yet): a retry while
    the place has tries left, else a skip past it; None when the job must end (the stop is not
    recoverable, or ``recovery.tries`` is 0). A stop of the sensor parted from the joint
    torques' force (``SENSOR_PARTED``) spends no try: the patch goes on from where it stopped
    (``re-tare``: its approach zeroes the sensor), and the sweep moves on before that check can
    fire again (``control.torque_force.SETTLE_S``)."""
    if recovery.tries == 0 or not recoverable(stop):
        return None
    if stop.kind == SENSOR_PARTED:
        kept = place or Place(
            stop.along_m, 0, stop.along_m + skip_distance_m(recovery, pad_width_m)
        )
        return Action("re-tare", stop.along_m, stop.along_m, kept)
    if stop.from_far_side and place is not None:
        place = place._replace(far_m=min(place.far_m, stop.along_m))
    elif place is None or stop.along_m >= place.along_m + skip_distance_m(recovery, pad_width_m):
        far_m = stop.along_m + skip_distance_m(recovery, pad_width_m)
        place = Place(stop.along_m, 0, far_m)  # a new place: the pad got past the last one
    skip_m = place.along_m + skip_distance_m(recovery, pad_width_m)
    if place.tries >= recovery.tries:
        return Action("skip", skip_m, skip_m, place)
    tried = place._replace(tries=place.tries + 1)
    if place.tries == 1:
        return Action("other side", skip_m, skip_m, tried, back_to_m=place.along_m)
    back_m = max(place.along_m - 0.5 * pad_width_m, 0.0)
    return Action("retry", back_m, skip_m, tried)


def skip_distance_m(recovery: RecoveryConfig, pad_width_m: float) -> float:
    """How far past a place its skip point lies: a pad width and ``skip_m``."""
    return pad_width_m + recovery.skip_m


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
        plan = self.plan
        i = int(np.searchsorted(plan.segment_start_s, max(plan_t_s, 0.0), "right")) - 1
        start = plan.vertices_uv_m[i]
        offset_uv_m = sample.uv_m - start
        if i > 0 and plan_t_s < plan.segment_start_s[i - 1] + plan.segment_duration_s[i - 1]:
            # a blended corner: the reference is the last segment's way still to go short of
            # the corner, plus this one's way since it began; the path's length counts both
            before, after = start - plan.vertices_uv_m[i - 1], plan.vertices_uv_m[i + 1] - start
            directions = np.column_stack([-before / np.linalg.norm(before),
                                          after / np.linalg.norm(after)])  # fmt: skip
            to_go_m, since_m = np.linalg.lstsq(directions, offset_uv_m, rcond=None)[0]
            return float(self.start_m[i]) - float(to_go_m) + float(since_m)
        return float(self.start_m[i]) + float(np.hypot(*offset_uv_m))

    def point_uv_m(self, along_m: float) -> tuple[np.ndarray, int]:
        """The path's point ``along_m`` from its start (past its end: on from its last
        segment), and the segment it lies on."""
        along_m = max(along_m, 0.0)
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
        middle_m = 0.5 * (along_m[:-1] + along_m[1:])
        slow = middle_m < slow_until_m
        return self._travelled(along_m, np.where(slow, RETRY_SPEED_FACTOR, 1.0), task)

    def back(self, from_m: float, to_m: float, task: TaskConfig) -> RasterPlan | None:
        """The path from ``from_m`` back to ``to_m`` (before it), its passes' numbers kept, at
        ``RETRY_SPEED_FACTOR`` of ``task.speed_m_s``; None if under ``SHORTEST_REST_M``."""
        from_m = min(from_m, self.length_m)
        if from_m - to_m < SHORTEST_REST_M:
            return None
        inner = [float(m) for m in self.start_m[::-1] if to_m + 1e-9 < m < from_m - 1e-9]
        along_m = np.array([from_m, *inner, to_m])
        return self._travelled(along_m, np.full(len(along_m) - 1, RETRY_SPEED_FACTOR), task)

    def _travelled(
        self, along_m: np.ndarray, speed_factors: np.ndarray, task: TaskConfig
    ) -> RasterPlan:
        """The raster through the path's points ``along_m``, in their order, each leg at its
        share ``speed_factors`` of ``task.speed_m_s``; legs of no length are dropped."""
        vertices_uv_m = np.array([self.point_uv_m(m)[0] for m in along_m])
        segments = [self.point_uv_m(m)[1] for m in 0.5 * (along_m[:-1] + along_m[1:])]
        keep = np.linalg.norm(np.diff(vertices_uv_m, axis=0), axis=1) > 1e-9
        vertices_uv_m = np.vstack([vertices_uv_m[:1], vertices_uv_m[1:][keep]])
        return timed_raster(
            vertices_uv_m, self.plan.segment_pass[segments][keep],
            (speed_factors * task.speed_m_s)[keep], task.max_accel_m_s2, task.max_jerk_m_s3,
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


def skipped_stretch_m(place: Place) -> tuple[float, float]:
    """The stretch of path a skip past ``place`` leaves untravelled: between the centres of
    the pads that stopped on either side of it (the far one: the landing pad, if no try from
    the other side got nearer). The pads at its ends wipe half a pad into it."""
    return place.along_m, place.far_m
