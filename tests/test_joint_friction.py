"""Joint friction in the world (``faults.joint_friction_nm``, ``faults.joint_viscous_nm_s``) and
its compensation in the controller (``control.friction``), issue 31."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cabclean.arm.mjcf import load_arm_spec
from cabclean.config import ConfigError, FaultConfig, ToolConfig, load_config
from cabclean.control.friction import FrictionCompensation
from cabclean.control.hybrid import HybridController, MotionTarget, _reference_joint_rates
from cabclean.control.momentum import MomentumObserver
from cabclean.control.opspace import PointKinematics
from cabclean.control.tool import ToolModel
from cabclean.robot import ArmDynamics, RobotState
from cabclean.sim.scene import add_joint_friction

COULOMB_NM = [8.0, 8.0, 6.0, 2.0, 2.0, 2.0]
VISCOUS_NM_S = [10.0, 10.0, 6.0, 2.0, 2.0, 2.0]
TIMESTEP_S = 0.001


def arm(faults: FaultConfig) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The built-in UR10e alone, its joints' friction of ``faults``, no gravity."""
    spec, _ = load_arm_spec(None, "flange")
    add_joint_friction(spec, faults, TIMESTEP_S)
    spec.option.timestep = TIMESTEP_S
    spec.option.gravity = [0.0, 0.0, 0.0]
    model = spec.compile()
    return model, mujoco.MjData(model)


def torque_to_hold_speed_nm(faults: FaultConfig, joint: int, speed_rad_s: float) -> float:
    """The torque joint ``joint`` needs to keep turning at ``speed_rad_s``, the others still:
    what the joint's passive and friction forces take from it."""
    model, data = arm(faults)
    data.qvel[joint] = speed_rad_s
    mujoco.mj_forward(model, data)
    return -float(data.qfrc_passive[joint] + data.qfrc_constraint[joint])


@pytest.mark.parametrize(("joint", "speed_rad_s"), [(0, 0.5), (2, -0.3), (5, 1.0)])
def test_a_joint_at_constant_speed_needs_the_viscous_and_coulomb_torque_more(
    joint: int, speed_rad_s: float
) -> None:
    friction = FaultConfig(joint_friction_nm=COULOMB_NM, joint_viscous_nm_s=VISCOUS_NM_S)
    extra_nm = torque_to_hold_speed_nm(friction, joint, speed_rad_s) - torque_to_hold_speed_nm(
        FaultConfig(), joint, speed_rad_s
    )
    expected = VISCOUS_NM_S[joint] * speed_rad_s + np.sign(speed_rad_s) * COULOMB_NM[joint]
    assert extra_nm == pytest.approx(expected, rel=0.01)


def test_a_joint_at_rest_holds_against_a_torque_below_its_coulomb_friction() -> None:
    """Stiction: MuJoCo's friction loss holds the joint up to the friction torque."""
    model, data = arm(FaultConfig(joint_friction_nm=5.0))
    data.qfrc_applied[5] = 4.0
    for _ in range(500):
        mujoco.mj_step(model, data)
    held_rad = abs(float(data.qpos[5]))
    data.qfrc_applied[5] = 6.0
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert held_rad < 1e-4 < 1e-2 < abs(float(data.qpos[5]))


def test_a_list_of_another_length_than_the_arms_joints_names_its_key() -> None:
    spec, _ = load_arm_spec(None, "flange")
    with pytest.raises(ConfigError, match=r"faults\.joint_viscous_nm_s: 2 values .* 6 joints"):
        add_joint_friction(spec, FaultConfig(joint_viscous_nm_s=[1.0, 2.0]), TIMESTEP_S)


