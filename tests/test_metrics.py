"""Each metric of Sec. 4 on synthetic logs whose answer is known in closed form."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cabclean.config import RegionConfig
from cabclean.log import BASE_COLUMNS, PHASES, LogWriter, TrialLog
from cabclean.metrics import (
    DEFAULT_TOLERANCES,
    SoilRecord,
    angle_stats,
    covered_fraction,
    distance_to_polyline_m,
    force_stats,
    limit_stats,
    load_soil,
    per_pass_force_stats,
    read_metrics,
    removed_fraction,
    score_run_dir,
    score_trial,
    tilt_floor_rad,
    tilt_rad,
    transition_stats,
    verdict,
    wiped_fraction,
    write_metrics,
)
from cabclean.metrics.verdict import CRITERION_LABELS

DT_S = 0.001
SETPOINT_N = 20.0
SWEEP = PHASES.index("sweep")
RASTER_UV_M = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.08], [0.0, 0.08]]


def make_log(n: int, meta: dict[str, Any] | None = None, **columns: np.ndarray) -> TrialLog:
    """A log of ``n`` sweep rows at 1 kHz: NaN everywhere but time, phase, pass and set point."""
    data = {name: np.full(n, np.nan) for name in BASE_COLUMNS}
    data.update(
        t_s=np.arange(n) * DT_S,
        phase=np.full(n, float(SWEEP)),
        pass_index=np.zeros(n),
        setpoint_n=np.full(n, SETPOINT_N),
    )
    data.update({name: np.asarray(values, dtype=float) for name, values in columns.items()})
    full_meta = {
        "format": 1,
        "ground_truth": True,
        "timestep_s": DT_S,
        "log_every": 1,
        "force_setpoint_n": SETPOINT_N,
        "raster_uv_m": RASTER_UV_M,
        "region": {"u_min_m": 0.0, "u_max_m": 1.0, "v_min_m": 0.0, "v_max_m": 0.08},
    }
    full_meta.update(meta or {})
    return TrialLog(columns=data, meta=full_meta)


def none_leaves(node: Any, path: str = "") -> list[str]:
    """Dotted paths of every None value in a metrics dict (per-pass lists left out)."""
    if isinstance(node, dict):
        return [
            leaf
            for key, value in node.items()
            if key not in {"missing", "per_pass", "abort_reason"}
            for leaf in none_leaves(value, f"{path}.{key}" if path else key)
        ]
    return [path] if node is None else []


def assert_every_none_explained(metrics: dict[str, Any]) -> None:
    listed = {entry["figure"] for entry in metrics["missing"]}
    for leaf in none_leaves(metrics):
        prefixes = {".".join(leaf.split(".")[: i + 1]) for i in range(leaf.count(".") + 1)}
        assert prefixes & listed, f"{leaf} is None but not listed in missing"


# --- force (Sec. 4: mean equal to the set point, roughly constant) ---------------------------


def test_constant_force_has_zero_spread_and_exact_mean() -> None:
    force = np.full(500, 21.5)
    stats = force_stats(force, SETPOINT_N)
    assert stats is not None
    assert stats.mean_n == pytest.approx(21.5, abs=1e-12)
    assert stats.std_n == pytest.approx(0.0, abs=1e-12)
    assert stats.rms_error_n == pytest.approx(1.5, abs=1e-12)
    assert stats.max_n == 21.5
    assert stats.samples == 500


def test_sinusoidal_force_has_std_amplitude_over_root_two() -> None:
    amplitude_n, periods, n = 3.0, 7, 7000
    phase_rad = 2 * np.pi * periods * np.arange(n) / n
    log = make_log(
        n,
        true_force_n=SETPOINT_N + amplitude_n * np.sin(phase_rad),
        sensor_fz_n=SETPOINT_N + 0.5 * amplitude_n * np.sin(phase_rad),
    )
    metrics = score_trial(log)
    assert metrics["force"]["source"] == "contact"
    assert metrics["force"]["mean_n"] == pytest.approx(SETPOINT_N, abs=1e-9)
    assert metrics["force"]["std_n"] == pytest.approx(amplitude_n / math.sqrt(2), rel=1e-9)
    assert metrics["force"]["rms_error_n"] == pytest.approx(amplitude_n / math.sqrt(2), rel=1e-9)
    assert metrics["force"]["max_n"] == pytest.approx(SETPOINT_N + amplitude_n, rel=1e-6)
    assert metrics["force_sensor"]["source"] == "sensor"
    assert metrics["force_sensor"]["std_n"] == pytest.approx(amplitude_n / math.sqrt(8), rel=1e-9)


def test_per_pass_figures_split_by_pass_index() -> None:
    pass_index = np.repeat([0.0, 1.0, 2.0], 100)
    force = np.repeat([18.0, 20.0, 23.0], 100)
    passes = per_pass_force_stats(force, SETPOINT_N, pass_index)
    assert [p.pass_index for p in passes] == [0, 1, 2]
    assert [p.stats.mean_n for p in passes] == pytest.approx([18.0, 20.0, 23.0])
    assert [p.stats.rms_error_n for p in passes] == pytest.approx([2.0, 0.0, 3.0])


def test_force_figures_come_from_the_sweep_only() -> None:
    phase = np.r_[np.full(100, PHASES.index("contact")), np.full(200, SWEEP)]
    force = np.r_[np.full(100, 35.0), np.full(200, SETPOINT_N)]
    metrics = score_trial(make_log(300, phase=phase, true_force_n=force, sensor_fz_n=force))
    assert metrics["force"]["max_n"] == SETPOINT_N
    assert metrics["force"]["samples"] == 200


def test_lost_contact_counts_against_the_task_set_point_not_the_command() -> None:
    # 1000 sweep rows: 800 at 20 N, then 100 with contact lost (no force, no force commanded)
    # and 100 re-acquired, the command ramping 0 -> 20 N while the force follows it.
    force = np.r_[np.full(800, SETPOINT_N), np.zeros(100), np.linspace(0.0, SETPOINT_N, 100)]
    command = np.r_[np.full(800, SETPOINT_N), np.zeros(100), np.linspace(0.0, SETPOINT_N, 100)]
    metrics = score_trial(make_log(1000, true_force_n=force, setpoint_n=command))["force"]
    ramp_error = SETPOINT_N - np.linspace(0.0, SETPOINT_N, 100)
    expected_rms = math.sqrt((100 * SETPOINT_N**2 + float(np.sum(ramp_error**2))) / 1000)
    assert metrics["setpoint_n"] == SETPOINT_N
    assert metrics["rms_error_n"] == pytest.approx(expected_rms, rel=1e-12)
    assert expected_rms > 6.0  # about a third of the set point, where the command gave 0
    assert metrics["mean_n"] == pytest.approx((800 * SETPOINT_N + 50 * SETPOINT_N) / 1000)


def test_set_point_of_the_figures_is_the_tasks_whatever_was_commanded() -> None:
    command = np.linspace(10.0, 30.0, 500)  # a command that wanders about the task's 20 N
    metrics = score_trial(make_log(500, true_force_n=command.copy(), setpoint_n=command))
    assert metrics["force"]["setpoint_n"] == SETPOINT_N
    assert metrics["force"]["rms_error_n"] == pytest.approx(float(np.std(command)), rel=1e-12)


def test_sensor_dropout_samples_are_left_out() -> None:
    sensor = np.full(100, 19.0)
    sensor[40:60] = np.nan
    stats = force_stats(sensor, SETPOINT_N)
    assert stats is not None
    assert stats.samples == 80
    assert stats.mean_n == 19.0


# --- trajectory (Sec. 4: mean projected trajectory error) ------------------------------------


def test_path_offset_from_the_raster_gives_that_projected_error() -> None:
    u_m = np.linspace(0.1, 0.9, 800)
    log = make_log(800, pos_u_m=u_m, pos_v_m=np.full(800, 0.003), ref_u_m=u_m, ref_v_m=0 * u_m)
    trajectory = score_trial(log)["trajectory"]
    assert trajectory["mean_projected_error_m"] == pytest.approx(0.003, abs=1e-12)
    assert trajectory["max_projected_error_m"] == pytest.approx(0.003, abs=1e-12)
    assert trajectory["mean_tracking_error_m"] == pytest.approx(0.003, abs=1e-12)


def test_lag_along_a_straight_pass_is_tracking_error_not_projected_error() -> None:
    lag_m, speed_m_s = 0.004, 0.1
    t_s = np.arange(5000) * DT_S
    ref_u_m = 0.1 + speed_m_s * t_s
    log = make_log(
        5000,
        ref_u_m=ref_u_m,
        ref_v_m=np.full(5000, 0.08),
        pos_u_m=ref_u_m - lag_m,
        pos_v_m=np.full(5000, 0.08),
    )
    trajectory = score_trial(log)["trajectory"]
    assert trajectory["mean_tracking_error_m"] == pytest.approx(lag_m, abs=1e-12)
    assert trajectory["max_tracking_error_m"] == pytest.approx(lag_m, abs=1e-12)
    assert trajectory["mean_projected_error_m"] == pytest.approx(0.0, abs=1e-12)


def test_a_path_on_its_blended_corner_has_no_projected_error_though_it_cuts_the_rasters() -> None:
    """With ``path_uv_m`` (the curve a blended raster travels) the path is judged against it:
    a quarter circle of 4 cm radius inside the raster's corner at (1, 0) strays up to
    4 (1 - 1 / sqrt 2) cm = 11.7 mm from the corner's two legs, half-way round, and not at all
    from the curve."""
    angle = np.linspace(-0.5 * np.pi, 0.0, 400)
    u_m, v_m = 0.96 + 0.04 * np.cos(angle), 0.04 + 0.04 * np.sin(angle)
    curve = np.column_stack([u_m, v_m]).tolist()
    meta = {"path_uv_m": [[0.0, 0.0], *curve, [1.0, 0.08], [0.0, 0.08]]}
    on_curve = dict(pos_u_m=u_m, pos_v_m=v_m, ref_u_m=u_m, ref_v_m=v_m)
    cut = score_trial(make_log(400, **on_curve))["trajectory"]
    judged = score_trial(make_log(400, meta, **on_curve))["trajectory"]
    assert cut["max_projected_error_m"] == pytest.approx(0.04 * (1 - 1 / math.sqrt(2)), rel=1e-2)
    assert judged["max_projected_error_m"] < 1e-5


def test_each_patch_of_a_job_is_judged_against_its_own_blended_path() -> None:
    """A job's patch entry carries its ``path_uv_m``: the patch's figure and the job's read it,
    as the single patch's does."""
    angle = np.linspace(-0.5 * np.pi, 0.0, 400)
    u_m, v_m = 0.96 + 0.04 * np.cos(angle), 0.04 + 0.04 * np.sin(angle)
    path = [[0.0, 0.0], *np.column_stack([u_m, v_m]).tolist(), [1.0, 0.08], [0.0, 0.08]]
    entry = {"index": 0, "station": 0, "row": 0, "column": 0, "raster_uv_m": RASTER_UV_M}
    meta = {"patches": [{**entry, "path_uv_m": path}]}
    log = make_log(400, meta, pos_u_m=u_m, pos_v_m=v_m, ref_u_m=u_m, ref_v_m=v_m,
                   patch_index=np.zeros(400))  # fmt: skip
    del log.meta["raster_uv_m"]
    metrics = score_trial(log)
    assert metrics["patches"][0]["trajectory"]["max_projected_error_m"] < 1e-5
    assert metrics["trajectory"]["max_projected_error_m"] < 1e-5


