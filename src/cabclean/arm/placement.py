"""Putting the arm where it can work: its start pose and its reach along a patch's raster.

The search needs the arm's kinematics alone, and runs on any MuJoCo model of the arm: the arm
on its own (``arm.reach.arm_on_base``) or the world's copy of it in the simulated cell (the
paper's Sec. 3.3: the arm starts facing the surface). The surface plays no part.

Joint limits are a cost here, never a clip. The inverse kinematics weights a joint's motion
more heavily as it nears a limit, pushes it away in the task's null space (arms with more than
six joints) and shortens any step that would cross a limit, so a solution stays strictly inside
the ranges or does not converge. Margins are in radians (a hinge's range is in radians too, and
``MIN_JOINT_MARGIN_RAD`` is one figure for every joint); an unlimited joint's margin is inf.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from cabclean.arm.holding import TORQUE_MARGIN_FRACTION, ContactWrench, holding_torque_margin
from cabclean.arm.mjcf import ARM_PREFIX, ArmIndex
from cabclean.jit import MAT, VEC, args, kernel
from cabclean.planning.supervisor import SEARCH_DEPTH_M
from cabclean.prior import ReferencePlane

MIN_JOINT_MARGIN_RAD = 0.2  # every joint stays this far from its limits along the whole raster
LIMIT_BAND_RAD = 0.5  # within this of a limit the limit cost acts
LIMIT_WEIGHT = 50.0  # a joint's weight rises from 1 to 1 + this as it reaches its limit
NULL_GAIN = 1.0  # null-space step (rad) per radian into the band (stable below 2)
LIMIT_INSET_RAD = 1e-3  # the search keeps every joint this far inside its range
NULL_SPACE_RANK_TOL = 1e-6  # singular values below this fraction of the largest count as zero
JACOBI_SWEEPS = 30  # at most this many sweeps of rotations diagonalise J^T J (a few do) ...
JACOBI_TOL = 1e-15  # ... until its off-diagonal part is this fraction of it (Frobenius norm)
SETTLED_STEP_RAD = 1e-4  # on target, a step this small ends the search
MAX_STEP_RAD = 0.2  # largest joint change of one IK step
DAMPING = 1e-4  # squared damping of the least squares
BOUNDARY_FRACTION = 0.5  # a step may cover at most this fraction of the way to a limit
POSITION_TOL_M = 1e-5  # a converged solution puts S this close to its target ...
ROTATION_TOL_RAD = 1e-4  # ... and turns the tool this close to its orientation
BRANCH_JUMP_RAD = 0.5  # a joint changing more than this between neighbouring samples: a flip
RASTER_STEP_M = 0.03  # samples along each segment of the raster at most this far apart
SPREAD_SEEDS = 8  # postures spread over the joint ranges (Halton) seed the start-pose search
SPREAD_SPAN_RAD = math.pi  # the spread postures stay within +-this of zero (one turn)
SAME_SOLUTION_RAD = 1e-3  # two start poses closer than this (every joint) are one
MARGIN_TIE_RAD = 0.05  # start poses this close in least margin are ranked by manipulability,
MANIPULABILITY_TIE = 0.1  # those within this fraction of the best one by nearness to home


class PlacementError(ValueError):
    """The arm cannot reach the pose the task asks for; the message names the key at fault."""


class ToolPose(NamedTuple):
    """What every search holds: the point S on the flange and the tool's world orientation."""

    p_NS_m: np.ndarray  # (3,) S in flange coordinates
    R_0N: np.ndarray  # (3, 3) the flange's (tool's) axes in the world


class IKResult(NamedTuple):
    q_rad: np.ndarray
    position_error_m: float
    rotation_error_rad: float
    converged: bool
    manipulability: float  # Yoshikawa's sqrt(det(J J^T)) of S's 6 x n Jacobian at q


class ReachFailure(NamedTuple):
    """The first raster sample the arm cannot reach on the start pose's branch."""

    uvd_m: tuple[float, float, float]  # (u, v, depth) on the reference plane
    reason: str  # "unreachable" or "branch flip"
    joint: str | None  # the joint that jumps, or the one nearest its limit when unreachable
    jump_rad: float  # the joint's jump (branch flip), 0 otherwise


