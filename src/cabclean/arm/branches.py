"""The IK branch each patch is cleaned on, chosen by the links' clearance from the vehicle.

A six-joint arm under operational-space control keeps the branch of its start pose: every move
of the tool is continuous, and so are the joints. Near a deep cab no one branch may keep every
link off the vehicle (the elbow of one meets the upper rows, the other's the lower rows), so
the planner walks the job patch by patch on the branch carried from the patch before
(``arm.reach.reach_patch`` seeded from the posture parked after it) and, where that walk comes
within the clearance asked of the prior's coarse shape (``arm.clearance``) or out of reach,
looks for a start pose on another branch whose walk keeps it. The arm gets there by a
reconfiguration move: parked at the job's transfer depth, a joint-space move from its posture
to the new branch's posture in front of the patch's approach start, checked link by link (the
tool's parts with them) against the coarse shape at samples along its whole path.
"""

from __future__ import annotations

import heapq
import itertools
import math
from typing import Any, NamedTuple

import mujoco
import numpy as np

from cabclean.arm.clearance import (
    LinkClearance,
    geom_spheres,
    link_geoms,
    sphere_clearance_m,
    walk_clearance,
)
from cabclean.arm.mjcf import ARM_PREFIX
from cabclean.arm.placement import (
    BRANCH_JUMP_RAD,
    Placement,
    PlacementError,
    ToolPose,
    halton,
    solve_ik,
    start_seeds_rad,
)
from cabclean.arm.reach import (
    ArmOnBase,
    PatchReach,
    arm_on_base,
    home_q,
    reach_patch,
    reach_problem,
)
from cabclean.config import TrialConfig
from cabclean.planning.stations import Patch, StationPlan, at_depth
from cabclean.planning.supervisor import facing_orientation
from cabclean.prior import CoarseShape

ROADMAP_POSTURES = 300  # clear postures a reconfiguration's roadmap is spread over, at most
ROADMAP_NEIGHBOURS = 10  # each joined to this many nearest
ROADMAP_WIDEN_RAD = 1.0  # beyond the box the move's two ends span, every joint
PATH_STEP_RAD = 0.02  # a reconfiguration path is checked at samples this far apart (largest joint)
LINE_SAMPLES = 8  # the line from the transfer depth to the start pose, checked at these
SAME_START_RAD = 1e-3  # start poses closer than this (every joint) are one


class BranchSwitch(NamedTuple):
    """A reconfiguration move before a patch: from the parked posture to the new branch's."""

    patch: int  # the patch it comes before, index in plan order
    station: int
    row: int
    path_q_rad: np.ndarray  # (k, n) its postures: parked at the transfer depth on the branch
    # left, any between, and at the transfer depth in front of the patch's approach start
    path_clearance_m: float  # the least clearance of any link or tool part along the move

    @property
    def to_q_rad(self) -> np.ndarray:
        return self.path_q_rad[-1]


class BranchPlan(NamedTuple):
    """The job's start pose, its reconfiguration moves, and each patch's least link clearance
    along the branch it is cleaned on."""

    start_q_rad: np.ndarray  # (n,) the first patch's start pose
    switches: tuple[BranchSwitch, ...]
    links: tuple[LinkClearance, ...]  # one per patch, in plan order
    reaches: tuple[PatchReach, ...]  # each patch's walk on its branch, in plan order


def plan_branches(
    config: TrialConfig, plan: StationPlan, front: CoarseShape, within_m: float
) -> BranchPlan:
    """Each patch's branch: the one carried from the patch before while its walk reaches the
    raster with every joint's margin and keeps every link ``within_m`` off the coarse shape,
    else the start pose whose walk, way in and reconfiguration move keep that clearance with
    the smallest move (its largest joint change); the carried one when none does (the plan's
    warnings then name the patch)."""
    switches: list[BranchSwitch] = []
    links: list[LinkClearance] = []
    reaches: list[PatchReach] = []
    parked_q: np.ndarray | None = None  # the posture at the transfer depth after the last patch
    for station_index, station in enumerate(plan.stations):
        arm = arm_on_base(config, station.base_m)
        seeds = start_seeds_rad(arm.model, arm.arm, home_q(arm.model, arm.arm, config))
        way = _Way(config, arm, front, plan, station_index, within_m)
        for patch in station.patches:
            reach, link = way.walk(patch, seeds if parked_q is None else parked_q[None, :])
            found = None if way.clears(reach, link) else way.switch(patch, parked_q, seeds)
            if found is not None:
                reach, link, path_q, path_m = found
                if parked_q is not None:
                    switches.append(
                        BranchSwitch(len(reaches), station_index, patch.row, path_q, path_m)
                    )
            reaches.append(reach)
            links.append(link)
            parked_q = way.parked_posture(patch, reach.placement)
    start_q = reaches[0].placement.start.q_rad
    return BranchPlan(start_q, tuple(switches), tuple(links), tuple(reaches))