def test_distance_to_a_corner_and_to_a_single_vertex() -> None:
    corner = distance_to_polyline_m(np.array([[1.03, -0.04]]), np.array(RASTER_UV_M))
    assert corner[0] == pytest.approx(0.05)
    point = distance_to_polyline_m(np.array([[3.0, 4.0]]), np.array([[0.0, 0.0]]))
    assert point[0] == pytest.approx(5.0)


coordinates = st.floats(-2.0, 2.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    vertices=arrays(float, st.tuples(st.integers(2, 6), st.just(2)), elements=coordinates),
    points=arrays(float, st.tuples(st.integers(1, 20), st.just(2)), elements=coordinates),
    along=st.floats(0.0, 1.0),
)
def test_distance_to_polyline_properties(
    vertices: np.ndarray, points: np.ndarray, along: float
) -> None:
    distance = distance_to_polyline_m(points, vertices)
    to_vertices = np.linalg.norm(points[:, None, :] - vertices[None, :, :], axis=-1).min(axis=1)
    assert np.all(distance >= 0.0)
    assert np.all(distance <= to_vertices + 1e-12)
    on_line = vertices[0] + along * (vertices[1] - vertices[0])
    assert distance_to_polyline_m(on_line[None, :], vertices)[0] == pytest.approx(0.0, abs=1e-9)


