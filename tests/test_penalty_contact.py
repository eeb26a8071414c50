"""The cells' penalty contact (sim.penalty): its law on one ball, and the pad it makes on a plate
against the reference, the cells' contacts on their tangent planes (sim.cell_contact)."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from cabclean.config import SimConfig, load_config
from cabclean.planning.job import plan_job
from cabclean.planning.supervisor import Phase
from cabclean.sim.penalty import CellPenalty
from cabclean.sim.scene import build_cell
from cabclean.sim.surfaces import SURFACE_GEOM
from cabclean.sim.trial import TrialLoop

RADIUS_M = 0.008
SIM = SimConfig(cell_contact="penalty")
PLATE = [  # a flat plate, the robot told so: the pad pressed square on it
    "task.scope=patch",
    "surface.kind=plane",
    "prior.plan_radius_m=null",
    "prior.slope_deg=0",
    "output.images=false",
    "output.report=false",
]


def ball_over_flat_field() -> mujoco.MjModel:
    """A free ball over a flat heightfield turned 90 degrees about world y: its top (at its
    frame's origin, MuJoCo's elevations of a flat field being all 0) faces -x."""
    spec = mujoco.MjSpec()
    spec.add_hfield(name="field", size=[0.1, 0.1, 0.005, 0.05], nrow=11, ncol=11,
                    userdata=[0.0] * 121)  # fmt: skip
    spec.worldbody.add_geom(
        name=SURFACE_GEOM, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="field",
        quat=[np.sqrt(0.5), 0.0, -np.sqrt(0.5), 0.0], contype=0, conaffinity=0,
    )  # fmt: skip
    ball = spec.worldbody.add_body(name="ball")
    ball.add_freejoint()
    ball.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[RADIUS_M, 0, 0],
                  pos=[0.0, 0.0, 0.01], mass=0.01, contype=0, conaffinity=0)  # fmt: skip
    return spec.compile()


def pressed_ball(depth_m: float, velocity_0: list[float]) -> tuple[CellPenalty, mujoco.MjData]:
    """The ball ``depth_m`` into the field's top (x = 0), moving at ``velocity_0``, its penalty
    forces pressed."""
    model = ball_over_flat_field()
    data = mujoco.MjData(model)
    data.qpos[:3] = [-RADIUS_M + depth_m, 0.02, -0.01]  # the sphere's centre at z = 0
    data.qvel[:3] = velocity_0
    mujoco.mj_forward(model, data)
    penalty = CellPenalty(model, ["ball"], SURFACE_GEOM, 0.35, SIM, np.zeros(1, np.int64), 0)
    penalty.press(data)
    return penalty, data


def test_a_balls_normal_force_is_its_springs_and_dampers_along_the_way_out() -> None:
    penalty, data = pressed_ball(0.0005, [0.02, 0.0, 0.0])  # pressing on at 20 mm/s
    expected_n = SIM.penalty_stiffness_n_m * 0.0005 + SIM.penalty_damping_ns_m * 0.02
    assert penalty.normal_n[0] == pytest.approx(expected_n, rel=1e-9)
    assert data.xfrc_applied[1, 0] == pytest.approx(-expected_n, rel=1e-9)  # out is -x


def test_a_sliding_balls_friction_opposes_its_slide_and_nears_coulombs_as_it_speeds() -> None:
    slide = np.array([0.0, 1.0, -1.0]) / np.sqrt(2.0)
    share = []  # of mu F_n, at 0.1, 1 and 10 m/s
    for speed_m_s in (0.1, 1.0, 10.0):
        penalty, data = pressed_ball(0.0005, list(speed_m_s * np.array([0.0, *slide[1:]])))
        friction_0 = data.xfrc_applied[1, :3] * [0.0, 1.0, 1.0]  # its part along the surface
        share.append(-(friction_0 @ slide) / (0.35 * penalty.normal_n[0]))
        np.testing.assert_allclose(friction_0, (friction_0 @ slide) * slide, atol=1e-12)  # along it
    v_s = SIM.penalty_slip_speed_m_s
    assert share == pytest.approx([0.1 / (0.1 + v_s), 1.0 / (1.0 + v_s), 10.0 / (10.0 + v_s)])
    assert share[0] < share[1] < share[2] < 1.0


def test_friction_is_half_coulombs_at_the_slip_speed() -> None:
    penalty, data = pressed_ball(0.0005, [0.0, SIM.penalty_slip_speed_m_s, 0.0])
    assert data.xfrc_applied[1, 1] == pytest.approx(-0.5 * 0.35 * penalty.normal_n[0], rel=1e-9)


def test_the_force_turns_the_ball_about_its_centre_of_mass_from_the_contact_point() -> None:
    _, data = pressed_ball(0.0005, [0.0, 0.1, 0.0])
    arm_m = np.array([0.00025, 0.02, 0.0]) - data.xipos[1]  # the depth's midpoint
    np.testing.assert_allclose(
        data.xfrc_applied[1, 3:], np.cross(arm_m, data.xfrc_applied[1, :3]), atol=1e-12
    )


def test_a_ball_clear_of_the_surface_feels_nothing() -> None:
    assert pressed_ball(0.0001, [0.0, 0.0, 0.0])[0].normal_n[0] > 0.0  # pressed, it would
    penalty, data = pressed_ball(-0.0001, [0.5, 0.0, 0.0])  # 0.1 mm off, coming on fast
    assert penalty.normal_n[0] == 0.0 and not data.xfrc_applied.any()


@pytest.fixture(scope="module")
def pushed() -> dict[str, tuple[TrialLoop, np.ndarray]]:
    """Each contact's trial on the plate at its first sweep step, the pad at rest at 20 N (the
    ramp's end), and that step's log row."""
    trials = {}
    for contact in ("tangent_plane", "penalty"):
        config = load_config(None, [*PLATE, f"sim.cell_contact={contact}"])
        loop = TrialLoop(config, build_cell(*plan_job(config)))
        row = loop.step(interrupt=False)
        while loop.phase != Phase.SWEEP:
            row = loop.step(interrupt=False)
        trials[contact] = (loop, row.copy())
    return trials


def test_the_ft_sensor_reads_the_commanded_force_and_the_cells_penalty_forces(
    pushed: dict[str, tuple[TrialLoop, np.ndarray]],
) -> None:
    loop, row = pushed["penalty"]
    assert loop.data.ncon == 0  # no MuJoCo contact carries the pad
    measured_n = row[loop._col["sensor_fz_n"]]  # the F/T sensor's, its gravity load taken off
    assert measured_n == pytest.approx(row[loop._col["setpoint_n"]], rel=0.005)
    assert loop.cell.cell_penalty is not None
    assert measured_n == pytest.approx(loop.cell.cell_penalty.normal_n.sum(), rel=0.005)


def test_the_cells_touch_sensors_and_the_true_force_read_the_penalty_forces(
    pushed: dict[str, tuple[TrialLoop, np.ndarray]],
) -> None:
    loop, row = pushed["penalty"]
    touch_n = loop.data.sensordata[loop.cell.touch_adr]
    assert loop.cell.cell_penalty is not None
    np.testing.assert_array_equal(touch_n, loop.cell.cell_penalty.normal_n)
    true_0 = row[loop._col["true_fx_n"] : loop._col["true_fx_n"] + 3]
    into_surface = loop.cell.surface.plane.R_0P[:, 2]  # the log's truth: the tool's force on it
    assert true_0 @ into_surface == pytest.approx(touch_n.sum(), rel=1e-3)


def test_the_penalty_pad_sinks_into_the_plate_as_deep_as_the_references(
    pushed: dict[str, tuple[TrialLoop, np.ndarray]],
) -> None:
    def depth_m(contact: str) -> float:
        loop, row = pushed[contact]
        p_0S = row[loop._col["px_m"] : loop._col["px_m"] + 3]
        return float(p_0S @ loop.cell.surface.plane.R_0P[:, 2])

    assert depth_m("penalty") == pytest.approx(depth_m("tangent_plane"), abs=1e-5)


def test_a_control_step_holding_two_physics_steps_presses_the_cells_in_each() -> None:
    """At 500 Hz on a 1 ms physics step the loop's second, held step is split about the
    penalty forces too (``xfrc_applied`` would otherwise hold the first step's forces)."""
    config = load_config(None, [*PLATE, "sim.cell_contact=penalty", "control.rate_hz=500"])
    loop = TrialLoop(config, build_cell(*plan_job(config)))
    penalty = loop.cell.cell_penalty
    assert penalty is not None and loop.physics_per_control == 2
    calls = {"press": 0, "sense": 0}

    def counted(
        name: str, call: Callable[[mujoco.MjData], None]
    ) -> Callable[[mujoco.MjData], None]:
        def counting(data: mujoco.MjData) -> None:
            calls[name] += 1
            call(data)

        return counting

    penalty.press = counted("press", penalty.press)  # type: ignore[method-assign]
    penalty.sense = counted("sense", penalty.sense)  # type: ignore[method-assign]
    for _ in range(3):
        loop.step(interrupt=False)
    assert calls == {"press": 6, "sense": 6} and loop.physics_steps == 6