@dataclass(frozen=True)
class ReachReport:
    """The arm's configurations along a raster, tracked from one start pose on one branch."""

    joint_names: tuple[str, ...]  # as in the arm's model, without the scene's prefix
    uvd_m: np.ndarray  # (k, 3) the samples reached, in the order walked
    q_rad: np.ndarray  # (k, n) their configurations
    min_margin_rad: np.ndarray  # (n,) each joint's least margin to its limits; inf: unlimited
    min_margin_uvd_m: np.ndarray  # (n, 3) where each joint's least margin is
    min_manipulability: float
    failure: ReachFailure | None

    @property
    def margin_rad(self) -> float:
        """The least margin of any joint along the raster."""
        return float(np.min(self.min_margin_rad))

    def margins_by_joint(self) -> dict[str, float]:
        return dict(zip(self.joint_names, self.min_margin_rad.tolist(), strict=True))


@dataclass(frozen=True)
class Placement:
    """The chosen start pose and its walk along the raster."""

    start: IKResult
    reach: ReachReport
    candidates: int  # distinct start poses found and walked


def model_joint_name(name: str) -> str:
    """A joint's name in the user's arm model (the scene prefixes it with ``ARM_PREFIX``)."""
    return name.removeprefix(ARM_PREFIX)


def joint_margins_rad(q_rad: np.ndarray, range_rad: np.ndarray) -> np.ndarray:
    """Distance of each joint to its nearer limit (negative outside; inf when unlimited)."""
    return np.minimum(q_rad - range_rad[:, 0], range_rad[:, 1] - q_rad)


def solve_ik(
    model: mujoco.MjModel,
    index: ArmIndex,
    target_p_0: np.ndarray,
    pose: ToolPose,
    seed_q_rad: np.ndarray,
    data: mujoco.MjData | None = None,
    iterations: int = 300,
) -> IKResult:
    """Joint angles putting S at ``target_p_0`` with the tool along ``pose.R_0N``.

    Weighted damped least squares with the joint limits as a cost (see the module's doc); a
    seed outside the ranges is first moved ``LIMIT_INSET_RAD`` inside them. ``data`` is scratch
    space (a new one when None).
    """
    data = mujoco.MjData(model) if data is None else data
    range_rad = index.joint_range_rad
    q = np.clip(seed_q_rad, range_rad[:, 0] + LIMIT_INSET_RAD, range_rad[:, 1] - LIMIT_INSET_RAD)
    for _ in range(iterations):
        error, J = _task_error(model, data, index, q, target_p_0, pose)
        step = _limit_aware_step(J, error, q, range_rad)
        if _small(error) and np.max(np.abs(step)) < SETTLED_STEP_RAD:
            break
        q = q + step
    position_error_m = float(np.linalg.norm(error[:3]))
    rotation_error_rad = float(np.linalg.norm(error[3:]))
    converged = position_error_m < POSITION_TOL_M and rotation_error_rad < ROTATION_TOL_RAD
    manipulability = math.sqrt(max(float(np.linalg.det(J @ J.T)), 0.0))
    return IKResult(q, position_error_m, rotation_error_rad, converged, manipulability)


def _task_error(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    index: ArmIndex,
    q_rad: np.ndarray,
    target_p_0: np.ndarray,
    pose: ToolPose,
) -> tuple[np.ndarray, np.ndarray]:
    """The 6-D error of S (world position, rotation vector) and S's 6 x n Jacobian at q."""
    data.qpos[index.qpos_adr] = q_rad
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    site = index.flange_site
    R_0N = data.site_xmat[site].reshape(3, 3)
    p_0S = data.site_xpos[site] + R_0N @ pose.p_NS_m
    jac = np.zeros((6, model.nv))  # translation rows, then rotation rows
    mujoco.mj_jac(model, data, jac[:3], jac[3:], p_0S, model.site_bodyid[site])
    error = np.zeros(6)
    error[:3] = target_p_0 - p_0S
    quat_err = np.zeros(4)
    mujoco.mju_mat2Quat(quat_err, (pose.R_0N @ R_0N.T).ravel())
    mujoco.mju_quat2Vel(error[3:], quat_err, 1.0)
    return error, np.ascontiguousarray(jac[:, index.dof_adr])


def _small(error: np.ndarray) -> bool:
    return bool(np.linalg.norm(error[:3]) < 1e-7 and np.linalg.norm(error[3:]) < 1e-7)


