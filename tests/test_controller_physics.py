"""The hybrid controller closed around the simulated cell: free motion and a static push.

The controller stack is assembled as ``sim/trial.py``'s ``TrialLoop`` does (``MujocoArm``,
``HybridController``, ``ContactWrenchEstimator``, torques computed between ``mj_step1`` and
``mj_step2``), but driven by hand-made targets, so each test isolates one behaviour. The judge is
the simulator's ground truth: the flange-site kinematics and the pad's touch sensors.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cabclean.arm.placement import ToolPose, solve_ik
from cabclean.config import TrialConfig, load_config
from cabclean.control.hybrid import HybridController, MotionTarget
from cabclean.control.opspace import PointKinematics
from cabclean.control.sensing import ContactWrenchEstimator
from cabclean.planning.free_motion import smoothstep
from cabclean.planning.job import plan_job
from cabclean.planning.supervisor import facing_orientation
from cabclean.sim.arm import MujocoArm, mujoco_reading
from cabclean.sim.scene import Cell, build_cell

ARM7_XML = Path(__file__).resolve().parents[1] / "src/cabclean/arm/robots/arm7.xml"
PLANE = [
    "task.scope=patch", "surface.kind=plane", "prior.plan_radius_m=null", "prior.slope_deg=0",
    "output.images=false", "output.report=false",
]  # fmt: skip
ROBOT_OVERRIDES = {
    "ur10e": [],
    # arm7 reaches along its base +x: 1.0 m in front of the plane, shoulder at mid-region height
    "arm7": [
        f"robot.mjcf={ARM7_XML}",
        "robot.base_pos_m=[-1.0, 0.62, 0.80]",
        "robot.base_yaw_deg=0",
    ],
}
ROBOTS = tuple(ROBOT_OVERRIDES)

HOLD_S = 2.0
STEP_M = 0.02
STEP_S = 1.5
FORCE_N = 20.0
PUSH_S = 2.0  # hybrid control after contact
FORCE_RAMP_S = 0.3
STEADY_S = 0.5  # the window at the end of a run judged as steady state
APPROACH_GAP_M = 0.01  # unloaded pad face to plane at the start of the approach
APPROACH_SPEED_M_S = 0.04
CONTACT_THRESHOLD_N = 2.0


@cache
def cell_for(robot: str) -> tuple[TrialConfig, Cell]:
    """One compiled cell per robot for the whole module (each run gets its own MjData)."""
    config = load_config(None, PLANE + ROBOT_OVERRIDES[robot])
    return config, build_cell(*plan_job(config))


class Rig:
    """Arm, controller and estimator on a fresh MjData of a compiled cell."""

    def __init__(self, robot: str, q0: np.ndarray | None = None) -> None:
        self.config, self.cell = cell_for(robot)
        self.model = self.cell.model
        self.data = mujoco.MjData(self.model)
        q0 = self.cell.start_q_rad if q0 is None else q0
        self.data.qpos[self.cell.arm.qpos_adr] = q0
        mujoco.mj_forward(self.model, self.data)
        dt = self.config.sim.timestep_s
        self.robot = MujocoArm(self.model, self.data, self.cell.arm)
        limit = self.cell.arm.torque_limit_nm * self.config.safety.torque_limit_fraction
        self.controller = HybridController(self.config.control, self.cell.tool, limit, q0, dt)
        self.estimator = ContactWrenchEstimator(
            self.cell.tool, self.config.control.filter_cutoff_hz, dt
        )
        self.force_n = 0.0

    @property
    def t_s(self) -> float:
        return float(self.data.time)

    def step(
        self,
        target: Callable[[PointKinematics], MotionTarget],
        force_n: float | None = None,
    ) -> tuple[PointKinematics, np.ndarray]:
        """One control step; ``force_n`` None is pure motion control. Returns S and its wrench."""
        m, d, cell = self.model, self.data, self.cell
        cell.place_cell_planes(d)
        mujoco.mj_step1(m, d)
        reading = mujoco_reading(d.sensordata, cell.force_adr, cell.torque_adr)
        self.robot.set_reading(reading)
        state, dyn = self.robot.state(), self.robot.dynamics()
        wrench_S = self.estimator(reading, dyn.R_0N, self.force_n)
        kin = self.controller.contact_kinematics(state, dyn, self.force_n)
        hybrid = force_n is not None
        output = self.controller.torque(
            state, dyn, kin, target(kin), wrench_S if hybrid else None, force_n or 0.0
        )
        self.force_n = force_n if hybrid else 0.0
        self.robot.apply_torque(output.tau_nm)
        mujoco.mj_step2(m, d)
        return kin, wrench_S.copy()

    def true_normal_force_n(self) -> float:
        return float(self.data.sensordata[self.cell.touch_adr].sum())


def hold_here(kin: PointKinematics) -> MotionTarget:
    return MotionTarget(kin.p_0.copy(), np.zeros(3), np.zeros(3), kin.R_0.copy())


# --- free space ---------------------------------------------------------------------------------


class HoldRun(NamedTuple):
    deviation_m: np.ndarray  # |p_S - p_S(0)| per step
    wrench_S: np.ndarray  # (steps, 6) the estimator's output


@pytest.fixture(scope="module", params=ROBOTS)
def hold_run(request: pytest.FixtureRequest) -> HoldRun:
    rig = Rig(request.param)
    kin, _ = rig.step(hold_here)
    target = hold_here(kin)
    deviation, wrenches = [], []
    while rig.t_s < HOLD_S:
        kin, wrench = rig.step(lambda _: target)
        deviation.append(np.linalg.norm(kin.p_0 - target.p_0))
        wrenches.append(wrench)
    return HoldRun(np.array(deviation), np.array(wrenches))


def test_gravity_compensation_holds_free_pose_within_1mm(hold_run: HoldRun) -> None:
    assert hold_run.deviation_m.max() < 1e-3


def test_estimator_reads_no_applied_wrench_in_free_space(hold_run: HoldRun) -> None:
    """The tool's weight is removed from the reading: nothing is pushed, nothing is read.

    The first 0.1 s is left out: the first reading comes from the initial ``mj_forward`` with
    zero torques (the arm in free fall, the tool weightless), and the low-pass filter is primed
    with it.
    """
    settled = hold_run.wrench_S[100:]
    assert np.abs(settled[:, :3]).max() < 0.05  # N
    assert np.abs(settled[:, 3:]).max() < 0.005  # N m


class StepRun(NamedTuple):
    t_s: np.ndarray
    along_m: np.ndarray  # displacement of S along the step direction
    miss_m: np.ndarray  # distance of S from the new target


@pytest.fixture(
    scope="module",
    params=[(r, axis) for r in ROBOTS for axis in ("y", "z")],
    ids=lambda p: f"{p[0]}-world-{p[1]}",
)
def step_run(request: pytest.FixtureRequest) -> StepRun:
    robot, axis = request.param
    direction = np.eye(3)["xyz".index(axis)]
    rig = Rig(robot)
    kin, _ = rig.step(hold_here)
    start = hold_here(kin)
    target = start._replace(p_0=start.p_0 + STEP_M * direction)
    t0 = rig.t_s
    times, along, miss = [], [], []
    while rig.t_s - t0 < STEP_S:
        kin, _ = rig.step(lambda _: target)
        times.append(rig.t_s - t0)
        along.append((kin.p_0 - start.p_0) @ direction)
        miss.append(np.linalg.norm(kin.p_0 - target.p_0))
    return StepRun(np.array(times), np.array(along), np.array(miss))


def test_position_step_overshoots_at_most_10_percent(step_run: StepRun) -> None:
    assert step_run.along_m.max() >= 0.98 * STEP_M  # it does get there
    assert step_run.along_m.max() <= 1.10 * STEP_M


def test_position_step_settles_within_2_percent_after_1s(step_run: StepRun) -> None:
    assert step_run.miss_m[step_run.t_s >= 1.0].max() <= 0.02 * STEP_M


# --- static push on the plane -------------------------------------------------------------------


class PushRun(NamedTuple):
    start_tilt_deg: float  # how far off flat the pad was held during the approach
    t_s: np.ndarray  # time since contact
    true_force_n: np.ndarray  # sum of the pad's touch sensors
    sensed_force_n: np.ndarray  # the estimator's normal force at S
    drift_m: np.ndarray  # in-plane distance of S from where contact was made
    tilt_deg: np.ndarray  # angle between the tool axis and the plane normal

    def steady(self, values: np.ndarray) -> np.ndarray:
        return values[self.t_s >= self.t_s[-1] - STEADY_S]


def static_push(robot: str, tilt_deg: float) -> PushRun:
    """Approach along +n under motion control until the estimator sees contact, then hold a
    20 N push with the hybrid law; the pad starts ``tilt_deg`` off flat."""
    config, cell = cell_for(robot)
    plane = cell.prior.plane
    n = plane.normal
    tilt = Rotation.from_rotvec(np.radians(tilt_deg) * np.array([0.0, 1.0, 1.0]) / np.sqrt(2))
    R_start = tilt.as_matrix() @ facing_orientation(cell.prior.plane)
    region = config.task.region
    u_c, v_c = 0.5 * (region.u_min_m + region.u_max_m), 0.5 * (region.v_min_m + region.v_max_m)
    start = plane.to_world(u_c, v_c, cell.prior.nearest_depth_m - APPROACH_GAP_M)
    ik = solve_ik(
        cell.model, cell.arm, start, ToolPose(cell.tool.p_NS(0.0), R_start), cell.start_q_rad
    )
    assert ik.converged, f"{robot}: no configuration with the pad at the approach start"
    rig = Rig(robot, ik.q_rad)

    def approach(t_s: float) -> MotionTarget:
        travel_m = APPROACH_SPEED_M_S * max(t_s - 0.1, 0.0)
        speed = APPROACH_SPEED_M_S * smoothstep(t_s / 0.2)
        return MotionTarget(start + travel_m * n, speed * n, np.zeros(3), R_start)

    t0 = rig.t_s
    while True:
        kin, wrench = rig.step(lambda _: approach(rig.t_s - t0))
        if wrench[2] > CONTACT_THRESHOLD_N:
            break
        assert rig.t_s - t0 < 1.0, f"{robot}: no contact during the approach"
    contact = hold_here(kin)
    uv_contact = plane.to_plane(contact.p_0)[:2]
    t_contact = rig.t_s
    rows = []
    while rig.t_s - t_contact < PUSH_S:
        elapsed = rig.t_s - t_contact
        force_n = max(FORCE_N * smoothstep(elapsed / FORCE_RAMP_S), CONTACT_THRESHOLD_N)
        kin, wrench = rig.step(lambda _: contact, force_n)
        cos_tilt = np.clip(kin.R_0[:, 2] @ n, -1.0, 1.0)
        rows.append(
            (
                elapsed, rig.true_normal_force_n(), wrench[2],
                np.linalg.norm(plane.to_plane(kin.p_0)[:2] - uv_contact),
                np.degrees(np.arccos(cos_tilt)),
            )
        )  # fmt: skip
    return PushRun(tilt_deg, *np.array(rows).T)


@pytest.fixture(
    scope="module",
    params=[(r, tilt) for r in ROBOTS for tilt in (0.0, 4.0)],
    ids=lambda p: f"{p[0]}-start-tilt-{p[1]:g}deg",
)
def push_run(request: pytest.FixtureRequest) -> PushRun:
    return static_push(*request.param)


def test_push_reaches_force_set_point_within_1_percent(push_run: PushRun) -> None:
    mean_n = push_run.steady(push_run.true_force_n).mean()
    assert abs(mean_n - FORCE_N) <= 0.01 * FORCE_N


def test_push_sensed_force_matches_true_contact_force(push_run: PushRun) -> None:
    """Sign flip, weight removal and the move to S together: the estimate is the contact."""
    sensed = push_run.steady(push_run.sensed_force_n).mean()
    true = push_run.steady(push_run.true_force_n).mean()
    assert abs(sensed - true) <= 0.01 * FORCE_N


def test_push_drifts_less_than_half_a_millimetre_along_the_plane(push_run: PushRun) -> None:
    assert push_run.drift_m.max() < 0.5e-3


def test_push_keeps_pad_flat_within_1_degree(push_run: PushRun) -> None:
    assert push_run.steady(push_run.tilt_deg).max() < 1.0


def test_push_meets_the_plane_at_the_tilt_it_approached_with(push_run: PushRun) -> None:
    """So the tilted runs do exercise the moment loop: the pad lands on an edge, then flattens."""
    assert abs(push_run.tilt_deg[0] - push_run.start_tilt_deg) < 0.5
