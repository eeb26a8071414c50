"""The first contact adapted to the stiffness felt (``task.adaptive_contact``, issue 32 item 4):
the felt stiffness, the approach, ramp and gains it gives, the shake's cut, and the controller's
gain share, on made-up signals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_supervisor import ARM, PAD_M, PRIOR, TASK, _observation

from cabclean.config import ControlConfig, SafetyConfig, TaskConfig, ToolConfig
from cabclean.control.hybrid import SIGMA_MOTION, HybridController, MotionTarget
from cabclean.control.tool import ToolModel
from cabclean.planning.first_contact import (
    GAIN_AT_CONTACT,
    LEAST_SHARE,
    MAX_RATIO,
    SHAKE_HOLD_S,
    SHAKE_MOMENT_NM,
    FirstContact,
)
from cabclean.planning.raster import plan_for_task
from cabclean.planning.supervisor import Phase, Supervisor, facing_orientation
from cabclean.robot import ArmDynamics, RobotState

PAD_N_M = 3000.0


def pressed(stiffness_n_m: float, travel_m: np.ndarray) -> FirstContact:
    """A first contact fed the force of a spring of ``stiffness_n_m`` met at travel 0."""
    first = FirstContact(PAD_N_M, contact_threshold_n=2.0)
    for x in travel_m:
        first.felt(stiffness_n_m * max(float(x), 0.0), float(x))
    return first


TRAVEL_M = np.linspace(-0.002, 0.001, 76)  # 40 um a step, as 0.04 m/s at 1 kHz


@pytest.mark.parametrize("times", [1.0, 0.5])
def test_a_surface_no_stiffer_than_the_pad_keeps_the_approach_and_the_ramp(times: float) -> None:
    first = pressed(times * PAD_N_M, TRAVEL_M)
    assert first.touched and first.ratio == 1.0
    assert first.speed_share == 1.0 and first.ramp_s(0.6) == 0.6


def test_a_surface_three_times_stiffer_slows_the_approach_and_lengthens_the_ramp() -> None:
    first = pressed(3.0 * PAD_N_M, TRAVEL_M)
    assert first.ratio == pytest.approx(3.0, rel=1e-6)
    assert first.speed_share == pytest.approx(1.0 / math.sqrt(3.0), rel=1e-6)
    assert first.ramp_s(0.6) == pytest.approx(0.6 * math.sqrt(3.0), rel=1e-6)


def test_a_surface_far_stiffer_counts_as_the_stiffest_the_ratio_allows() -> None:
    assert pressed(50.0 * PAD_N_M, TRAVEL_M).ratio == MAX_RATIO


def test_no_touch_before_the_force_passes_half_the_threshold() -> None:
    first = pressed(PAD_N_M, np.linspace(-0.002, 0.0003, 60))  # up to 0.9 N
    assert not first.touched and first.speed_share == 1.0


def test_the_gains_rise_from_half_over_the_ratio_to_the_whole() -> None:
    first = pressed(2.0 * PAD_N_M, TRAVEL_M)
    assert first.gain_share(0.0, 0.0, 0.0) == pytest.approx(GAIN_AT_CONTACT / 2.0, rel=1e-6)
    assert first.gain_share(1.0, 1.0, 0.0) == 1.0


def test_a_shake_halves_the_share_and_caps_it_for_the_rest_of_the_patch() -> None:
    first = pressed(PAD_N_M, TRAVEL_M)
    calm = first.gain_share(0.5, 0.5, 0.0)
    assert first.gain_share(0.5, 0.501, SHAKE_MOMENT_NM + 0.1) == pytest.approx(0.5 * calm)
    assert first.gain_share(1.0, 2.0, 0.0) == first.ceiling == pytest.approx(0.5 * calm)


def test_a_shake_cuts_at_most_once_a_hold_and_never_below_the_least_share() -> None:
    first = pressed(PAD_N_M, TRAVEL_M)
    shaking = SHAKE_MOMENT_NM + 0.1
    once = first.gain_share(1.0, 0.0, shaking)
    assert first.gain_share(1.0, 0.5 * SHAKE_HOLD_S, shaking) == once == 0.5
    for k in range(1, 10):
        first.gain_share(1.0, k * SHAKE_HOLD_S, shaking)
    assert first.ceiling == LEAST_SHARE


def contact_commands(task: TaskConfig, moment_nm: float = 0.0) -> list:
    """The commands of a supervisor driven into its sweep: in the approach the force of a
    spring softer than the pad met 1 cm past its start (along n, world x), in contact the set
    point it asks for, with a moment ``moment_nm`` about tool x; and its first sweep step."""
    supervisor = Supervisor(
        PRIOR, plan_for_task(task, 0.1), task, SafetyConfig(), ARM, PAD_M, pad_stiffness_n_m=PAD_N_M
    )  # fmt: skip
    surface_m = supervisor.p_start_0[0] + 0.01
    p_0, t, force, commands = np.array([0.0, 0.45, 1.15]), 0.0, 0.0, []
    while supervisor.phase != Phase.SWEEP:
        observation = _observation(t, force, p_0)
        if supervisor.phase == Phase.CONTACT:
            wrench = observation.wrench_S.copy()
            wrench[3] = moment_nm
            observation = observation._replace(wrench_S=wrench)
        commands.append(supervisor.step(observation))
        if commands[-1].phase == Phase.APPROACH:
            force = 0.8 * PAD_N_M * max(commands[-1].target.p_0[0] - surface_m, 0.0)
        elif commands[-1].force_n is not None:
            force = commands[-1].force_n
        t += 0.001
    commands.append(supervisor.step(_observation(t, task.force_n, p_0)))
    assert commands[-1].phase == Phase.SWEEP
    return commands


def test_without_adaptive_contact_every_command_keeps_the_whole_gains() -> None:
    assert all(command.gain_share == 1.0 for command in contact_commands(TASK))


def test_adaptive_contact_schedules_the_gains_through_the_transition() -> None:
    commands = contact_commands(TASK.model_copy(update={"adaptive_contact": True}))
    shares = [command.gain_share for command in commands if command.phase == Phase.CONTACT]
    assert shares[0] == pytest.approx(GAIN_AT_CONTACT, abs=1e-3)
    assert np.all(np.diff(shares) >= 0.0) and shares[-1] == pytest.approx(1.0, abs=1e-4)
    assert commands[-1].gain_share == 1.0


def test_a_shake_in_the_transition_carries_its_cut_into_the_sweep() -> None:
    task = TASK.model_copy(update={"adaptive_contact": True})
    commands = contact_commands(task, moment_nm=SHAKE_MOMENT_NM + 0.1)
    assert commands[-1].gain_share == LEAST_SHARE


TOOL_M = np.array([0.0, 0.45, 1.15])


def approach_speeds(task: TaskConfig, touch_at: int | None) -> list[float]:
    """The approach's commanded speeds from its first moving step, the sensor reading 1.5 N
    (a touch: over half the 2 N threshold, under it) from the ``touch_at``-th on."""
    supervisor = Supervisor(
        PRIOR, plan_for_task(task, 0.1), task, SafetyConfig(), ARM, PAD_M, pad_stiffness_n_m=PAD_N_M
    )  # fmt: skip
    t, speeds, force = 0.0, [], 0.0
    while len(speeds) < 150:
        command = supervisor.step(_observation(t, force, TOOL_M))
        if command.phase == Phase.APPROACH and command.target.v_0[0] > 0:
            speeds.append(float(np.linalg.norm(command.target.v_0)))
            force = 1.5 if touch_at is not None and len(speeds) >= touch_at else 0.0
        t += 0.001
    return speeds


def test_a_touch_in_the_approachs_ramp_never_speeds_it_up() -> None:
    task = TASK.model_copy(update={"adaptive_contact": True})
    touched, untouched = approach_speeds(task, 40), approach_speeds(task, None)
    assert untouched[40] < 0.5 * task.approach_speed_m_s  # the ramp still rising
    assert np.all(np.array(touched) <= np.array(untouched) + 1e-12)


def test_the_gain_share_scales_the_force_and_moment_loops_and_the_compiled_sweeps_too() -> None:
    controller = HybridController(
        ControlConfig(), ToolModel.from_config(ToolConfig()), np.full(6, 1e6), np.zeros(6), 0.001
    )
    state = RobotState(0.0, np.zeros(6), np.zeros(6), np.zeros(6))
    dyn = ArmDynamics(np.eye(6), np.zeros(6), np.zeros(3), np.eye(3), np.eye(6), np.zeros(6))
    kin = controller.contact_kinematics(state, dyn, 10.0)
    whole = controller.sweep_state().gains
    wrench_S = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    aim = MotionTarget(kin.p_0, np.zeros(3), np.zeros(3), facing_orientation(PRIOR.plane))
    controller.torque(state, dyn, kin, aim, wrench_S, 10.0, None, 0.25)
    shared = controller.sweep_state().gains
    axes = SIGMA_MOTION + (1.0 - SIGMA_MOTION) * 0.25
    assert np.array_equal(shared.kp, whole.kp * axes)
    assert np.array_equal(shared.ki_dt, whole.ki_dt * axes)
    assert np.array_equal(shared.kd, whole.kd)
    controller.torque(state, dyn, kin, aim, wrench_S, 10.0, None, 1.0)
    assert np.array_equal(controller.sweep_state().gains.kp, whole.kp)