@kernel(args(MAT, VEC, VEC, MAT))
def _limit_aware_step(
    J: np.ndarray, error: np.ndarray, q_rad: np.ndarray, range_rad: np.ndarray
) -> np.ndarray:
    """Weighted least-norm step on the task plus a null-space push out of the limit band, with
    each joint's step bounded to ``BOUNDARY_FRACTION`` of its way to a limit (less
    ``LIMIT_INSET_RAD``).

    Only a joint that the plain step would move towards its nearer limit is weighted (Chan and
    Dubey's weighted least norm). A bounded least squares by active set: a joint whose step
    would pass its bound is held at the bound and the other joints solve what remains of the
    task, until no step passes one. Compiled, in loops (the start-pose search takes thousands
    of steps; NumPy's functions inside a kernel would cost seconds more of its compile).
    """
    rows, joints = J.shape
    penetration, away, push = np.empty(joints), np.empty(joints), np.empty(joints)
    low, high = np.empty(joints), np.empty(joints)
    for j in range(joints):
        to_low_rad, to_high_rad = q_rad[j] - range_rad[j, 0], range_rad[j, 1] - q_rad[j]
        into_band_rad = min(max(LIMIT_BAND_RAD - min(to_low_rad, to_high_rad), 0.0), LIMIT_BAND_RAD)
        penetration[j] = into_band_rad / LIMIT_BAND_RAD
        away[j] = 1.0 if to_low_rad < to_high_rad else -1.0
        push[j] = NULL_GAIN * LIMIT_BAND_RAD * penetration[j] * away[j]
        low[j] = min(BOUNDARY_FRACTION * (LIMIT_INSET_RAD - to_low_rad), 0.0)
        high[j] = max(BOUNDARY_FRACTION * (to_high_rad - LIMIT_INSET_RAD), 0.0)
    pushing = np.any(push != 0.0)  # a joint in its limit band (else the push adds zeros)
    plain_step = _weighted_step(J, np.ones(joints), error)
    w_inv = np.ones(joints)
    for j in range(joints):
        if plain_step[j] * away[j] < 0:  # towards its nearer limit
            w_inv[j] = 1.0 / (1.0 + LIMIT_WEIGHT * penetration[j] ** 2)
    weighted = np.any(w_inv != 1.0)
    held = np.zeros(joints, dtype=np.bool_)
    held_step = np.zeros(joints)
    J_free = J.copy()
    step = plain_step
    for _ in range(joints + 1):  # at worst every joint is held, at its bound
        if weighted or held.any():
            rest = error.copy()  # what the free joints are left to solve
            for i in range(rows):
                for j in range(joints):
                    rest[i] -= J[i, j] * held_step[j]
            step = _weighted_step(J_free, w_inv, rest)
            for j in range(joints):
                step[j] += held_step[j]
        else:  # no joint weighted or held: the plain step
            step = plain_step.copy()
        if pushing:
            projector = _null_space_projector(J_free)
            for i in range(joints):
                for j in range(joints):
                    if not held[j]:
                        step[i] += projector[i, j] * push[j]
        passing = (step < low) | (step > high)
        if not passing.any():
            break
        for j in range(joints):
            if passing[j]:
                held[j] = True
                J_free[:, j] = 0.0
            held_step[j] = min(max(step[j], low[j]), high[j]) if held[j] else 0.0
    largest = np.max(np.abs(step))
    return step * (MAX_STEP_RAD / largest) if largest > MAX_STEP_RAD else step


@kernel()
def _weighted_step(J: np.ndarray, w_inv: np.ndarray, error: np.ndarray) -> np.ndarray:
    """The damped step of least weighted norm, ``W^-1 J^T (J W^-1 J^T + d I)^-1 e``: the
    damped matrix is symmetric positive definite, solved by its Cholesky factor ``L L^T``."""
    rows, joints = J.shape
    L = np.zeros((rows, rows))
    for i in range(rows):
        for k in range(i + 1):
            entry = DAMPING if i == k else 0.0
            for j in range(joints):
                entry += J[i, j] * w_inv[j] * J[k, j]
            for j in range(k):
                entry -= L[i, j] * L[k, j]
            L[i, k] = math.sqrt(entry) if i == k else entry / L[k, k]
    y = error.copy()
    for i in range(rows):  # L z = e, then L^T y = z
        for j in range(i):
            y[i] -= L[i, j] * y[j]
        y[i] /= L[i, i]
    for i in range(rows - 1, -1, -1):
        for j in range(i + 1, rows):
            y[i] -= L[j, i] * y[j]
        y[i] /= L[i, i]
    step = np.zeros(joints)
    for j in range(joints):
        for i in range(rows):
            step[j] += J[i, j] * y[i]
        step[j] *= w_inv[j]
    return step