def test_distance_works_on_long_paths_in_chunks() -> None:
    u_m = np.linspace(0.0, 1.0, 10_001)
    points = np.column_stack([u_m, np.full_like(u_m, -0.002)])
    assert distance_to_polyline_m(points, np.array(RASTER_UV_M)) == pytest.approx(0.002)


# --- coverage and cleanliness from the soil map (Sec. 4) -------------------------------------


def stroke_soil() -> SoilRecord:
    """A 40 x 60 grid of 5 mm cells; a stroke cleans rows 10-19 and half-cleans row 20."""
    remaining = np.ones((40, 60))
    remaining[10:20, :] = 0.0
    remaining[20, :] = 0.6
    wiped = remaining < 1.0
    return SoilRecord(remaining, np.ones((40, 60)), wiped, cell_m=0.005, u0_m=0.3, v0_m=0.9)


def test_a_known_stroke_gives_the_exact_covered_fraction() -> None:
    soil = stroke_soil()
    assert covered_fraction(soil) == pytest.approx(10 / 40)
    assert wiped_fraction(soil) == pytest.approx(11 / 40)
    assert removed_fraction(soil) == pytest.approx((10 * 60 + 0.4 * 60) / (40 * 60))


def test_coverage_counts_only_cells_inside_the_region() -> None:
    region = RegionConfig(u_min_m=0.3, u_max_m=0.6, v_min_m=0.9, v_max_m=1.0)  # rows 0-19
    assert covered_fraction(stroke_soil(), region) == pytest.approx(10 / 20)