class _Way:
    """The walks and moves of one station's patches, on its arm."""

    def __init__(
        self, config: TrialConfig, arm: ArmOnBase, front: CoarseShape, plan: StationPlan,
        station: int, within_m: float,
    ) -> None:  # fmt: skip
        self.config, self.arm, self.front, self.plan = config, arm, front, plan
        self.station, self.within_m = station, within_m
        self.links = link_geoms(arm.model)  # the tool's parts touch the vehicle in a walk
        self.parts = np.arange(arm.model.ngeom)  # in a free move nothing may

    def walk(self, patch: Patch, seeds_rad: np.ndarray) -> tuple[PatchReach, LinkClearance]:
        """The best walk of ``patch`` from ``seeds_rad`` and its least link clearance."""
        placement = reach_patch(self.config, self.arm, patch, seeds_rad)
        reach = PatchReach(self.station, patch.row, patch.column, placement)
        return reach, walk_clearance(self.arm, self.front, reach, self.links)

    def clears(self, reach: PatchReach, link: LinkClearance) -> bool:
        return reach_problem(reach) is None and link.clearance_m >= self.within_m

    def switch(
        self, patch: Patch, parked_q: np.ndarray | None, seeds_rad: np.ndarray
    ) -> tuple[PatchReach, LinkClearance, np.ndarray, float] | None:
        """The start pose (from each of ``seeds_rad``, and its own walk) whose walk, way in
        and move from ``parked_q`` keep the clearance, with the smallest move (the first found,
        for the job's first patch); None if none does."""
        best: tuple[float, tuple[PatchReach, LinkClearance, np.ndarray, float]] | None = None
        starts: list[np.ndarray] = []
        for seed in seeds_rad:
            try:
                reach, link = self.walk(patch, self._near(seed, parked_q)[None, :])
            except PlacementError:
                continue
            start_q = reach.placement.start.q_rad
            if any(float(np.max(np.abs(start_q - q))) < SAME_START_RAD for q in starts):
                continue
            starts.append(start_q)
            to_q = self.way_in_posture(patch, reach.placement) if self.clears(reach, link) else None
            if to_q is None:
                continue
            if parked_q is None:
                return reach, link, to_q[None, :], math.inf
            move_rad = float(np.max(np.abs(to_q - parked_q)))
            if best is not None and move_rad >= best[0]:
                continue
            path = joint_path(self.arm, self.front, parked_q, to_q, self.within_m)
            if path is not None:
                best = (move_rad, (reach, link, *path))
        return None if best is None else best[1]

    def _near(self, q_rad: np.ndarray, to_q_rad: np.ndarray | None) -> np.ndarray:
        """``q_rad`` with each joint turned by whole turns as near ``to_q_rad`` as its range
        allows (the same posture, a shorter move)."""
        if to_q_rad is None:
            return q_rad
        turned = q_rad + 2 * math.pi * np.round((to_q_rad - q_rad) / (2 * math.pi))
        range_rad = self.arm.arm.joint_range_rad
        inside = (turned > range_rad[:, 0]) & (turned < range_rad[:, 1])
        return np.where(inside, turned, q_rad)

    def _posture(self, patch: Patch, p_0: np.ndarray, seed_q_rad: np.ndarray) -> np.ndarray | None:
        """The posture putting S at ``p_0`` facing ``patch``'s plane on ``seed_q_rad``'s
        branch (no joint more than ``BRANCH_JUMP_RAD`` from it), or None."""
        pose = ToolPose(
            self.arm.tool.p_NS(self.config.task.force_n), facing_orientation(patch.plane)
        )
        result = solve_ik(self.arm.model, self.arm.arm, p_0, pose, seed_q_rad)
        jump_rad = float(np.max(np.abs(result.q_rad - seed_q_rad)))
        return result.q_rad if result.converged and jump_rad <= BRANCH_JUMP_RAD else None

    def parked_posture(self, patch: Patch, placement: Placement) -> np.ndarray:
        """The posture parked after ``patch`` on its walk's branch (its last posture if the IK
        does not converge there)."""
        walked = placement.reach.q_rad
        last_q = walked[-1] if len(walked) else placement.start.q_rad
        parked = self._posture(
            patch, parked_point_0(self.config, self.plan, self.front, patch), last_q
        )
        return last_q if parked is None else parked

    def way_in_posture(self, patch: Patch, placement: Placement) -> np.ndarray | None:
        """The posture at ``patch``'s transfer point on ``placement``'s branch, if the line
        from its start pose out to there stays on that branch and keeps every link the
        clearance off the coarse shape; else None."""
        start_0 = tool_point_0(self.arm, self.config, placement.start.q_rad)
        far_0 = transfer_point_0(self.config, self.plan, self.front, patch)
        q_rad = placement.start.q_rad
        for s in np.linspace(0.0, 1.0, LINE_SAMPLES)[1:]:
            q = self._posture(patch, start_0 + s * (far_0 - start_0), q_rad)
            if (
                q is None
                or posture_clearance_m(self.arm, self.front, q, self.links) < self.within_m
            ):
                return None
            q_rad = q
        return q_rad