@kernel()
def _null_space_projector(J: np.ndarray) -> np.ndarray:
    """The orthogonal projector onto J's null space, ``I - V_r V_r^T`` with ``V_r`` the right
    singular vectors of singular value above ``NULL_SPACE_RANK_TOL`` of the largest (not the
    damped inverse's ``I - J_pinv J``, which would leak the push into the task and stall it
    short of its target). They are the eigenvectors of ``J^T J``, by cyclic Jacobi rotations."""
    rows, joints = J.shape
    S, V = np.zeros((joints, joints)), np.zeros((joints, joints))  # J^T J, its eigenvectors
    for a in range(joints):
        V[a, a] = 1.0
        for b in range(joints):
            for i in range(rows):
                S[a, b] += J[i, a] * J[i, b]
    for _ in range(JACOBI_SWEEPS):
        off, total = 0.0, 0.0
        for a in range(joints):
            for b in range(joints):
                total += S[a, b] ** 2
                off += S[a, b] ** 2 if a != b else 0.0
        if off <= JACOBI_TOL**2 * total:
            break
        for p in range(joints):
            for q in range(p + 1, joints):
                if S[p, q] == 0.0:
                    continue
                # The rotation in the (p, q) plane that zeroes S[p, q] (the smaller angle).
                theta = (S[q, q] - S[p, p]) / (2.0 * S[p, q])
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(joints):
                    S[k, p], S[k, q] = c * S[k, p] - s * S[k, q], s * S[k, p] + c * S[k, q]
                for k in range(joints):
                    S[p, k], S[q, k] = c * S[p, k] - s * S[q, k], s * S[p, k] + c * S[q, k]
                for k in range(joints):
                    V[k, p], V[k, q] = c * V[k, p] - s * V[k, q], s * V[k, p] + c * V[k, q]
    largest = 0.0
    for a in range(joints):
        largest = max(largest, S[a, a])
    projector = np.zeros((joints, joints))
    for a in range(joints):
        projector[a, a] = 1.0
    for a in range(joints):
        if S[a, a] > NULL_SPACE_RANK_TOL**2 * largest:  # a singular value above the tolerance
            for i in range(joints):
                for j in range(joints):
                    projector[i, j] -= V[i, a] * V[j, a]
    return projector


def start_seeds_rad(model: mujoco.MjModel, index: ArmIndex, home_q_rad: np.ndarray) -> np.ndarray:
    """Seeds of the start-pose search, in order: the home posture, every keyframe of the model,
    and ``SPREAD_SEEDS`` postures spread over the ranges (a Halton sequence: deterministic)."""
    keyframes = [model.key_qpos[k][index.qpos_adr] for k in range(model.nkey)]
    low = np.maximum(index.joint_range_rad[:, 0], -SPREAD_SPAN_RAD)
    high = np.minimum(index.joint_range_rad[:, 1], SPREAD_SPAN_RAD)
    spread = low + halton(SPREAD_SEEDS, len(low)) * (high - low)
    return np.vstack([np.asarray(home_q_rad, dtype=float), *keyframes, spread])


def halton(count: int, dimensions: int) -> np.ndarray:
    """The first ``count`` points (from the second) of the Halton sequence in [0, 1)^dimensions."""
    primes = [p for p in range(2, 100) if all(p % d for d in range(2, p))][:dimensions]
    points = np.zeros((count, dimensions))
    for i in range(count):
        for j, base in enumerate(primes):
            k, f = i + 1, 1.0
            while k:
                f /= base
                points[i, j] += f * (k % base)
                k //= base
    return points


def raster_samples_uv_m(vertices_uv_m: np.ndarray, step_m: float = RASTER_STEP_M) -> np.ndarray:
    """The raster's vertices and points along each segment at most ``step_m`` apart, in order."""
    samples = [vertices_uv_m[:1]]
    for start, end in itertools.pairwise(vertices_uv_m):
        count = max(1, math.ceil(float(np.linalg.norm(end - start)) / step_m))
        samples.append(start + np.outer(np.arange(1, count + 1) / count, end - start))
    return np.vstack(samples)