def test_soil_round_trips_through_npz(tmp_path: Path) -> None:
    soil = stroke_soil()
    np.savez(
        tmp_path / "soil.npz",
        remaining=soil.remaining,
        initial=soil.initial,
        wiped=soil.wiped,
        cell_m=soil.cell_m,
        u0_m=soil.u0_m,
        v0_m=soil.v0_m,
    )
    loaded = load_soil(tmp_path / "soil.npz")
    assert covered_fraction(loaded) == covered_fraction(soil)
    assert loaded.v0_m == 0.9


def test_soil_file_without_initial_started_fully_soiled(tmp_path: Path) -> None:
    soil = stroke_soil()
    np.savez(
        tmp_path / "soil.npz",
        remaining=soil.remaining,
        wiped=soil.wiped,
        cell_m=soil.cell_m,
        u0_m=soil.u0_m,
        v0_m=soil.v0_m,
    )
    assert np.array_equal(load_soil(tmp_path / "soil.npz").initial, np.ones((40, 60)))


# --- contact transition (Sec. 3.3) ------------------------------------------------------------


def step_response(tau_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Ramp to 1.2 x set point in 0.2 s, then decay back as 0.2 exp(-(t - 0.2) / tau)."""
    t_s = np.arange(1300) * DT_S
    force_n = np.where(
        t_s < 0.2,
        1.2 * SETPOINT_N * t_s / 0.2,
        SETPOINT_N * (1 + 0.2 * np.exp(-(t_s - 0.2) / tau_s)),
    )
    return t_s, force_n


def test_step_response_gives_known_peak_overshoot_and_settle_time() -> None:
    t_s, force_n = step_response()
    stats = transition_stats(t_s, force_n, SETPOINT_N)
    assert stats is not None
    assert stats.peak_force_n == pytest.approx(1.2 * SETPOINT_N)
    assert stats.overshoot_fraction == pytest.approx(0.2)
    assert stats.settle_time_s == pytest.approx(0.2 + 0.1 * math.log(4.0), abs=DT_S)


def test_transition_window_runs_from_first_contact_to_half_a_second_into_the_sweep() -> None:
    t_contact_s, force_n = step_response()
    n_move = 200
    phase = np.r_[np.zeros(n_move), np.full(800, PHASES.index("contact")), np.full(600, SWEEP)]
    force = np.r_[np.zeros(n_move), force_n[:800], np.full(600, SETPOINT_N)]
    force[-50] = 1.5 * SETPOINT_N  # 0.55 s into the sweep, outside the window
    log = make_log(1600, phase=phase, true_force_n=force, sensor_fz_n=force)
    transition = score_trial(log)["transition"]
    assert transition["source"] == "contact"
    assert transition["peak_force_n"] == pytest.approx(1.2 * SETPOINT_N)
    assert transition["settle_time_s"] == pytest.approx(0.2 + 0.1 * math.log(4.0), abs=DT_S)
    assert t_contact_s[0] == 0.0


def test_force_that_never_settles_has_no_settle_time_and_says_why() -> None:
    t_s, force_n = step_response(tau_s=10.0)
    assert transition_stats(t_s, force_n, SETPOINT_N).settle_time_s is None
    phase = np.r_[np.full(800, PHASES.index("contact")), np.full(500, SWEEP)]
    metrics = score_trial(make_log(1300, phase=phase, true_force_n=force_n, sensor_fz_n=force_n))
    assert metrics["transition"]["settle_time_s"] is None
    assert "transition.settle_time_s" in {entry["figure"] for entry in metrics["missing"]}


def test_force_below_the_set_point_has_no_overshoot() -> None:
    t_s = np.arange(100) * DT_S
    stats = transition_stats(t_s, np.full(100, 0.97 * SETPOINT_N), SETPOINT_N)
    assert stats.overshoot_fraction == 0.0
    assert stats.settle_time_s == 0.0


# --- alignment ---------------------------------------------------------------------------------


def test_tilt_of_a_known_angle() -> None:
    angle_rad = np.radians(np.linspace(0.0, 10.0, 1001))
    tool_axis = np.column_stack([np.zeros_like(angle_rad), np.sin(angle_rad), np.cos(angle_rad)])
    normal = np.tile([0.0, 0.0, 2.0], (1001, 1))  # length does not matter
    assert tilt_rad(tool_axis, normal) == pytest.approx(angle_rad, abs=1e-12)
    log = make_log(
        1001,
        zx=tool_axis[:, 0],
        zy=tool_axis[:, 1],
        zz=tool_axis[:, 2],
        true_nx=normal[:, 0],
        true_ny=normal[:, 1],
        true_nz=normal[:, 2],
    )
    alignment = score_trial(log)["alignment"]
    assert alignment["mean_tilt_deg"] == pytest.approx(5.0, abs=1e-9)
    assert alignment["max_tilt_deg"] == pytest.approx(10.0, abs=1e-9)


def test_pad_tilt_is_measured_from_the_fitted_plane_normal() -> None:
    angle_rad = np.radians(np.linspace(0.0, 4.0, 401))
    tool_axis = np.column_stack([np.sin(angle_rad), np.zeros_like(angle_rad), np.cos(angle_rad)])
    centre_normal = np.tile([0.0, 0.0, 1.0], (401, 1))
    pad_normal = tool_axis.copy()  # the pad lies flat on the plane fitted under it
    log = make_log(
        401,
        zx=tool_axis[:, 0], zy=tool_axis[:, 1], zz=tool_axis[:, 2],
        true_nx=centre_normal[:, 0], true_ny=centre_normal[:, 1], true_nz=centre_normal[:, 2],
        true_pad_nx=pad_normal[:, 0], true_pad_ny=pad_normal[:, 1], true_pad_nz=pad_normal[:, 2],
    )  # fmt: skip
    alignment = score_trial(log)["alignment"]
    assert alignment["max_tilt_deg"] == pytest.approx(4.0, abs=1e-9)
    assert alignment["max_pad_tilt_deg"] == pytest.approx(0.0, abs=1e-6)


def test_tilt_floor_stats_skip_samples_without_a_fitted_plane() -> None:
    """Centre normals leaning 0, 1, ..., 6 deg from a fitted normal along z; sample 2's fitted
    normal is NaN (its footprint on a line). Mean of the other six: (0+1+3+4+5+6)/6 = 19/6 deg;
    the max, 6 deg, is sample 6 counted among all seven."""
    angle_rad = np.radians(np.arange(7.0))
    centre = np.column_stack([np.sin(angle_rad), np.zeros(7), np.cos(angle_rad)])
    fitted = np.tile([0.0, 0.0, 1.0], (7, 1))
    fitted[2] = np.nan
    stats = angle_stats(tilt_floor_rad(centre, fitted))
    assert stats is not None
    assert (stats.mean_deg, stats.max_deg) == (pytest.approx(19 / 6), pytest.approx(6.0))
    assert (stats.max_index, stats.samples) == (6, 6)


def test_angle_stats_of_no_finite_sample_is_none() -> None:
    assert angle_stats(np.full(3, np.nan)) is None


def test_tiny_tilts_are_resolved() -> None:
    angle_rad = 1e-7
    tilt = tilt_rad(np.array([[np.sin(angle_rad), 0.0, np.cos(angle_rad)]]), np.array([[0, 0, 1]]))
    assert tilt[0] == pytest.approx(angle_rad, rel=1e-6)


# --- ground truth missing (a real robot's log), empty sweep -----------------------------------


def real_robot_log(ground_truth_flag: bool) -> TrialLog:
    n = 400
    u_m = np.linspace(0.2, 0.6, n)
    return make_log(
        n,
        meta={"ground_truth": ground_truth_flag},
        sensor_fz_n=np.full(n, 19.5),
        pos_u_m=u_m,
        pos_v_m=np.zeros(n),
        ref_u_m=u_m,
        ref_v_m=np.zeros(n),
        zx=np.zeros(n),
        zy=np.zeros(n),
        zz=np.ones(n),
        true_force_n=np.full(n, 50.0 if not ground_truth_flag else np.nan),
    )


@pytest.mark.parametrize("ground_truth_flag", [True, False])
def test_log_without_ground_truth_scores_what_it_can_and_lists_the_rest(
    ground_truth_flag: bool,
) -> None:
    metrics = score_trial(real_robot_log(ground_truth_flag), wall_time_s=2.0)
    assert metrics["force"]["source"] == "sensor"
    assert metrics["force"]["mean_n"] == pytest.approx(19.5)
    assert set(metrics["alignment"].values()) == {None}
    assert metrics["coverage"]["covered_fraction"] is None
    assert metrics["trajectory"]["mean_projected_error_m"] == pytest.approx(0.0)
    listed = {entry["figure"] for entry in metrics["missing"]}
    assert {"force", "alignment", "coverage.covered_fraction", "cleanliness"} <= listed
    assert all(entry["reason"] for entry in metrics["missing"])
    assert_every_none_explained(metrics)


def test_trial_aborted_before_the_sweep_gives_none_figures_without_crashing() -> None:
    phase = np.r_[np.zeros(300), np.full(200, PHASES.index("approach")), np.full(50, 6.0)]
    log = make_log(550, phase=phase, sensor_fz_n=np.zeros(550), true_force_n=np.zeros(550))
    metrics = score_trial(log, status="aborted", abort_reason="force limit", wall_time_s=1.0)
    assert metrics["status"] == "aborted"
    assert metrics["abort_reason"] == "force limit"
    for block in ("force", "force_sensor", "trajectory", "transition", "alignment"):
        assert metrics[block]["mean_n" if "force" in block else next(iter(metrics[block]))] is None
    assert metrics["force"]["per_pass"] == []
    assert metrics["force"]["setpoint_n"] == SETPOINT_N
    assert_every_none_explained(metrics)
    json.dumps(metrics, allow_nan=False)
    judged = {row.criterion: row.passed for row in verdict(metrics) if row.passed is not None}
    assert judged == {"safety.normal.max_n": True}  # the whole trial's peak: 0 N, no true_f*


def test_an_unknown_status_is_refused() -> None:
    with pytest.raises(ValueError, match="status"):
        score_trial(make_log(10), status="crashed")


# --- timing, JSON, verdict, run folder ---------------------------------------------------------


def test_timing_figures() -> None:
    log = make_log(2001, meta={"log_every": 2})
    timing = score_trial(log, wall_time_s=4.0)["timing"]
    assert timing["sim_time_s"] == pytest.approx(2.0)
    assert timing["control_steps"] == 4002
    assert timing["real_time_factor"] == pytest.approx(0.5)


def test_the_kernels_warm_up_is_reported_apart_from_the_loops_time() -> None:
    timing = score_trial(make_log(2001), wall_time_s=4.0, jit_warmup_s=3.0)["timing"]
    assert timing["jit_warmup_s"] == 3.0
    assert timing["wall_time_s"] == 4.0
    assert timing["real_time_factor"] == pytest.approx(0.5)  # 2 s simulated in 4 s of loop


def good_metrics() -> dict[str, Any]:
    n = 2000
    u_m = np.linspace(0.1, 0.9, n)
    region = {"u_min_m": 0.3, "u_max_m": 0.6, "v_min_m": 0.9, "v_max_m": 1.1}
    log = make_log(
        n,
        meta={"region": region},
        true_force_n=np.full(n, 20.2),
        sensor_fz_n=np.full(n, 20.1),
        pos_u_m=u_m,
        pos_v_m=np.full(n, 0.0005),
        ref_u_m=u_m,
        ref_v_m=np.zeros(n),
        zx=np.zeros(n),
        zy=np.zeros(n),
        zz=np.ones(n),
        true_nx=np.zeros(n),
        true_ny=np.zeros(n),
        true_nz=np.ones(n),
        true_pad_nx=np.zeros(n),
        true_pad_ny=np.zeros(n),
        true_pad_nz=np.ones(n),
    )
    return score_trial(log, soil=stroke_soil(), wall_time_s=1.0)


def test_verdict_uses_the_default_tolerances() -> None:
    rows = {row.criterion: row for row in verdict(good_metrics())}
    assert rows["force.std_n"].bound == pytest.approx(DEFAULT_TOLERANCES.force_std_fraction * 20)
    assert rows["force.std_n"].passed is True
    assert rows["force_sensor.std_n"].bound == pytest.approx(0.03 * 20)
    assert rows["trajectory.mean_projected_error_m"].value == pytest.approx(0.0005)
    assert rows["trajectory.mean_projected_error_m"].passed is True
    assert rows["alignment.max_pad_tilt_deg"].passed is True
    assert rows["coverage.covered_fraction"].passed is False  # 25 % covered, at least 99.5 % asked
    assert rows["coverage.image_covered_fraction"].passed is None  # no images: not judged


def test_verdict_shows_both_tilts_and_judges_the_one_from_the_plane_under_the_pad() -> None:
    """The cab's dome: 3.9 deg from the centre normal is shown, not judged (its geometric floor
    there is 3.8 deg); 1.1 / 1.25 from the plane under the pad are judged against 1 / 3 deg.
    Four different values, so a figure shown or judged in another's place shows."""
    alignment = {
        "mean_tilt_deg": 0.54,
        "max_tilt_deg": 3.9,
        "mean_pad_tilt_deg": 1.1,
        "max_pad_tilt_deg": 1.25,
    }
    rows = {row.criterion: row for row in verdict({"alignment": alignment})}
    judged = [rows[f"alignment.{key}"] for key in alignment]
    assert [(row.value, row.bound, row.passed) for row in judged] == [
        (0.54, None, None),
        (3.9, None, None),
        (1.1, 1.0, False),
        (1.25, 3.0, True),
    ]