def transfer_point_0(
    config: TrialConfig, plan: StationPlan, front: CoarseShape, patch: Patch
) -> np.ndarray:
    """Where the tool waits before ``patch``: in front of its approach start, at the job's
    transfer depth along the cab's normal (the stack's ``_Transfer``)."""
    u_m, v_m = (float(x) for x in patch.raster.vertices_uv_m[0])
    start_0 = patch.plane.to_world(u_m, v_m, patch.start_depth_m - config.task.standoff_m)
    return at_depth(front.plane, start_0, plan.transfer_depth_m)


def parked_point_0(
    config: TrialConfig, plan: StationPlan, front: CoarseShape, patch: Patch
) -> np.ndarray:
    """Where the tool parks after ``patch``: its raster's end lifted off by ``task.retract_m``
    (from the plane, where contact is expected), then back to the transfer depth."""
    u_m, v_m = (float(x) for x in patch.raster.vertices_uv_m[-1])
    lifted_0 = patch.plane.to_world(u_m, v_m, -config.task.retract_m)
    return at_depth(front.plane, lifted_0, plan.transfer_depth_m)


def tool_point_0(arm: ArmOnBase, config: TrialConfig, q_rad: np.ndarray) -> np.ndarray:
    """S's world position at ``q_rad``."""
    data = mujoco.MjData(arm.model)
    data.qpos[arm.arm.qpos_adr] = q_rad
    mujoco.mj_kinematics(arm.model, data)
    site = arm.arm.flange_site
    R_0N = data.site_xmat[site].reshape(3, 3)
    return data.site_xpos[site] + R_0N @ arm.tool.p_NS(config.task.force_n)


def posture_clearance_m(
    arm: ArmOnBase, front: CoarseShape, q_rad: np.ndarray, geoms: np.ndarray
) -> float:
    """The least clearance of ``geoms`` from the coarse shape in posture ``q_rad``."""
    data = mujoco.MjData(arm.model)
    data.qpos[arm.arm.qpos_adr] = q_rad
    mujoco.mj_kinematics(arm.model, data)
    centres, radii, _ = geom_spheres(arm.model, data, geoms)
    return float(np.min(sphere_clearance_m(front, centres, radii)))


def path_clearance_m(
    arm: ArmOnBase, front: CoarseShape, from_q_rad: np.ndarray, to_q_rad: np.ndarray,
    geoms: np.ndarray,
) -> float:  # fmt: skip
    """The least clearance of ``geoms`` along the straight joint-space path from ``from_q_rad``
    to ``to_q_rad`` (the reconfiguration move's, whatever its timing), sampled every
    ``PATH_STEP_RAD`` of the largest joint change, both ends included."""
    largest_rad = float(np.max(np.abs(to_q_rad - from_q_rad)))
    count = max(2, math.ceil(largest_rad / PATH_STEP_RAD) + 1)
    return min(
        posture_clearance_m(arm, front, from_q_rad + s * (to_q_rad - from_q_rad), geoms)
        for s in np.linspace(0.0, 1.0, count)
    )