def test_a_controller_that_compensates_friction_leaves_the_compiled_sweep_to_python() -> None:
    """The compiled sweep has no friction term: the controller offers it no steady step."""
    state = RobotState(0.0, np.zeros(6), np.zeros(6), np.zeros(6))
    dyn = ArmDynamics(np.eye(6), np.zeros(6), np.zeros(3), np.eye(3), np.eye(6), np.zeros(6))

    def steady(keys: list[str]) -> bool:
        controller = HybridController(
            load_config(None, keys).control, ToolModel.from_config(ToolConfig()),
            np.full(6, 100.0), np.zeros(6), 0.001,
        )  # fmt: skip
        controller.contact_kinematics(state, dyn, 0.0)  # S placed at the load 0
        return controller.steady_step(0.0) is not None

    assert steady([])
    assert not steady(["control.friction_comp_nm=2"])
    assert not steady(["control.disturbance_observer_hz=20"])


def test_the_model_feeds_forward_coulomb_and_viscous_torque_at_speed() -> None:
    compensation = FrictionCompensation(np.array([3.0]), np.array([2.0]), 0.0, 0.002)
    assert compensation.feedforward_nm(np.array([-0.5])) == pytest.approx([-3.0 - 1.0])


def test_the_momentum_observer_finds_a_constant_friction_torque_at_its_bandwidth() -> None:
    """A 1-DoF joint (inertia 2 kg m^2) pushed by 5 N m against 3 N m of friction: after five
    time constants of a 10 Hz observer its feedback is within 1 % of the friction's."""
    dt_s, inertia, friction_nm, push_nm = 0.001, np.array([[2.0]]), -3.0, 5.0
    observer = FrictionCompensation(np.zeros(1), np.zeros(1), 10.0, dt_s)
    qdot, applied = np.zeros(1), np.zeros(1)
    for _ in range(round(5.0 / (2.0 * np.pi * 10.0) / dt_s)):
        feedback = observer.torque_nm(inertia, np.zeros(1), qdot, qdot, applied, np.zeros(1))
        applied = push_nm + feedback
        qdot = qdot + (applied + friction_nm) / inertia[0, 0] * dt_s
    assert -feedback[0] == pytest.approx(friction_nm, rel=0.01)


@pytest.mark.parametrize(("assumed_steps", "within_nm"), [(1, 0.05), (0, None)])
def test_behind_a_one_step_actuation_delay_the_observer_that_assumes_it_finds_the_friction(
    assumed_steps: int, within_nm: float | None
) -> None:
    """A 1-DoF joint (2 kg m^2) pushed by 50 N m at 2 Hz, each torque reaching it one step
    after it is sent, against 3 N m of friction: a 10 Hz observer that assumes the delay
    finds the friction; one that does not sees each change of the push as a disturbance."""
    dt_s, inertia, friction_nm = 0.002, np.array([[2.0]]), -3.0
    observer = MomentumObserver(1, 10.0, dt_s, assumed_steps)
    qdot, sent = np.zeros(1), [np.zeros(1), np.zeros(1)]  # the torques sent, oldest first
    errors = []
    for k in range(500):
        residual = observer(inertia, np.zeros(1), qdot, sent[-1], np.zeros(1))
        errors.append(abs(residual[0] - friction_nm))
        sent = [sent[-1], np.array([50.0 * np.sin(2.0 * np.pi * 2.0 * k * dt_s)])]
        qdot = qdot + (sent[0] + friction_nm) / inertia[0, 0] * dt_s  # the one sent before
    late_error_nm = max(errors[250:])
    if within_nm is not None:
        assert late_error_nm < within_nm
    else:
        assert late_error_nm > 0.5


def test_the_feed_forward_at_a_reference_rate_frees_a_joint_that_coulomb_friction_holds() -> None:
    """A 0.5 N m push alone leaves a joint with 5 N m of friction at rest; with the model's
    feed-forward at a reference rate of 0.05 rad/s added (5 N m tanh(5)) it turns."""
    compensation = FrictionCompensation(np.full(6, 5.0), np.zeros(6), 0.0, TIMESTEP_S)
    feedforward_nm = compensation.feedforward_nm(np.array([0.0, 0, 0, 0, 0, 0.05]))[5]
    turned_rad = []
    for extra_nm in (0.0, feedforward_nm):
        model, data = arm(FaultConfig(joint_friction_nm=5.0))
        data.qfrc_applied[5] = 0.5 + extra_nm
        for _ in range(500):
            mujoco.mj_step(model, data)
        turned_rad.append(abs(float(data.qpos[5])))
    assert turned_rad[0] < 1e-4 < 1e-2 < turned_rad[1]


