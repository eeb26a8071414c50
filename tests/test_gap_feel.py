"""The gap felt as the pad reaches it (``planning.gap_feel``), on synthetic pads and one trial."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cabclean.config import load_config
from cabclean.control.hybrid import held_tilt_wrench
from cabclean.control.sensing import LowPass
from cabclean.planning.gap_feel import (
    MARK_AHEAD_M,
    REACH_MARGIN_M,
    STEP_MATCH_M,
    GapFeel,
    cop_behind_m,
)
from cabclean.planning.job import plan_job
from cabclean.planning.pace import RasterClock
from cabclean.planning.supervisor import Phase
from cabclean.planning.touch_map import TouchMap
from cabclean.prior import ReferencePlane
from cabclean.sim.ft_sensor import SENSORS
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop

DT_S = 0.001
PITCH_M = 0.02  # the default pad's 5 x 5 cells, 2 cm apart
CELLS_XY_M = np.array([(x, y) for x in range(-2, 3) for y in range(-2, 3)]) * PITCH_M
LEADING = CELLS_XY_M[:, 0] > 0.03  # the column ahead, moving along tool x
ALONG_U = np.array([0.2, 0.0])  # m/s on a plane whose axes, and the tool's, are the world's
I3 = np.eye(3)
LOW_FORCE_N = 10.0  # the soak's least set point, where the sensor's noise moves the CoP most
TASK = load_config(None, ["task.gap_feel=true", "task.speed_m_s=0.2"]).task
PAD_WIDTH_M = 0.1


def wrench_of(cell_forces_n: np.ndarray) -> np.ndarray:
    """The wrench the cells' normal forces apply about S, the pad face's centre, tool axes."""
    x_m, y_m = CELLS_XY_M.T
    return np.array([0.0, 0.0, cell_forces_n.sum(), y_m @ cell_forces_n, -x_m @ cell_forces_n, 0])


def noisy_filtered(clean_S: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """Each row of ``clean_S`` with white noise of the sizes a trial may add to it (an
    external sensor's, ``sensor.kind: external``, and the soak's largest force noise,
    ``faults.force_noise_std_n`` 1.5 N, on each force axis), through the estimator's low-pass
    (the default 40 Hz at 1 kHz)."""
    low_pass = LowPass(40.0, DT_S, 6)
    low_pass.prime(clean_S[0])
    noise = SENSORS["external"].noise_std + np.array([1.5, 1.5, 1.5, 0.0, 0.0, 0.0])
    return [low_pass(row + rng.normal(0.0, 1.0, 6) * noise) for row in clean_S]


def feel() -> GapFeel:
    plane = ReferencePlane(np.zeros(3), np.eye(3))
    region = load_config(None, []).task.region
    touch = TouchMap(plane, region.model_copy(update={"u_min_m": -0.5, "v_min_m": -0.5}))
    return GapFeel(touch, TASK, PAD_WIDTH_M)


def test_the_centre_of_pressure_lies_behind_by_a_pitch_share_when_the_leading_cells_lose_support():
    forces_n = np.where(LEADING, 0.0, 0.7)
    behind_m = cop_behind_m(wrench_of(forces_n), ALONG_U, I3, I3, 2.0)
    # the four columns left, at -4, -2, 0 and 2 cm, press about -1 cm
    assert behind_m == pytest.approx(0.01, abs=1e-12)
    assert cop_behind_m(wrench_of(forces_n), -ALONG_U, I3, I3, 2.0) == pytest.approx(-0.01)


def test_a_support_lost_ahead_begins_a_crossing_within_25_ms_and_noise_before_it_does_not():
    rng = np.random.default_rng(3)
    steps = 400
    loss_at = 300  # the leading column's force falls to nothing over 30 ms from here
    share = np.clip((np.arange(steps) - loss_at) / 30.0, 0.0, 1.0)
    cell_n = LOW_FORCE_N / CELLS_XY_M.shape[0]
    clean_S = np.array([wrench_of(np.where(LEADING, cell_n * (1 - s), cell_n)) for s in share])
    gap = feel()
    begun = [
        gap.step(k * DT_S, wrench_S, ALONG_U, I3, np.zeros(3), I3)
        for k, wrench_S in enumerate(noisy_filtered(clean_S, rng))
    ]
    first = begun.index(True)
    assert loss_at < first <= loss_at + 25
    assert sum(begun) == 1  # one crossing, however long the loss lasts


def test_the_sensors_noise_on_a_pad_lying_flat_never_begins_a_crossing():
    rng = np.random.default_rng(5)
    flat_S = np.tile(wrench_of(np.full(CELLS_XY_M.shape[0], 0.4)), (5000, 1))  # 10 N, 5 s
    gap = feel()
    assert not any(
        gap.step(k * DT_S, wrench_S, ALONG_U, I3, np.zeros(3), I3)
        for k, wrench_S in enumerate(noisy_filtered(flat_S, rng))
    )


def test_a_crossing_lasts_until_the_felt_gap_is_the_margin_behind_the_pad():
    lost_S = wrench_of(np.where(LEADING, 0.0, 0.7))  # lost all the way: it marks no more
    gap = feel()
    begun, u_m = [], 0.0
    while not begun or gap.crossing:
        u_m = len(begun) * DT_S * float(ALONG_U[0])
        begun.append(gap.step(len(begun) * DT_S, lost_S, ALONG_U, I3, np.array([u_m, 0, 0]), I3))
    assert begun[0] and sum(begun) == 1 and gap.felt == 1
    # marked from the leading edge to MARK_AHEAD_M ahead; crossed once that is the pad's half
    # and the margin behind S (to within the map's 1 cm cells)
    crossed_m = 0.5 * PAD_WIDTH_M + MARK_AHEAD_M + 0.5 * PAD_WIDTH_M + REACH_MARGIN_M
    assert abs(u_m - crossed_m) <= 0.01


def test_the_set_point_eases_to_its_share_in_the_brake_time_and_back_after_the_crossing():
    gap = feel()
    lost_S = wrench_of(np.where(LEADING, 0.0, 0.7))
    assert gap.step(0.0, lost_S, ALONG_U, I3, np.zeros(3), I3)
    assert gap.share(0.0) == 1.0
    assert gap.share(TASK.gap_feel_brake_s) == TASK.gap_feel_force_share
    t_s = 1.0
    flat_S = wrench_of(np.full(CELLS_XY_M.shape[0], 0.7))
    assert not gap.step(t_s, flat_S, ALONG_U, I3, np.array([0.5, 0.0, 0.0]), I3)  # far past it
    assert not gap.crossing
    assert gap.share(t_s) == TASK.gap_feel_force_share
    assert gap.share(t_s + 0.5 * TASK.force_ramp_s) == 1.0


def test_a_felt_gap_marks_the_touch_maps_cells_under_the_pads_leading_edge():
    gap = feel()
    touch = gap.touch_map
    gap.step(0.0, wrench_of(np.where(LEADING, 0.0, 0.7)), ALONG_U, I3, np.zeros(3), I3)
    marked = np.argwhere(np.isinf(touch.lag_s))
    u_m = touch.u0_m + (marked[:, 1] + 0.5) * touch.cell_m
    v_m = touch.v0_m + (marked[:, 0] + 0.5) * touch.cell_m
    assert u_m.min() >= 0.5 * PAD_WIDTH_M - touch.cell_m  # from the leading edge ...
    assert u_m.max() <= 0.5 * PAD_WIDTH_M + MARK_AHEAD_M + touch.cell_m  # ... to MARK_AHEAD_M
    assert v_m.min() <= -0.04 and v_m.max() >= 0.04  # across the whole pad


TRAILING = CELLS_XY_M[:, 0] < -0.03  # the column behind, moving along tool x
RISEN_S = wrench_of(np.where(TRAILING, 1.2, 0.5))  # moving along -x, ground rising ahead
LOST_S = wrench_of(np.where(LEADING, 0.0, 0.7))  # moving along +x, the leading column lost
PASS_BESIDE_M = 0.08  # the default raster's passes, a pad's width less its 20 % overlap apart


def feel_down_after_up(up_uv_dot_m_s: np.ndarray) -> GapFeel:
    """A pass at v = 0 feels ground rising with its leading edge at u = 0.05 m moving at
    ``up_uv_dot_m_s``; the pass beside, moving along +u, loses its leading cells' support with
    its leading edge there too."""
    gap = feel()
    up_centre_u_m = 0.05 - 0.5 * PAD_WIDTH_M * float(np.sign(up_uv_dot_m_s[0]))
    assert cop_behind_m(RISEN_S, up_uv_dot_m_s, I3, I3, 2.0) * np.sign(up_uv_dot_m_s[0]) > 0
    gap.step(0.0, RISEN_S, up_uv_dot_m_s, I3, np.array([up_centre_u_m, 0.0, 0.0]), I3)
    gap.step(1.0, LOST_S, ALONG_U, I3, np.array([0.0, -PASS_BESIDE_M, 0.0]), I3)
    return gap


def test_a_support_lost_where_the_pass_beside_felt_ground_rise_the_other_way_is_a_step():
    gap = feel_down_after_up(-ALONG_U)
    assert gap.felt == 0 and not gap.crossing
    assert not np.isinf(gap.touch_map.lag_s).any()


def test_a_support_lost_where_ground_rose_moving_the_same_way_is_a_gap():
    gap = feel_down_after_up(ALONG_U)  # a gap's far wall, met as the pass beside crossed it
    assert gap.felt == 1 and gap.crossing


def test_a_support_lost_beyond_the_match_from_where_ground_rose_is_a_gap():
    gap = feel()
    far_u_m = 0.05 + STEP_MATCH_M + 0.01 + 0.5 * PAD_WIDTH_M  # its leading edge past the match
    gap.step(0.0, RISEN_S, -ALONG_U, I3, np.array([far_u_m, 0.0, 0.0]), I3)
    gap.step(1.0, LOST_S, ALONG_U, I3, np.array([0.0, -PASS_BESIDE_M, 0.0]), I3)
    assert gap.felt == 1 and gap.crossing


def test_a_brake_reaches_its_rate_in_its_time_past_the_rasters_bounds():
    clock = RasterClock(0.0, TASK)
    clock.advance(0.001, 1.0)
    clock.brake(0.5, 0.04)
    t_s = 0.001
    while t_s < 0.041 - 1e-9:
        t_s += DT_S
        clock.advance(t_s, 0.5)
    assert clock.rate == 0.5
    assert clock.rate_dot == 0.0


def test_a_held_tilt_reads_as_the_moment_that_turns_the_tool_back():
    angle_rad = 0.02
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    R_tilted = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # about tool x
    wrench_S = np.array([1.0, 2.0, 15.0, 0.3, -0.2, 0.05])
    held = held_tilt_wrench(wrench_S, np.eye(3), R_tilted, 2.5)
    # the moment loops drive their reading to zero: -M = K theta, theta back about -x
    assert held[3:5] == pytest.approx([2.5 * angle_rad, 0.0], abs=1e-12)
    assert np.array_equal(held[[0, 1, 2, 5]], wrench_S[[0, 1, 2, 5]])


GAP_PASS = [  # one pass at 0.24 m/s over a plate with a 1.9 cm gap 3 cm deep (the soak's trial 36)
    "task.scope=patch", "surface.kind=plane", "prior.plan_radius_m=null", "prior.slope_deg=0",
    "surface.gap_width_m=0.019", "surface.gap_u_m=0.7757", "task.force_n=17.3",
    "task.speed_m_s=0.24", "output.images=false", "output.report=false",
    'task.region={"u_min_m": 0.62, "u_max_m": 0.87, "v_min_m": 0.95, "v_max_m": 1.05}',
    "surface.wash_line_m=1.07",
]  # fmt: skip


def test_a_pass_that_feels_the_gap_crosses_it_under_the_snag_limit() -> None:
    config = load_config(None, [*GAP_PASS, "task.gap_feel=true"])
    loop = TrialLoop(config, build_cell(*plan_job(config)))
    raw = loop._col["sensor_raw_fx_n"]
    sideways_n = 0.0
    felt = 0
    while not loop.stack.finished:
        row = loop.step(interrupt=False)
        if loop.stack.supervisor.phase == Phase.SWEEP:
            sideways_n = max(sideways_n, math.hypot(row[raw], row[raw + 1]))
            gap = loop.stack.supervisor.gap_feel
            felt = max(felt, 0 if gap is None else gap.felt)
    assert loop.stack.completed
    assert felt >= 1
    assert sideways_n < config.safety.sideways_limit_factor * config.task.force_n