def reach_along_raster(
    model: mujoco.MjModel,
    index: ArmIndex,
    pose: ToolPose,
    plane: ReferencePlane,
    raster_uv_m: np.ndarray,
    depths_m: tuple[float, ...],
    seed_q_rad: np.ndarray,
) -> ReachReport:
    """Walk the raster (``raster_samples_uv_m``) at every depth, tracking one IK branch.

    At each sample the first depth is seeded from the previous sample's first depth (the first
    sample from ``seed_q_rad``) and each further depth from the depth before it, so every
    solution is continuous with its seed: a joint jumping more than ``BRANCH_JUMP_RAD`` from its
    seed is a branch flip. The walk stops at the first sample that fails.
    """
    names = tuple(model_joint_name(name) for name in index.joint_names)
    data = mujoco.MjData(model)
    uvd_m: list[tuple[float, float, float]] = []
    q_rad: list[np.ndarray] = []
    manipulability: list[float] = []
    failure = None
    for point, seed in _walk_order(raster_samples_uv_m(raster_uv_m), depths_m):
        seed_q = seed_q_rad if seed < 0 else q_rad[seed]
        result = solve_ik(model, index, plane.to_world(*point), pose, seed_q, data)
        failure = _failure(point, seed_q, result, index.joint_range_rad, names)
        if failure is not None:
            break
        uvd_m.append(point)
        q_rad.append(result.q_rad)
        manipulability.append(result.manipulability)
    return _report(names, np.array(uvd_m).reshape(-1, 3), np.array(q_rad).reshape(-1, len(names)),
                   index.joint_range_rad, manipulability, failure)  # fmt: skip


def _walk_order(
    samples_uv_m: np.ndarray, depths_m: tuple[float, ...]
) -> list[tuple[tuple[float, float, float], int]]:
    """Each (u, v, depth) to solve and the index of the earlier one seeding it (-1: the seed)."""
    order: list[tuple[tuple[float, float, float], int]] = []
    for k, (u, v) in enumerate(samples_uv_m.tolist()):
        for j, depth in enumerate(depths_m):
            seed = (k - 1) * len(depths_m) if j == 0 else len(order) - 1
            order.append(((u, v, float(depth)), max(seed, -1)))
    return order


def _failure(
    point: tuple[float, float, float],
    seed_q_rad: np.ndarray,
    result: IKResult,
    range_rad: np.ndarray,
    names: tuple[str, ...],
) -> ReachFailure | None:
    if not result.converged:
        margin = joint_margins_rad(result.q_rad, range_rad)
        nearest = int(np.argmin(margin))
        joint = names[nearest] if margin[nearest] < LIMIT_BAND_RAD else None
        return ReachFailure(point, "unreachable", joint, 0.0)
    jump_rad = np.abs(result.q_rad - seed_q_rad)
    worst = int(np.argmax(jump_rad))
    if jump_rad[worst] > BRANCH_JUMP_RAD:
        return ReachFailure(point, "branch flip", names[worst], float(jump_rad[worst]))
    return None


def _report(
    names: tuple[str, ...],
    uvd_m: np.ndarray,
    q_rad: np.ndarray,
    range_rad: np.ndarray,
    manipulability: list[float],
    failure: ReachFailure | None,
) -> ReachReport:
    """Each joint's least margin and where it is (nan when no sample was reached)."""
    if len(q_rad) == 0:
        n = len(names)
        return ReachReport(names, uvd_m, q_rad, np.full(n, np.nan), np.full((n, 3), np.nan),
                           math.nan, failure)  # fmt: skip
    margins = joint_margins_rad(q_rad, range_rad)
    where = np.argmin(margins, axis=0)
    return ReachReport(names, uvd_m, q_rad, margins.min(axis=0), uvd_m[where],
                       min(manipulability), failure)  # fmt: skip


def place_arm(
    model: mujoco.MjModel,
    index: ArmIndex,
    pose: ToolPose,
    plane: ReferencePlane,
    raster_uv_m: np.ndarray,
    depths_m: tuple[float, ...],
    start_uvd_m: tuple[float, float, float],
    seeds_q_rad: np.ndarray,
    wrench: ContactWrench | None = None,
) -> Placement:
    """The start pose at ``start_uvd_m`` whose walk along the raster goes best.

    Every seed is solved; each distinct converged solution walks the raster
    (``reach_along_raster``). A walk that reaches every sample beats one that fails; among those,
    one whose static torques hold ``wrench`` with ``TORQUE_MARGIN_FRACTION`` of each limit to
    spare all along (``arm.holding``) beats one that does not; then the largest least margin
    wins (margins within ``MARGIN_TIE_RAD`` tie; beyond pi they count as pi), then the largest
    least manipulability along the walk (within ``MANIPULABILITY_TIE`` they tie), then the start
    pose nearest the first seed, the home posture. Among failing
    walks, the one that gets furthest is kept, for its error. PlacementError when no seed
    converges.
    """
    target_p_0 = plane.to_world(*start_uvd_m)
    starts: list[IKResult] = []
    for seed in seeds_q_rad:
        result = solve_ik(model, index, target_p_0, pose, seed)
        if result.converged and not any(_same(result.q_rad, s.q_rad) for s in starts):
            starts.append(result)
    if not starts:
        u, v, depth = start_uvd_m
        raise PlacementError(
            f"robot.base_pos_m: no start pose puts the pad at (u, v) = ({u:.2f}, {v:.2f}) m, "
            f"depth {depth:.3f} m (the raster's start) from any of {len(seeds_q_rad)} seeds: "
            "it is out of the arm's reach from this placement"
        )
    walks = [
        Placement(start, reach_along_raster(model, index, pose, plane, raster_uv_m, depths_m,
                                            start.q_rad), len(starts))
        for start in starts
    ]  # fmt: skip
    holding = None
    if wrench is not None:
        holding = [
            holding_torque_margin(model, index, walk.reach.q_rad, wrench, plane)[0]
            >= TORQUE_MARGIN_FRACTION
            for walk in walks
        ]  # fmt: skip
    return _best(walks, seeds_q_rad[0], holding)