def test_verdict_labels_name_the_normal_each_tilt_is_measured_from() -> None:
    labels = [CRITERION_LABELS[f"alignment.{key}"] for key in ("mean_tilt_deg", "max_tilt_deg")]
    pad_labels = [
        CRITERION_LABELS[f"alignment.{key}"] for key in ("mean_pad_tilt_deg", "max_pad_tilt_deg")
    ]
    assert all("pad centre" in label for label in labels)
    assert all("plane under the pad" in label for label in pad_labels)
    assert [label.split()[0] for label in labels + pad_labels] == ["mean", "max", "mean", "max"]


def test_verdict_judges_the_touch_maps_surface_not_its_pad_figures() -> None:
    """1.1 / 2.5 mm against the true surface are judged against 1 / 3 mm; the pad plane's
    0.4 / 0.7 mm are not judged (the pad's estimate against itself)."""
    touch_map = {
        "rms_error_m": 0.0011,
        "max_error_m": 0.0025,
        "pad_rms_error_m": 0.0004,
        "pad_max_error_m": 0.0007,
    }
    rows = {row.criterion: row for row in verdict({"touch_map": touch_map})}
    judged = [rows[f"touch_map.{key}"] for key in ("rms_error_m", "max_error_m")]
    assert [(row.value, row.bound, row.passed) for row in judged] == [
        (0.0011, 0.001, False),
        (0.0025, 0.003, True),
    ]
    assert not any(criterion.startswith("touch_map.pad_") for criterion in rows)
    assert "true surface" in CRITERION_LABELS["touch_map.rms_error_m"]


