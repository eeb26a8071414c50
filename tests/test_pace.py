"""The raster's pace (issue 13): the felt lag, the raster's clock and the watch for felt edges."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cabclean.config import RegionConfig, TaskConfig, load_config
from cabclean.log import PHASES, read_log
from cabclean.metrics.alignment import tilt_rad
from cabclean.planning.pace import EDGE_MARGIN_M, EdgeWatch, RasterClock, felt_lag_s
from cabclean.planning.raster import RasterSample, plan_raster, ramp_time_s
from cabclean.planning.touch_map import TouchMap
from cabclean.prior import vertical_plane
from cabclean.runner import run_trial

DT = 0.001
PAD = 0.1
TASK = TaskConfig(speed_m_s=0.2, edge_speed_m_s=0.1)
REGION = RegionConfig(u_min_m=0.0, u_max_m=0.6, v_min_m=1.0, v_max_m=1.4)
ON_THE_LINE = np.array([0.3, 1.2])  # a pass's reference point, moving along +u
ALONG_U = RasterSample(ON_THE_LINE, np.array([0.2, 0.0]), np.zeros(2), 0, False)


def test_the_felt_lag_is_the_centre_of_pressure_offset_over_the_speed() -> None:
    # 12 N under the pad's centre and 8 N 10 mm along tool y: the centre of pressure is 4 mm
    # off it, and the moment about x is that of the 8 N alone.
    forces_n, y_m = np.array([12.0, 8.0]), np.array([0.0, 0.010])
    offset_m = (forces_n * y_m).sum() / forces_n.sum()
    wrench_S = np.array([0.0, 0.0, forces_n.sum(), (forces_n * y_m).sum(), 0.0, 0.0])
    v_0 = np.array([0.0, 0.12, 0.16])
    assert felt_lag_s(wrench_S, v_0, np.zeros(3), 0.1, math.inf) == pytest.approx(offset_m / 0.2)


def test_the_felt_lag_at_a_rest_is_taken_at_the_least_speed() -> None:
    wrench_S = np.array([0.0, 0.0, 20.0, 0.04, -0.03, 0.0])  # 2.5 mm off the centre
    lag_s = felt_lag_s(wrench_S, np.zeros(3), np.zeros(3), 0.1, math.inf)
    assert lag_s == pytest.approx(0.0025 / 0.1)


def test_no_lag_is_felt_where_the_reference_accelerates_past_the_limit() -> None:
    # The same offset, the reference braking at 0.75 m/s^2 at a pass's end: under a 0.05 m/s^2
    # limit it is the tool's own inertia, no edge; over 1 m/s^2 it counts.
    wrench_S = np.array([0.0, 0.0, 20.0, 0.04, -0.03, 0.0])
    v_0, a_0 = np.array([0.0, 0.2, 0.0]), np.array([0.0, -0.75, 0.0])
    assert felt_lag_s(wrench_S, v_0, a_0, 0.1, 0.05) == 0.0
    assert felt_lag_s(wrench_S, v_0, a_0, 0.1, 1.0) == pytest.approx(0.0025 / 0.2)


def test_with_an_acceleration_limit_a_rest_feels_no_lag() -> None:
    # A ramp to rest ends with the acceleration gone and the inertia's offset still there.
    wrench_S = np.array([0.0, 0.0, 20.0, 0.04, -0.03, 0.0])
    v_0 = np.array([0.0, 0.04, 0.0])  # under half the least speed of 0.1 m/s
    assert felt_lag_s(wrench_S, v_0, np.zeros(3), 0.1, 0.05) == 0.0
    assert felt_lag_s(wrench_S, v_0, np.zeros(3), 0.1, math.inf) == pytest.approx(0.0025 / 0.1)


def _clock_run(clock: RasterClock, targets: list[tuple[float, float]], end_s: float) -> np.ndarray:
    """Plan times each step to ``end_s``, the target rate switched at the given times."""
    times = np.arange(0.0, end_s, DT)
    plan_t = []
    for t in times:
        target = [rate for since_s, rate in targets if t >= since_s][-1]
        plan_t.append(clock.advance(float(t), target))
    return np.array(plan_t)


def test_a_clock_never_slowed_is_the_sweeps_time_exactly() -> None:
    clock = RasterClock(0.25, TASK)
    for t_s in np.arange(0.25, 3.0, DT):
        assert clock.advance(float(t_s), 1.0) == float(t_s) - 0.25


def test_slowing_to_half_loses_half_the_time_after_a_ramp_of_half_its_length() -> None:
    clock = RasterClock(0.0, TASK)
    plan_t = _clock_run(clock, [(0.0, 1.0), (1.0, 0.5)], 3.0)
    ramp_s = ramp_time_s(0.5 * TASK.speed_m_s, TASK.max_accel_m_s2, TASK.max_jerk_m_s3)
    # A smoothstep from 1 to 0.5 runs at 0.75 on average; then the rate stays at 0.5.
    t_end = (len(plan_t) - 1) * DT
    expected = 1.0 + 0.75 * ramp_s + 0.5 * (t_end - 1.0 - ramp_s)
    assert plan_t[-1] == pytest.approx(expected, abs=2 * DT)
    assert clock.rate == 0.5 and clock.rate_dot == 0.0


def test_a_paced_raster_keeps_the_rasters_bounds_on_acceleration_and_jerk() -> None:
    raster = plan_raster(REGION, PAD, 0.2, "horizontal", 0.2, 0.5, 5.0)
    clock = RasterClock(0.0, TASK)
    switches = [(0.0, 1.0), (0.9, 0.5), (1.1, 1.0), (1.6, 0.5), (2.4, 1.0)]  # one cut short
    times = np.arange(0.0, 3.5, DT)
    uv, uv_dot, uv_ddot = [], [], []
    for t in times:
        target = [rate for since_s, rate in switches if t >= since_s][-1]
        sample = clock.paced(raster.sample(clock.advance(float(t), target)))
        uv.append(sample.uv_m)
        uv_dot.append(sample.uv_dot_m_s)
        uv_ddot.append(sample.uv_ddot_m_s2)
    uv_a, uv_dot_a, uv_ddot_a = np.array(uv), np.array(uv_dot), np.array(uv_ddot)
    # The sample's rates are those of the point it moves: finite differences agree.
    assert np.abs(np.gradient(uv_a, DT, axis=0)[1:-1] - uv_dot_a[1:-1]).max() < 2e-4
    assert np.abs(np.gradient(uv_dot_a, DT, axis=0)[1:-1] - uv_ddot_a[1:-1]).max() < 5e-3
    assert np.linalg.norm(uv_ddot_a, axis=1).max() <= 1.02 * 0.5
    jerk = np.gradient(uv_ddot_a, DT, axis=0)[1:-1]
    assert np.linalg.norm(jerk, axis=1).max() <= 1.05 * 5.0


def _watch(marked_uv: list[tuple[float, float]], seen_s: float = 0.0) -> EdgeWatch:
    """A watch over a map of the plane whose cells at ``marked_uv`` felt a lag of 0.04 s."""
    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    for u, v in marked_uv:
        touch.add(np.array([0.0, u, v]), np.array([1.0, 0.0, 0.0]), seen_s, 0.04)
    return EdgeWatch(touch, vertical_plane(), TASK, PAD)


def test_an_edge_felt_ahead_on_the_pass_above_slows_the_pass() -> None:
    watch = _watch([(0.38, 1.28)])  # 8 cm ahead, on the pass above (8 cm up)
    assert watch.rate(ALONG_U, 1.0, t_s=10.0) == 0.5


def test_the_watch_reaches_ahead_as_far_as_the_pass_needs_to_slow_down() -> None:
    # Braking from 0.2 to 0.1 m/s in a smoothstep of the raster's ramp time covers its mean
    # speed, 0.15 m/s, times that time.
    ramp_s = ramp_time_s(0.1, TASK.max_accel_m_s2, TASK.max_jerk_m_s3)
    watch = _watch([])
    assert watch.ahead_m == pytest.approx(0.5 * PAD + EDGE_MARGIN_M + 0.15 * ramp_s)


def test_an_edge_beyond_the_braking_reach_does_not_slow_the_pass_yet() -> None:
    watch = _watch([(0.3 + _watch([]).ahead_m + 0.02, 1.2)])
    assert watch.rate(ALONG_U, 1.0, t_s=10.0) == 1.0


def test_an_edge_two_passes_away_or_behind_the_pad_does_not_slow_it() -> None:
    aside = _watch([(0.35, 1.2 + 2 * PAD)])
    behind = _watch([(0.3 - 0.5 * PAD - EDGE_MARGIN_M - 0.02, 1.2)])
    assert aside.rate(ALONG_U, 1.0, t_s=10.0) == 1.0
    assert behind.rate(ALONG_U, 1.0, t_s=10.0) == 1.0


def test_the_pad_keeps_slow_until_its_trailing_edge_has_left_the_edge() -> None:
    watch = _watch([(0.3 - 0.5 * PAD, 1.2)])  # under the pad's trailing edge
    assert watch.rate(ALONG_U, 0.5, t_s=10.0) == 0.5


def test_what_the_pass_itself_just_felt_does_not_slow_it() -> None:
    watch = _watch([(0.36, 1.21)], seen_s=9.5)
    assert watch.rate(ALONG_U, 1.0, t_s=10.0) == 1.0
    assert watch.rate(ALONG_U, 1.0, t_s=9.5 + watch.own_pass_s + 0.01) == 0.5


def test_a_resting_reference_keeps_the_rate_it_has() -> None:
    watch = _watch([(0.33, 1.2)])
    resting = ALONG_U._replace(uv_dot_m_s=np.zeros(2))
    assert watch.rate(resting, 0.5, t_s=10.0) == 0.5
    assert watch.rate(resting, 1.0, t_s=10.0) == 1.0


def test_an_edge_speed_at_the_cleaning_speed_never_slows() -> None:
    touch = TouchMap(vertical_plane(), REGION, cell_m=0.01)
    touch.add(np.array([0.0, 0.33, 1.2]), np.array([1.0, 0.0, 0.0]), 0.0, 1.0)
    watch = EdgeWatch(touch, vertical_plane(), TASK.model_copy(update={"speed_m_s": 0.1}), PAD)
    assert not watch.active
    assert watch.rate(ALONG_U, 1.0, t_s=10.0) == 1.0


# --- on a step, in the simulator -------------------------------------------------------------

STEP_PATCH = [  # three passes across a plate that steps 12 mm deeper at u = 0.62
    "task.scope=patch",
    "surface.kind=plane",
    "prior.plan_radius_m=null",  # the robot is told a flat plate (not of the step)
    "prior.slope_deg=0",
    "surface.step_m=0.012",
    "task.region.u_min_m=0.45",
    "task.region.u_max_m=0.80",
    "task.region.v_min_m=1.03",
    "task.region.v_max_m=1.27",
    "output.report=false",
    "output.images=false",
]
STEP_U_M = 0.62


def _step_trial(tmp_path_factory: pytest.TempPathFactory, name: str, *overrides: str) -> Path:
    config = load_config(None, [*STEP_PATCH, *overrides])
    return run_trial(config, tmp_path_factory.mktemp(name), progress=False).out_dir


@pytest.fixture(scope="module")
def step_trials(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The patch at 0.2 m/s paced, at 0.2 m/s never slowed, and at 0.1 m/s."""
    return {
        "paced": _step_trial(tmp_path_factory, "paced", "task.speed_m_s=0.2"),
        "unpaced": _step_trial(
            tmp_path_factory, "unpaced", "task.speed_m_s=0.2", "task.edge_speed_m_s=0.2"
        ),
        "slow": _step_trial(tmp_path_factory, "slow", "task.speed_m_s=0.1"),
    }