def joint_path(
    arm: ArmOnBase, front: CoarseShape, from_q_rad: np.ndarray, to_q_rad: np.ndarray,
    within_m: float,
) -> tuple[np.ndarray, float] | None:  # fmt: skip
    """Postures (k, n), from ``from_q_rad`` to ``to_q_rad``, whose straight joint-space legs
    keep every link and tool part ``within_m`` off the coarse shape, and their least clearance;
    None if none is found.

    The straight path if it clears; else the shortest path (in the largest joint change) over
    a roadmap of ``ROADMAP_POSTURES`` clear postures spread (Halton) over the box the two ends
    span, widened by ``ROADMAP_WIDEN_RAD``, each joined to its ``ROADMAP_NEIGHBOURS`` nearest:
    a leg is checked only once it lies on the shortest path (a lazy roadmap), and the path is
    then shortened by joining each posture to the farthest later one it reaches straight.
    """
    parts = np.arange(arm.model.ngeom)
    straight_m = path_clearance_m(arm, front, from_q_rad, to_q_rad, parts)
    if straight_m >= within_m:
        return np.vstack([from_q_rad, to_q_rad]), straight_m
    range_rad = arm.arm.joint_range_rad
    low = np.maximum(np.minimum(from_q_rad, to_q_rad) - ROADMAP_WIDEN_RAD, range_rad[:, 0] + 0.2)
    high = np.minimum(np.maximum(from_q_rad, to_q_rad) + ROADMAP_WIDEN_RAD, range_rad[:, 1] - 0.2)
    spread = low + halton(ROADMAP_POSTURES, len(low)) * (high - low)
    clear = [q for q in spread if posture_clearance_m(arm, front, q, parts) >= within_m]
    nodes = np.vstack([from_q_rad, to_q_rad, *clear])
    legs = _roadmap_legs(nodes)
    known: dict[tuple[int, int], float] = {}
    while (route := _shortest(nodes, legs, 0, 1)) is not None:
        bad = False
        for a, b in itertools.pairwise(route):
            key = (min(a, b), max(a, b))
            if key not in known:
                known[key] = path_clearance_m(arm, front, nodes[a], nodes[b], parts)
            if known[key] < within_m:
                legs[a].discard(b)
                legs[b].discard(a)
                bad = True
                break
        if not bad:
            return _shortened(arm, front, nodes[route], within_m)
    return None


def _roadmap_legs(nodes: np.ndarray) -> list[set[int]]:
    """Each node's ``ROADMAP_NEIGHBOURS`` nearest (largest joint change), both ways."""
    legs: list[set[int]] = [set() for _ in nodes]
    for i, q in enumerate(nodes):
        distance = np.max(np.abs(nodes - q), axis=1)
        for j in np.argsort(distance)[1 : ROADMAP_NEIGHBOURS + 1]:
            legs[i].add(int(j))
            legs[int(j)].add(i)
    return legs


def _shortest(nodes: np.ndarray, legs: list[set[int]], start: int, end: int) -> list[int] | None:
    """Dijkstra's shortest route from ``start`` to ``end`` (each leg's largest joint change)."""
    best = {start: 0.0}
    before: dict[int, int] = {}
    queue = [(0.0, start)]
    while queue:
        cost, i = heapq.heappop(queue)
        if i == end:
            route = [end]
            while route[-1] != start:
                route.append(before[route[-1]])
            return route[::-1]
        if cost > best[i]:
            continue
        for j in legs[i]:
            new = cost + float(np.max(np.abs(nodes[j] - nodes[i])))
            if new < best.get(j, math.inf):
                best[j], before[j] = new, i
                heapq.heappush(queue, (new, j))
    return None


def _shortened(
    arm: ArmOnBase, front: CoarseShape, route_q_rad: np.ndarray, within_m: float
) -> tuple[np.ndarray, float]:
    """``route_q_rad`` with each posture joined straight to the farthest later one whose leg
    clears, and the least clearance of the legs kept."""
    parts = np.arange(arm.model.ngeom)
    kept, least_m, i = [route_q_rad[0]], math.inf, 0
    while i < len(route_q_rad) - 1:
        for j in range(len(route_q_rad) - 1, i, -1):
            leg_m = path_clearance_m(arm, front, route_q_rad[i], route_q_rad[j], parts)
            if leg_m >= within_m or j == i + 1:
                kept.append(route_q_rad[j])
                least_m, i = min(least_m, leg_m), j
                break
    return np.vstack(kept), least_m


def switch_to_dict(switch: BranchSwitch, joint_names: tuple[str, ...]) -> dict[str, Any]:
    """A reconfiguration move's figures for ``plan.json`` and the log's meta."""
    return {
        "patch": switch.patch,
        "station": switch.station,
        "row": switch.row,
        "joint_names": [name.removeprefix(ARM_PREFIX) for name in joint_names],
        "path_q_rad": switch.path_q_rad.tolist(),
        "largest_change_rad": float(np.max(np.abs(np.diff(switch.path_q_rad, axis=0)).sum(axis=0))),
        "path_clearance_m": switch.path_clearance_m,
    }