def _feedforward_rates(
    keys: list[str], set_points_n: list[float], sensed_n: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The reference joint rates the friction feed-forward is given on the last of hybrid steps
    at ``set_points_n`` (one per 2 ms control step), ``sensed_n`` the normal force sensed, and
    the tool Jacobian of S there."""
    dt_s = 0.002
    state = RobotState(0.0, np.zeros(6), np.zeros(6), np.zeros(6))
    dyn = ArmDynamics(np.eye(6), np.zeros(6), np.zeros(3), np.eye(3), np.eye(6), np.zeros(6))
    controller = HybridController(
        load_config(None, ["control.friction_comp_nm=2", *keys]).control,
        ToolModel.from_config(ToolConfig()), np.full(6, 100.0), np.zeros(6), dt_s,
    )  # fmt: skip
    given: list[np.ndarray] = []
    feedforward_nm = controller.friction.feedforward_nm

    def spy(qdot_rad_s: np.ndarray) -> np.ndarray:
        given.append(qdot_rad_s)
        return feedforward_nm(qdot_rad_s)

    controller.friction.feedforward_nm = spy  # type: ignore[method-assign]
    target = MotionTarget(np.zeros(3), np.zeros(3), np.zeros(3), np.eye(3))
    for force_n in set_points_n:
        kin = controller.contact_kinematics(state, dyn, force_n)
        wrench_S = np.array([0.0, 0.0, sensed_n, 0.0, 0.0, 0.0])
        controller.torque(state, dyn, kin, target, wrench_S, force_n)
    return given[-1], kin.J_tool


def test_the_force_axis_is_fed_forward_at_the_rate_the_ramp_squashes_the_pad() -> None:
    # 0.3 N more in 2 ms on a 3000 N/m pad: the flange closes in at 0.05 m/s along tool z.
    rates, J_tool = _feedforward_rates(["control.friction_force_axis=ramp"], [10.0, 10.3], 10.3)
    pad_n_m = ToolConfig().pad_stiffness_n_m
    assert J_tool @ rates == pytest.approx([0, 0, 0.3 / 0.002 / pad_n_m, 0, 0, 0], abs=1e-12)


def test_by_default_the_force_axis_has_no_reference_rate() -> None:
    rates, _ = _feedforward_rates([], [10.0, 10.3])
    assert rates == pytest.approx(np.zeros(6), abs=1e-15)


def test_the_force_loop_asks_for_its_drive_over_its_damping() -> None:
    # 2 N short of a steady 10 N set point: 0.3 m/s^2 per N over a 20 /s damping, 0.03 m/s.
    keys = ["control.friction_force_axis=loop", "control.force_kp=0.3", "control.force_kd=20"]
    rates, J_tool = _feedforward_rates(keys, [10.0, 10.0], 8.0)
    assert J_tool @ rates == pytest.approx([0, 0, 0.3 * 2.0 / 20.0, 0, 0, 0], abs=1e-12)


def test_the_reference_rates_where_the_jacobian_lost_rank_are_numpys_least_squares() -> None:
    """A tool Jacobian with a joint that moves nothing and two rows of one direction: the
    Cholesky solve of ``least_norm_solution`` has no answer, and NumPy's SVD gives the
    least-norm rates of the motion that can be made."""
    J_tool = np.eye(6)
    J_tool[:, 5] = 0.0
    J_tool[5, :] = 0.0
    kin = PointKinematics(np.zeros(3), np.eye(3), J_tool, np.zeros(6), np.zeros(6))
    v_0 = np.array([0.1, -0.2, 0.05])
    target = MotionTarget(np.zeros(3), v_0, np.zeros(3), np.eye(3))
    rates = _reference_joint_rates(kin, target, hybrid=False)
    np.testing.assert_allclose(rates, [0.1, -0.2, 0.05, 0.0, 0.0, 0.0], atol=1e-12)
