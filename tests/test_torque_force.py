"""The pad's normal force from the joint torques, and its check against the F/T sensor's
(``control.torque_force``, ``safety.force_disagreement_factor``)."""

from __future__ import annotations

import numpy as np
import pytest

from cabclean.config import SafetyConfig
from cabclean.control.friction import FrictionCompensation
from cabclean.control.torque_force import PARTING_HZ, SETTLE_S, ForceAgreement, TorqueForce
from cabclean.planning.raster import plan_for_task
from cabclean.planning.recovery import Stop, recoverable
from cabclean.planning.supervisor import Phase, Supervisor
from cabclean.stop_reasons import stop_kind
from tests.test_supervisor import ARM, DT, PAD_M, PRIOR, TASK, _observation

LIMIT_FACTOR = 0.2


def _no_friction(n_joints: int) -> FrictionCompensation:
    return FrictionCompensation(np.zeros(n_joints), np.zeros(n_joints), 0.0, DT)


@pytest.mark.parametrize("n_joints", [6, 7])
def test_a_pad_wrench_held_at_rest_is_found_from_the_torques_that_hold_it(n_joints: int) -> None:
    """An arm at rest whose torques balance gravity and a wrench the pad applies (the surface
    pushes back with its opposite, ``J^T (-w)``): after ten of the observer's time constants
    the torques' normal force is the wrench's z within 0.1 %, on a redundant arm too."""
    rng = np.random.default_rng(3)
    J_tool = rng.normal(size=(6, n_joints))
    A = rng.normal(size=(n_joints, n_joints))
    M, gravity_nm = A @ A.T + n_joints * np.eye(n_joints), rng.normal(size=n_joints) * 20.0
    pad_S = np.array([4.0, -2.0, 18.0, 0.3, -0.2, 0.05])
    held_nm = gravity_nm + J_tool.T @ pad_S
    estimate = TorqueForce(n_joints, _no_friction(n_joints), DT)
    for _ in range(80):  # 10 time constants of the 20 Hz observer
        difference_n = estimate(M, gravity_nm, np.zeros(n_joints), held_nm, J_tool, 18.0)
    assert estimate.force_n == pytest.approx(18.0, rel=1e-3)
    assert difference_n == pytest.approx(0.0, abs=0.02)


def test_the_friction_the_model_expects_is_not_read_as_a_contact() -> None:
    """A joint turning at a steady rate against the friction the controller's model expects,
    the torque that overcomes it applied: the torques imply no contact force."""
    coulomb_nm, viscous_nm_s, rate_rad_s = np.full(6, 8.0), np.full(6, 10.0), 0.2
    friction = FrictionCompensation(coulomb_nm, viscous_nm_s, 0.0, DT)
    qdot = np.full(6, rate_rad_s)
    overcome_nm = friction.feedforward_nm(qdot)
    estimate = TorqueForce(6, friction, DT)
    for _ in range(80):
        estimate(np.eye(6), np.zeros(6), qdot, overcome_nm, np.eye(6), 0.0)
    assert estimate.force_n == pytest.approx(0.0, abs=1e-6)


def _partings(differences_n: np.ndarray) -> np.ndarray:
    agreement = ForceAgreement(DT)
    return np.array([agreement(float(d)) for d in differences_n])


def test_a_drifting_sensor_parts_the_forces_at_the_drifts_rate() -> None:
    """The sensor drifting by 0.45 N/s from the settled stretch on (a static model error of
    3 N under it): the parting passes 0.2 x a 10 N set point when the drift has reached it,
    behind the low-pass's lag (its group delay, sqrt(2) / (2 pi f_c), about 1.1 s)."""
    t_s = np.arange(0.0, 12.0, DT)
    drift_n = 0.45 * np.maximum(t_s - SETTLE_S, 0.0)
    partings = np.nan_to_num(_partings(3.0 + drift_n))
    fired_s = t_s[np.argmax(np.abs(partings) > LIMIT_FACTOR * 10.0)]
    reached_s = SETTLE_S + LIMIT_FACTOR * 10.0 / 0.45
    lag_s = np.sqrt(2.0) / (2.0 * np.pi * PARTING_HZ)
    assert reached_s < fired_s < reached_s + 1.2 * lag_s


def test_a_static_model_error_and_frictions_jumps_within_the_margin_do_not_part() -> None:
    """A 5 N offset (a payload, the model's error) and joint friction's jumps of 2 N for
    0.3 s as the raster turns, every 4 s: the parting stays under half of 0.2 x 10 N."""
    t_s = np.arange(0.0, 30.0, DT)
    jumps_n = np.where((t_s - 2.0) % 4.0 < 0.3, 2.0, 0.0)
    partings = _partings(5.0 + jumps_n)
    assert np.isnan(partings[: round(SETTLE_S / DT) - 1]).all()  # still settling
    assert np.nanmax(np.abs(partings)) < 0.5 * LIMIT_FACTOR * 10.0


def _sweep_with_differences(difference_n, until_s: float) -> Supervisor:
    """A supervisor into its sweep and on until ``until_s``, the sensed force at the set
    point throughout and the torques' force ``difference_n(t)`` above it."""
    safety = SafetyConfig(force_disagreement_factor=LIMIT_FACTOR)
    supervisor = Supervisor(
        PRIOR, plan_for_task(TASK, 0.1), TASK, safety, ARM, PAD_M, agreement=ForceAgreement(DT)
    )
    t, force, p_0 = 0.0, 0.0, PRIOR.plane.to_world(0.5, 1.1, 0.0)
    while t < until_s and supervisor.abort_reason is None:
        observation = _observation(t, force, p_0)._replace(force_difference_n=difference_n(t))
        command = supervisor.step(observation)
        if command.phase in (Phase.APPROACH, Phase.CONTACT) and t > 1.0:
            force = min(force + 0.2, TASK.force_n)
        t += DT
    return supervisor


def test_a_drift_in_the_sweep_stops_it_with_a_documented_recoverable_reason() -> None:
    supervisor = _sweep_with_differences(lambda t: 2.0 + 2.0 * max(t - 4.0, 0.0), 20.0)
    assert supervisor.stop is not None and supervisor.stop.phase == Phase.SWEEP
    reason = supervisor.abort_reason
    assert reason is not None and stop_kind(reason) == "force sensor disagrees"
    assert recoverable(Stop(stop_kind(reason), "sweep", 0.1))


def test_forces_that_keep_their_settled_difference_do_not_stop_the_sweep() -> None:
    supervisor = _sweep_with_differences(lambda t: 4.0, 12.0)
    assert supervisor.phase == Phase.SWEEP and supervisor.abort_reason is None
