"""The supervisor's phases and safety answers, driven by synthetic observations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cabclean.config import RegionConfig, SafetyConfig, TaskConfig
from cabclean.planning.free_motion import MIN_MOVE_S, rotation_angle_rad
from cabclean.planning.raster import plan_for_task
from cabclean.planning.supervisor import (
    ABORT_RELEASE_M,
    ArmLimits,
    Command,
    Observation,
    Phase,
    Supervisor,
    Turn,
    deeper_for_top_m,
    facing_orientation,
    pad_top_m,
)
from cabclean.prior import PriorKnowledge, ReferencePlane, vertical_plane

DT = 0.001
PAD_M = 0.1  # the pad's side
TASK = TaskConfig(region=RegionConfig(u_min_m=0.4, u_max_m=0.8, v_min_m=1.0, v_max_m=1.2))
PRIOR = PriorKnowledge(vertical_plane(), TASK.region, wash_line_m=2.0, nearest_depth_m=0.0)
JOINT_RANGE = np.array([[-6.0, 6.0]] * 6)
TORQUE_LIMIT = np.array([330.0, 330.0, 150.0, 56.0, 56.0, 56.0])
ARM = ArmLimits(("shoulder", "upper", "elbow", "wrist_1", "wrist_2", "wrist_3"), 3.0)


def _observation(t_s: float, force_n: float, p_0: np.ndarray, tangential_n: float = 0.0):
    wrench = np.array([tangential_n, 0.0, force_n, 0.0, 0.0, 0.0])
    return Observation(
        t_s, p_0, facing_orientation(PRIOR.plane), wrench, wrench[:3], 0.0, False, np.zeros(6),
        np.zeros(6), JOINT_RANGE, np.zeros(6), TORQUE_LIMIT,
    )  # fmt: skip


def _sweeping_from(prior: PriorKnowledge, p_0: np.ndarray) -> tuple[Supervisor, float]:
    """A supervisor driven through move, approach and contact into the sweep, the tool at p_0."""
    supervisor = Supervisor(prior, plan_for_task(TASK, 0.1), TASK, SafetyConfig(), ARM, PAD_M)
    t, force = 0.0, 0.0
    while supervisor.phase != Phase.SWEEP and supervisor.abort_reason is None:
        command = supervisor.step(_observation(t, force, p_0))
        if command.phase in (Phase.APPROACH, Phase.CONTACT) and t > 1.0:
            force = min(force + 0.2, TASK.force_n)  # the surface is reached: 200 N/s
        t += DT
    assert supervisor.phase == Phase.SWEEP, supervisor.abort_reason
    return supervisor, t


def _untared_run(
    load_S: np.ndarray, until_s: float, contact_S=None, rng=None
) -> tuple[Supervisor, list[Command]]:
    """A supervisor from its move into the approach's hold, its sensor untared: it reads
    ``load_S`` (tool axes; a bias, a payload's weight) until the approach zeroes it, and
    ``contact_S(t_s)`` on top (a force on the tool, None: free air); with ``rng`` a noise of
    1.3 N on the unfiltered force and a 36 ms dropout holding the reading at the approach's
    start. Ends at ``until_s`` or at a stop."""
    supervisor = Supervisor(PRIOR, plan_for_task(TASK, 0.1), TASK, SafetyConfig(), ARM, PAD_M)
    p_0, commands, offset_S, held = supervisor.p_start_0, [], load_S, None
    for k in range(int(until_s / DT)):
        t = k * DT
        force_S = offset_S + (np.zeros(3) if contact_S is None else contact_S(t))
        unfiltered_S = force_S + (0.0 if rng is None else rng.normal(0.0, 1.3, 3))
        if rng is not None and MIN_MOVE_S <= t < MIN_MOVE_S + 0.036:
            held = unfiltered_S if held is None else held
            unfiltered_S = held
        observation = _observation(t, float(force_S[2]), p_0, float(force_S[0]))
        observation = observation._replace(force_unfiltered_S=unfiltered_S)
        commands.append(supervisor.step(observation))
        offset_S = np.zeros(3) if commands[-1].tare else offset_S
        if supervisor.abort_reason is not None:
            break
    return supervisor, commands


# The weight of a 2 kg payload the tool model lacks, across the tool axis: over the sideways
# limit (17 N), under the force limit (30 N).
PAYLOAD_S = np.array([19.6, 0.0, 0.0])


def test_an_untared_load_and_noise_in_free_air_do_not_stop_the_approach() -> None:
    supervisor, commands = _untared_run(PAYLOAD_S, 1.0, rng=np.random.default_rng(1))
    assert supervisor.abort_reason is None
    assert commands[-1].phase == Phase.APPROACH and any(command.tare for command in commands)


def test_an_untared_bias_over_the_contact_threshold_is_no_contact() -> None:
    """The sensor reads 2.5 N along the tool axis in free air (a bias; the threshold 2 N): the
    approach holds, zeroes the sensor and moves on, finding no contact in it."""
    _, commands = _untared_run(np.array([0.0, 0.0, 2.5]), 1.5)
    assert any(command.tare for command in commands)
    assert Phase.CONTACT not in [command.phase for command in commands]
    assert commands[-1].phase == Phase.APPROACH


def test_a_contact_in_the_free_move_stops_it_at_once_whatever_the_untared_load() -> None:
    # 31 N against the load's direction: the sensor reads 11.4 N, under the limit, though the
    # tool has hit something with more than the limit.
    def contact_S(t_s: float) -> np.ndarray:
        return np.array([-31.0, 0.0, 0.0]) if t_s >= 0.2 else np.zeros(3)

    supervisor, commands = _untared_run(PAYLOAD_S, 1.0, contact_S)
    assert commands[-1].phase == Phase.ABORT and len(commands) == 201
    assert supervisor.abort_reason == (
        "a force of 31.0 N on the tool during a free move (limit 30.0 N)"
    )


def test_a_snag_in_the_approach_before_the_tare_stops_it_at_once() -> None:
    def contact_S(t_s: float) -> np.ndarray:
        return np.array([0.0, 18.0, 0.0]) if t_s >= MIN_MOVE_S + 0.1 else np.zeros(3)

    supervisor, commands = _untared_run(PAYLOAD_S, 1.0, contact_S)
    assert supervisor.stop is not None and supervisor.stop.phase == Phase.APPROACH
    assert not any(command.tare for command in commands)
    assert len(commands) == int((MIN_MOVE_S + 0.1) / DT) + 1
    assert (supervisor.abort_reason or "").startswith("sideways force 18.0 N above 17.0 N")


@pytest.fixture
def sweeping() -> tuple[Supervisor, float]:
    return _sweeping_from(PRIOR, np.array([0.0, 0.45, 1.15]))


def test_sweep_runs_hybrid_at_the_set_point(sweeping) -> None:
    supervisor, t = sweeping
    command = supervisor.step(_observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15])))
    assert command.phase == Phase.SWEEP
    assert command.force_n == pytest.approx(TASK.force_n)


def test_lost_contact_is_searched_for_along_the_normal_under_motion_control(sweeping) -> None:
    supervisor, t = sweeping
    p = np.array([0.01, 0.45, 1.15])
    first = supervisor.step(_observation(t, 0.0, p))
    later = supervisor.step(_observation(t + 0.1, 0.0, p))
    assert first.force_n is None and later.force_n is None
    advance_m = later.target.p_0[0] - first.target.p_0[0]
    assert advance_m == pytest.approx(TASK.approach_speed_m_s * 0.1, rel=1e-6)
    assert supervisor.contact_loss_events == 1


def test_reacquired_contact_ramps_the_set_point_up_from_the_measured_force(sweeping) -> None:
    supervisor, t = sweeping
    p = np.array([0.01, 0.45, 1.15])
    supervisor.step(_observation(t, 0.0, p))
    touch_n = TASK.contact_threshold_n + 1.0
    command = supervisor.step(_observation(t + 0.01, touch_n, p))
    assert command.force_n == pytest.approx(touch_n)
    settled = supervisor.step(_observation(t + 0.01 + TASK.force_ramp_s, TASK.force_n, p))
    assert settled.force_n == pytest.approx(TASK.force_n)


def test_a_search_longer_than_the_limit_aborts_with_its_reason(sweeping) -> None:
    supervisor, t = sweeping
    p = np.array([0.01, 0.45, 1.15])
    steps = int(SafetyConfig().contact_loss_s / DT) + 5
    for k in range(steps):
        supervisor.step(_observation(t + k * DT, 0.0, p))
    assert supervisor.phase == Phase.ABORT
    assert supervisor.abort_reason is not None and "contact lost" in supervisor.abort_reason


def test_a_sideways_load_counts_against_the_force_limit(sweeping) -> None:
    supervisor, t = sweeping
    supervisor.step(_observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]), 25.0))
    assert supervisor.phase == Phase.ABORT
    assert "above the limit" in (supervisor.abort_reason or "")


def test_the_limits_act_on_the_force_before_its_filter(sweeping) -> None:
    # The filtered wrench still reads 20 N; the unfiltered force is 31 N: the stop comes now.
    supervisor, t = sweeping
    observation = _observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]))
    supervisor.step(observation._replace(force_unfiltered_S=np.array([0.0, 0.0, 31.0])))
    assert supervisor.phase == Phase.ABORT
    assert supervisor.abort_reason == "force 31.0 N above the limit 30.0 N (F/T, unfiltered)"


def test_an_abort_first_lets_go_of_the_surface_along_the_tool_axis(sweeping) -> None:
    # The retract's target starts off the pad's face, back along the tool axis, at once: the
    # motion loop pulls the pad off rather than easing it off along the line's gentle start.
    supervisor, t = sweeping
    p = np.array([0.0, 0.45, 1.15])
    observation = _observation(t, TASK.force_n, p)
    command = supervisor.step(observation._replace(force_unfiltered_S=np.array([0.0, 0.0, 31.0])))
    assert command.phase == Phase.ABORT and command.force_n is None
    back_m = (p - command.target.p_0) @ observation.R_0S[:, 2]
    assert back_m == pytest.approx(ABORT_RELEASE_M, rel=1e-9)
    assert np.linalg.norm(p - command.target.p_0) == pytest.approx(ABORT_RELEASE_M, rel=1e-6)


def test_a_force_under_the_limit_does_not_abort(sweeping) -> None:
    supervisor, t = sweeping
    force_n = np.minimum(np.linspace(20.0, 30.0, 250), 29.9)  # 40 N/s up to just under 30 N
    for k, f in enumerate(force_n):
        supervisor.step(_observation(t + k * DT, float(f), np.array([0.0, 0.45, 1.15])))
    assert supervisor.phase == Phase.SWEEP


def test_the_wash_line_is_a_height_on_a_plane_that_leans_back() -> None:
    # A patch plane leaning back 30 deg with its origin 1.5 m up: plane v = 0.5 m lies
    # 1.5 + 0.5 cos 30 = 1.933 m up, under the 2 m wash line; v = 0.6 m lies 2.020 m up, over
    # it, though v itself is far below 2 m.
    lean = np.radians(30.0)
    up_the_plane = np.array([-np.sin(lean), 0.0, np.cos(lean)])  # leans away from the robot (+x)
    normal = np.array([np.cos(lean), 0.0, np.sin(lean)])
    plane = ReferencePlane(
        np.array([0.0, 0.0, 1.5]), np.column_stack([[0, 1, 0], up_the_plane, normal])
    )
    region = RegionConfig(u_min_m=-0.3, u_max_m=0.3, v_min_m=0.2, v_max_m=0.8)
    prior = PriorKnowledge(plane, region, wash_line_m=2.0, nearest_depth_m=0.0)
    under = plane.to_world(0.0, 0.5)
    supervisor, t = _sweeping_from(prior, under)
    supervisor.step(_observation(t, TASK.force_n, under))
    assert supervisor.phase == Phase.SWEEP
    supervisor.step(_observation(t + DT, TASK.force_n, plane.to_world(0.0, 0.6)))
    # The pad faces the cab's vertical plane here: its upper edge is 0.05 m above S.
    assert supervisor.abort_reason == (
        "the pad's upper edge crossed the wash line at a height of 2.070 m (line 2.000 m)"
    )


def test_the_pads_upper_edge_over_the_wash_line_stops_with_the_centre_under_it() -> None:
    # S at 1.16 m, under a 1.19 m line; the pad faces the plane with its x axis down the plane,
    # so its face's upper corners lie half a pad, 0.05 m, above S: at 1.21 m, over the line.
    prior = PriorKnowledge(vertical_plane(), TASK.region, wash_line_m=1.19, nearest_depth_m=0.0)
    supervisor = Supervisor(prior, plan_for_task(TASK, PAD_M), TASK, SafetyConfig(), ARM, PAD_M)
    t, force, p_0 = 0.0, 0.0, np.array([0.0, 0.45, 1.16])
    while supervisor.abort_reason is None and t < 3.0:
        command = supervisor.step(_observation(t, force, p_0))
        if command.phase in (Phase.APPROACH, Phase.CONTACT) and t > 1.0:
            force = min(force + 0.2, TASK.force_n)
        t += DT
    assert supervisor.abort_reason == (
        "the pad's upper edge crossed the wash line at a height of 1.210 m (line 1.190 m)"
    )


def test_the_pads_upper_edge_follows_its_tilt() -> None:
    # A pad turned 45 deg about its axis lifts a corner sqrt(2) x half a pad above S; tilted
    # 90 deg back (its face up) its corners lie level with S.
    p_0S = np.array([0.0, 0.0, 1.0])
    x, y, z = np.eye(3)
    turned = np.column_stack([(x - z) / np.sqrt(2), (x + z) / np.sqrt(2), -y])  # z along -y
    face_up = np.column_stack([x, y, z])
    assert pad_top_m(p_0S, np.ascontiguousarray(turned), 0.05) == pytest.approx(
        1.0 + 0.05 * np.sqrt(2)
    )
    assert pad_top_m(p_0S, face_up, 0.05) == pytest.approx(1.0)


LEAN = np.radians(12.0)
ACROSS = np.radians(4.0)
# The coarse shape under the first vertex: leaning back 12 deg (its normal, into the surface
# along +x, points down; in the vertical plane x-z it is 12 deg off x) and turned across, +y.
SHAPE_NORMAL = np.array([np.cos(LEAN), np.sin(ACROSS), -np.sin(LEAN)])
SHAPE_NORMAL /= np.linalg.norm(SHAPE_NORMAL)


def _approach_orientation(facing: str) -> np.ndarray:
    """The target orientation of the first approach step, the prior knowing SHAPE_NORMAL."""
    task = TASK.model_copy(update={"approach_facing": facing})
    prior = PriorKnowledge(vertical_plane(), TASK.region, 2.0, 0.0, start_normal_0=SHAPE_NORMAL)
    supervisor = Supervisor(prior, plan_for_task(task, PAD_M), task, SafetyConfig(), ARM, PAD_M)
    t = 0.0
    while True:
        command = supervisor.step(_observation(t, 0.0, supervisor.p_start_0))
        if command.phase == Phase.APPROACH:
            return command.target.R_0
        t += DT


def test_by_default_the_approach_faces_the_plane_whatever_the_shape() -> None:
    R_0 = _approach_orientation("plane")
    assert np.allclose(R_0, facing_orientation(vertical_plane()), atol=1e-12)


def test_the_approach_faces_the_coarse_lean_level_across() -> None:
    # Only the lean: the tool axis leans 12 deg back from the plane's normal in the vertical
    # plane through it, and the tool's y stays level, along the plane's u (world y).
    R_0 = _approach_orientation("lean")
    assert np.allclose(R_0[:, 2], [np.cos(LEAN), 0.0, -np.sin(LEAN)], atol=1e-12)
    assert np.allclose(R_0[:, 1], [0.0, 1.0, 0.0], atol=1e-12)
    assert np.allclose(R_0.T @ R_0, np.eye(3), atol=1e-12)


def test_the_approach_faces_the_whole_coarse_normal() -> None:
    R_0 = _approach_orientation("normal")
    assert np.allclose(R_0[:, 2], SHAPE_NORMAL, atol=1e-12)
    assert np.linalg.det(R_0) == pytest.approx(1.0, abs=1e-12)


def test_a_pad_turned_for_the_approach_starts_deeper_so_its_corner_stays_at_its_height() -> None:
    # On a plane leaning back 12 deg, a pad turned 4 deg across (about the line up the plane)
    # lifts a corner; the approach starts deeper along n by as much as brings that corner back
    # to where the plan put it.
    R_plan, plane_normal = _facing_a_lean(LEAN)
    axis = -R_plan[:, 0]  # up the plane
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    turn = np.eye(3) + np.sin(ACROSS) * K + (1.0 - np.cos(ACROSS)) * K @ K
    R_turned = np.ascontiguousarray(turn @ R_plan)
    p_0S = np.array([0.0, 0.0, 1.9])
    deeper_m = deeper_for_top_m(R_plan, R_turned, plane_normal, 0.05)
    assert pad_top_m(p_0S, R_turned, 0.05) > pad_top_m(p_0S, R_plan, 0.05)
    moved_0 = p_0S + deeper_m * plane_normal
    assert pad_top_m(moved_0, R_turned, 0.05) == pytest.approx(pad_top_m(p_0S, R_plan, 0.05))


def _facing_a_lean(lean_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """The tool axes facing a plane leaning back ``lean_rad`` (x down it), and its normal."""
    normal = np.array([np.cos(lean_rad), 0.0, -np.sin(lean_rad)])
    up_the_plane = np.array([np.sin(lean_rad), 0.0, np.cos(lean_rad)])
    return np.column_stack([-up_the_plane, [0.0, 1.0, 0.0], normal]), normal


def test_a_pad_turned_lower_starts_where_planned() -> None:
    # Facing a 20 deg lean rather than the plane's 12: its upper corners lie lower.
    R_plan, normal = _facing_a_lean(LEAN)
    R_further, _ = _facing_a_lean(np.radians(20.0))
    assert deeper_for_top_m(R_plan, R_further, normal, 0.05) == 0.0


def test_on_an_upright_plane_the_approach_starts_where_planned() -> None:
    # Depth along a level normal does not change S's height: no depth brings a corner down.
    R_plan = facing_orientation(vertical_plane())
    c, s = np.cos(np.radians(45.0)), np.sin(np.radians(45.0))
    R_turned = np.ascontiguousarray(R_plan @ np.array([[c, -s, 0.0], [s, c, 0.0], [0, 0, 1]]))
    assert pad_top_m(np.zeros(3), R_turned, 0.05) > pad_top_m(np.zeros(3), R_plan, 0.05)
    assert deeper_for_top_m(R_plan, R_turned, np.array([1.0, 0.0, 0.0]), 0.05) == 0.0


def test_crossing_the_wash_line_aborts(sweeping) -> None:
    supervisor, t = sweeping
    supervisor.step(_observation(t, TASK.force_n, np.array([0.0, 0.45, 2.05])))
    assert supervisor.abort_reason is not None and "wash line" in supervisor.abort_reason


def test_a_joint_at_its_limit_is_named_in_the_stop(sweeping) -> None:
    supervisor, t = sweeping
    q_rad = np.zeros(6)
    q_rad[4] = 5.99  # 0.01 rad from the end of wrist_2's range
    observation = _observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]))
    supervisor.step(observation._replace(q_rad=q_rad))
    assert (
        supervisor.abort_reason
        == "joint wrist_2 at its position limit (5.990 rad in [-6.000, 6.000])"
    )


def test_a_joint_faster_than_the_speed_limit_stops_the_trial(sweeping) -> None:
    supervisor, t = sweeping
    qdot_rad_s = np.array([0.0, 0.0, -3.5, 0.0, 0.0, 0.0])
    observation = _observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]))
    supervisor.step(observation._replace(qdot_rad_s=qdot_rad_s))
    assert supervisor.phase == Phase.ABORT
    assert supervisor.abort_reason == (
        "joint elbow at 3.50 rad/s, above robot.max_joint_speed_rad_s = 3.0"
    )


def test_a_sensor_stale_past_its_limit_stops_with_how_long(sweeping) -> None:
    supervisor, t = sweeping
    observation = _observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]))
    stale_s = SafetyConfig().sensor_stale_s + 0.001
    supervisor.step(observation._replace(sensor_stale_s=stale_s))
    assert supervisor.abort_reason == f"no fresh F/T sensor data for {stale_s:.3f} s"


def test_torques_saturated_past_the_limit_stop_the_trial(sweeping) -> None:
    supervisor, t = sweeping
    observation = _observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]))
    steps = round(0.05 / DT)  # SATURATION_LIMIT_S is reached, not yet passed
    for k in range(steps):
        supervisor.step(observation._replace(t_s=t + k * DT, saturated=True))
    assert supervisor.phase == Phase.SWEEP
    tau_nm = np.array([10.0, 20.0, 30.0, 56.0, 5.0, 5.0])  # wrist_1 held at its limit
    supervisor.step(observation._replace(t_s=t + steps * DT, saturated=True, tau_nm=tau_nm))
    assert supervisor.abort_reason == (
        f"joint torques at their limits for {(steps + 1) * DT:.3f} s (wrist_1 at 56.0 N m of "
        "56.0 N m)"
    )


def test_a_force_limit_crossed_with_the_torques_pinned_is_named_as_the_saturation(
    sweeping,
) -> None:
    # Two steps at their limits, far under SATURATION_LIMIT_S, and then a snag's 23 N sideways:
    # the arm had already lost control of the force, so the stop names the torques.
    supervisor, t = sweeping
    observation = _observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]))
    tau_nm = np.array([10.0, 20.0, 30.0, 5.0, -56.0, 5.0])
    supervisor.step(observation._replace(saturated=True, tau_nm=tau_nm))
    assert supervisor.phase == Phase.SWEEP
    snag = observation._replace(
        t_s=t + DT, saturated=True, tau_nm=tau_nm, force_unfiltered_S=np.array([23.3, 0.0, 15.0])
    )
    supervisor.step(snag)
    assert supervisor.abort_reason == (
        f"joint torques at their limits for {2 * DT:.3f} s (wrist_2 at -56.0 N m of 56.0 N m); "
        "the force then 23.3 N (F/T, unfiltered)"
    )


def test_a_snag_with_the_torques_within_their_limits_is_named_as_the_snag(sweeping) -> None:
    supervisor, t = sweeping
    observation = _observation(t, TASK.force_n, np.array([0.0, 0.45, 1.15]))
    supervisor.step(observation._replace(force_unfiltered_S=np.array([23.3, 0.0, 15.0])))
    assert supervisor.abort_reason == (
        "sideways force 23.3 N above 17.0 N (F/T, unfiltered) (the pad snagged)"
    )


def test_leaving_the_region_past_its_margin_names_where(sweeping) -> None:
    supervisor, t = sweeping
    u_m = TASK.region.u_max_m + SafetyConfig().region_margin_m + 0.002  # (u, v) = (y, z) here
    supervisor.step(_observation(t, TASK.force_n, np.array([0.0, u_m, 1.15])))
    assert supervisor.abort_reason == f"left the region at (u, v) = ({u_m:.3f}, 1.150) m"


def test_the_first_limit_broken_in_the_checks_order_is_the_reason(sweeping) -> None:
    # Over the force limit and at a joint limit at once: the force, checked first, is named.
    supervisor, t = sweeping
    q_rad = np.zeros(6)
    q_rad[0] = 6.0
    observation = _observation(t, 31.0, np.array([0.0, 0.45, 1.15]))
    supervisor.step(observation._replace(q_rad=q_rad))
    assert supervisor.abort_reason == "force 31.0 N above the limit 30.0 N (F/T, unfiltered)"


def test_a_turn_goes_its_share_of_the_angle_about_one_axis() -> None:
    """From R_a at 0 to R_b at 1; at any share, the turn from R_a is that share of the whole
    angle, and the rest of the way to R_b the rest of it (one fixed axis)."""
    R_a = Rotation.from_rotvec([0.3, -0.2, 0.1]).as_matrix()
    R_b = Rotation.from_rotvec([-0.4, 0.5, 0.9]).as_matrix()
    turn = Turn(R_a, R_b)
    whole_rad = rotation_angle_rad(R_a, R_b)
    assert np.allclose(turn.at(0.0), R_a, atol=1e-12) and np.allclose(turn.at(1.0), R_b, atol=1e-12)
    for share in (0.25, 0.6):
        R = turn.at(share)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert rotation_angle_rad(R_a, R) == pytest.approx(share * whole_rad, abs=1e-9)
        assert rotation_angle_rad(R, R_b) == pytest.approx((1 - share) * whole_rad, abs=1e-9)


def test_a_turn_between_orientations_a_rounding_apart_is_none() -> None:
    """Their antisymmetric part can be exactly zero while the angle from the trace is not:
    the turn is R_b at once, never a rotation of no number."""
    R_a, R_b = np.eye(3), np.eye(3)
    R_b[2, 2] = 1.0 - 1e-12  # the trace off by as little: an angle of 1e-6 rad, no axis
    turn = Turn(R_a, R_b)
    assert turn.angle_rad >= 1e-9
    assert np.array_equal(turn.at(0.5), R_b)