def _pass_tilts_deg(run_dir: Path) -> dict[int, np.ndarray]:
    """Per raster pass, the sweep's tilt from the true plane fitted under the pad."""
    log = read_log(run_dir / "trial.parquet")
    tool_z = np.column_stack([log["zx"], log["zy"], log["zz"]])
    fitted = np.column_stack([log["true_pad_nx"], log["true_pad_ny"], log["true_pad_nz"]])
    tilt_deg = np.degrees(tilt_rad(tool_z, fitted))
    sweep = log["phase"] == PHASES.index("sweep")
    return {k: tilt_deg[sweep & (log["pass_index"] == k)] for k in (0, 1, 2)}


def test_the_first_pass_over_a_step_has_nothing_to_learn_from(step_trials) -> None:
    paced, unpaced = (_pass_tilts_deg(step_trials[k]) for k in ("paced", "unpaced"))
    np.testing.assert_array_equal(paced[0], unpaced[0])


def test_a_pass_over_a_step_felt_before_tilts_as_little_as_at_the_edge_speed(
    step_trials,
) -> None:
    paced, unpaced, slow = (_pass_tilts_deg(step_trials[k]) for k in ("paced", "unpaced", "slow"))
    for k in (1, 2):  # out of the step, then into it again
        assert np.nanmax(paced[k]) == pytest.approx(np.nanmax(slow[k]), abs=0.15)
        assert np.nanmax(paced[k]) < np.nanmax(unpaced[k]) - 1.0