def _same(q_a_rad: np.ndarray, q_b_rad: np.ndarray) -> bool:
    return bool(np.max(np.abs(q_a_rad - q_b_rad)) < SAME_SOLUTION_RAD)


def _best(
    walks: list[Placement], home_q_rad: np.ndarray, holding: list[bool] | None = None
) -> Placement:
    """The walk ranked first by ``place_arm``'s rules; ``holding``: whether each walk's torques
    hold the contact wrench (None: not asked)."""
    complete = [w for w in walks if w.reach.failure is None]
    if not complete:
        return max(walks, key=lambda w: len(w.reach.uvd_m))
    if holding is not None:
        held = [
            w for w, holds in zip(walks, holding, strict=True) if holds and w.reach.failure is None
        ]  # fmt: skip
        complete = held or complete
    best_margin = max(min(w.reach.margin_rad, math.pi) for w in complete)
    wide = [w for w in complete if min(w.reach.margin_rad, math.pi) >= best_margin - MARGIN_TIE_RAD]
    best_manipulability = max(w.reach.min_manipulability for w in wide)
    able = [
        w for w in wide
        if w.reach.min_manipulability >= (1 - MANIPULABILITY_TIE) * best_manipulability
    ]  # fmt: skip
    return min(able, key=lambda w: float(np.linalg.norm(w.start.q_rad - home_q_rad)))


def check_placement(placement: Placement, min_margin_rad: float = MIN_JOINT_MARGIN_RAD) -> None:
    """PlacementError unless the walk reached the whole raster with every joint's margin at
    least ``min_margin_rad``; the message names the joint, the sample and the key to change."""
    reach = placement.reach
    failure = reach.failure
    if failure is not None:
        at = _where(failure.uvd_m)
        if failure.reason == "branch flip":
            raise PlacementError(
                f"robot.base_pos_m: the arm would have to change IK branch at {at} "
                f"({failure.joint} jumps {failure.jump_rad:.2f} rad between neighbouring "
                "samples); move the base, change robot.home_q or shrink task.region"
            )
        limit = f", {failure.joint} at its limit" if failure.joint else ""
        raise PlacementError(
            f"robot.base_pos_m: {at} is out of the arm's reach from this placement on the start "
            f"pose's branch{limit}; move the base, change robot.home_q or shrink task.region"
        )
    worst = int(np.argmin(reach.min_margin_rad))
    if reach.min_margin_rad[worst] < min_margin_rad:
        raise PlacementError(
            f"robot.base_pos_m: {reach.joint_names[worst]} comes within "
            f"{reach.min_margin_rad[worst]:.2f} rad of its limit at "
            f"{_where(tuple(reach.min_margin_uvd_m[worst]))} (the raster needs "
            f"{min_margin_rad:.2f} rad); move the base, change robot.home_q or shrink task.region"
        )


def _where(uvd_m: tuple[float, float, float]) -> str:
    u, v, depth = uvd_m
    return f"(u, v) = ({u:.2f}, {v:.2f}) m, depth {depth:.3f} m"


def contact_depths_m(nearest_depth_m: float) -> tuple[float, float]:
    """The depths of S in contact that the raster must reach: the prior's nearest depth and
    ``SEARCH_DEPTH_M`` beyond it, as far as the supervisor searches for a lost contact."""
    return nearest_depth_m, nearest_depth_m + SEARCH_DEPTH_M