def test_metrics_are_strict_json_and_round_trip(tmp_path: Path) -> None:
    metrics = good_metrics()
    write_metrics(tmp_path, metrics)
    assert read_metrics(tmp_path) == metrics
    for key in ("status", "abort_reason", "force", "force_sensor", "trajectory", "coverage"):
        assert key in metrics
    for key in ("cleanliness", "transition", "alignment", "timing", "missing"):
        assert key in metrics


def test_score_run_dir_reads_the_saved_run(tmp_path: Path) -> None:
    log = make_log(300, true_force_n=np.full(300, 20.0), sensor_fz_n=np.full(300, 20.0))
    writer = LogWriter(tmp_path / "trial.parquet", BASE_COLUMNS, log.meta, rows_per_group=128)
    for row in log.stack(*BASE_COLUMNS):
        writer.append(row)
    writer.close()
    soil = stroke_soil()
    np.savez(
        tmp_path / "soil.npz",
        remaining=soil.remaining,
        initial=soil.initial,
        wiped=soil.wiped,
        cell_m=soil.cell_m,
        u0_m=soil.u0_m,
        v0_m=soil.v0_m,
    )
    metrics = score_run_dir(tmp_path, "completed", None, wall_time_s=0.5)
    assert metrics["force"]["mean_n"] == pytest.approx(20.0)
    assert metrics["coverage"]["image_covered_fraction"] is None
    assert metrics["timing"]["control_steps"] == 300