def test_the_reference_crosses_a_felt_step_near_the_edge_speed(step_trials) -> None:
    log = read_log(step_trials["paced"] / "trial.parquet")
    speed_m_s = np.hypot(np.gradient(log["ref_u_m"]), np.gradient(log["ref_v_m"])) / np.gradient(
        log["t_s"]
    )
    sweep = log["phase"] == PHASES.index("sweep")
    near_step = sweep & (np.abs(log["ref_u_m"] - STEP_U_M) < 0.03)  # the pad's centre over it
    assert speed_m_s[near_step & (log["pass_index"] == 0)].max() > 0.19  # not slowed: unknown
    for k in (1, 2):
        assert speed_m_s[near_step & (log["pass_index"] == k)].max() < 1.1 * 0.1  # braked


def test_slowing_costs_the_job_less_time_than_the_edge_speed_throughout(step_trials) -> None:
    metrics = {k: json.loads((d / "metrics.json").read_text()) for k, d in step_trials.items()}
    sim_s = {k: m["timing"]["sim_time_s"] for k, m in metrics.items()}
    assert sim_s["unpaced"] < sim_s["paced"] < sim_s["slow"]
    assert metrics["unpaced"]["pace"]["slowed_s"] == 0.0
    assert metrics["paced"]["pace"]["slowed_s"] > 0.0