# --- safety (the true force against the limit, the whole trial) -------------------------------


def test_limit_stats_time_a_pulse_over_the_limit() -> None:
    force = np.full(1000, 20.0)
    force[100:109] = 34.5  # a 9 ms snag
    force[500:503] = 31.0  # and a 3 ms one
    stats = limit_stats(force, 30.0, DT_S)
    assert stats is not None
    assert stats.max_n == 34.5
    assert stats.max_fraction == pytest.approx(34.5 / 30.0)
    assert stats.over_limit_s == pytest.approx(0.012)
    assert stats.longest_over_limit_s == pytest.approx(0.009)


def test_safety_block_takes_the_magnitude_of_the_net_contact_force() -> None:
    # 16 N along the normal and 12 N sideways: 20 N in all, under a 25 N limit; the normal part
    # alone would hide a 36 N snag that is mostly sideways.
    n = 200
    fx = np.full(n, 16.0)
    fy = np.full(n, 12.0)
    fy[50:60] = 34.0
    log = make_log(
        n,
        meta={"force_limit_n": 25.0},
        true_fx_n=fx, true_fy_n=fy, true_fz_n=np.zeros(n), true_force_n=fx,
        sensor_fx_n=np.zeros(n), sensor_fy_n=np.zeros(n), sensor_fz_n=fx,
    )  # fmt: skip
    safety = score_trial(log)["safety"]
    assert safety["limit_n"] == 25.0
    assert safety["total"]["max_n"] == pytest.approx(math.hypot(16.0, 34.0))
    assert safety["total"]["over_limit_s"] == pytest.approx(10 * DT_S)
    assert safety["normal"]["max_n"] == 16.0
    assert safety["normal"]["over_limit_s"] == 0.0
    assert safety["sensor"]["max_n"] == 16.0


def test_a_link_on_the_vehicle_fails_the_verdict_while_the_tool_feels_nothing() -> None:
    link_n = np.r_[np.zeros(400), np.full(100, 45.0), np.zeros(500)]
    log = make_log(1000, true_link_force_n=link_n, true_fx_n=np.zeros(1000),
                   true_fy_n=np.zeros(1000), true_fz_n=np.zeros(1000))  # fmt: skip
    metrics = score_trial(log, status="completed", abort_reason=None, wall_time_s=1.0)
    links = metrics["safety"]["links_on_vehicle"]
    assert links == {"max_n": 45.0, "touching_s": pytest.approx(100 * DT_S)}
    judged = {row.criterion: row.passed for row in verdict(metrics)}
    assert judged["safety.links_on_vehicle.max_n"] is False
    assert judged["safety.total.max_n"] is True


def test_no_link_on_the_vehicle_passes_and_a_log_without_the_column_is_not_judged() -> None:
    clear = make_log(1000, true_link_force_n=np.zeros(1000))
    metrics = score_trial(clear, status="completed", abort_reason=None, wall_time_s=1.0)
    assert {r.criterion: r.passed for r in verdict(metrics)}["safety.links_on_vehicle.max_n"]
    older = make_log(1000)
    del older.columns["true_link_force_n"]
    metrics = score_trial(older, status="completed", abort_reason=None, wall_time_s=1.0)
    assert metrics["safety"]["links_on_vehicle"] is None
    assert "safety.links_on_vehicle" in {entry["figure"] for entry in metrics["missing"]}
