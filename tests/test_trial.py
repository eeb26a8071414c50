"""End-to-end trials: short ones on a plane, judged by the trial's own metrics (Sec. 4)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from cabclean.arm.mjcf import ArmModelError
from cabclean.arm.placement import PlacementError
from cabclean.cli.common import load_trial_config
from cabclean.config import ConfigError, load_config
from cabclean.log import PHASES, read_log
from cabclean.metrics.verdict import figure
from cabclean.planning.job import plan_job
from cabclean.runner import run_trial
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop
from cabclean.stop_reasons import stop_kind

REPO = Path(__file__).resolve().parents[1]
PATCH = ["task.scope=patch"]  # task.region alone, from the fixed base
SMALL_PLANE = [
    *PATCH,
    "surface.kind=plane",
    "prior.plan_radius_m=null",  # the robot is told a flat plate
    "prior.slope_deg=0",
    "output.report=false",
    "task.region.u_min_m=0.45",
    "task.region.u_max_m=0.80",
    "task.region.v_min_m=1.05",
    "task.region.v_max_m=1.23",
]


@pytest.fixture(scope="module")
def plane_trial(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("plane")
    return run_trial(load_config(None, SMALL_PLANE), out, progress=False)


# The bounds below are about twice what this trial measured when they were set (issue 11),
# not the spec's: a regression of the controller shows here long before it breaks the spec.
# Measured: true force std 0.24 N, RMS error 0.24 N, mean 19.987 N; sensor std 0.24 N; mean /
# max projected error 0.31 / 2.0 mm; tracking 0.62 mm; tilt 0.14 / 0.59 deg; overshoot 4.5 %;
# true total force peak 22.0 N; coverage and cleanliness 100 %.


def test_short_plane_trial_completes_through_every_phase(plane_trial) -> None:
    assert plane_trial.status == "completed", plane_trial.abort_reason
    phases = set(read_log(plane_trial.out_dir / "trial.parquet")["phase"].astype(int))
    assert {PHASES.index(p) for p in ("move", "approach", "contact", "sweep", "retract")} <= phases


def test_sensor_force_holds_the_set_point(plane_trial) -> None:
    force = plane_trial.metrics["force_sensor"]
    assert abs(force["mean_n"] - 20.0) < 0.02
    assert force["std_n"] <= 0.5


def test_true_contact_force_mean_is_the_set_point(plane_trial) -> None:
    assert abs(plane_trial.metrics["force"]["mean_n"] - 20.0) <= 0.03


def test_true_contact_force_spread_and_rms_error_stay_near_a_percent(plane_trial) -> None:
    force = plane_trial.metrics["force"]
    assert force["source"] == "contact"
    assert force["std_n"] <= 0.5
    assert force["rms_error_n"] <= 0.5


def test_first_contact_overshoots_the_set_point_by_under_ten_percent(plane_trial) -> None:
    assert plane_trial.metrics["transition"]["overshoot_fraction"] <= 0.09


def test_projected_path_follows_the_raster_within_a_millimetre(plane_trial) -> None:
    trajectory = plane_trial.metrics["trajectory"]
    assert trajectory["mean_projected_error_m"] <= 0.6e-3
    assert trajectory["max_projected_error_m"] <= 3e-3  # twice the measure is over the spec's
    assert trajectory["mean_tracking_error_m"] <= 1.2e-3


def test_pad_stays_flat_on_the_plane(plane_trial) -> None:
    alignment = plane_trial.metrics["alignment"]
    assert alignment["mean_tilt_deg"] <= 0.3
    assert alignment["max_tilt_deg"] <= 1.2


def test_true_total_force_stays_well_under_the_limit(plane_trial) -> None:
    safety = plane_trial.metrics["safety"]
    assert safety["limit_n"] == 30.0
    assert safety["total"]["max_n"] <= 24.0
    assert safety["total"]["over_limit_s"] == 0.0


def test_a_slower_controller_holds_its_torque_over_the_physics_steps_between() -> None:
    config = load_config(None, [*SMALL_PLANE, "output.images=false", "control.rate_hz=250"])
    loop = TrialLoop(config, build_cell(*plan_job(config)))
    physics_step = loop._physics_step
    torques: list[np.ndarray] = []

    def recorded(first: bool) -> None:
        torques.append(loop.data.ctrl[loop.cell.arm.actuator_ids].copy())
        physics_step(first)

    loop._physics_step = recorded  # type: ignore[method-assign]
    for step in range(1, 4):
        loop.step(interrupt=False)
        assert loop.data.time == pytest.approx(0.004 * step)
        assert loop.physics_steps == 4 * step
        assert all(np.array_equal(tau, torques[-4]) for tau in torques[-4:])
    assert not np.array_equal(torques[-4], torques[-8])  # a new torque each control step


def test_a_500_hz_controller_with_4_ms_latency_keeps_the_trial_bounds(tmp_path: Path) -> None:
    """UR's RTDE rate and a latency of 2 ms each way: the bounds of the 1 kHz trial above."""
    extra = ["output.images=false", "control.rate_hz=500", "faults.delay_s=0.002"]
    result = run_trial(load_config(None, [*SMALL_PLANE, *extra]), tmp_path, progress=False)
    metrics = result.metrics
    assert result.status == "completed", result.abort_reason
    assert metrics["force"]["std_n"] <= 0.5 and abs(metrics["force"]["mean_n"] - 20.0) <= 0.05
    assert metrics["trajectory"]["mean_projected_error_m"] <= 0.6e-3
    assert metrics["alignment"]["max_pad_tilt_deg"] <= 1.2
    assert metrics["transition"]["overshoot_fraction"] <= 0.09
    assert metrics["timing"]["control_steps"] == pytest.approx(
        500 * metrics["timing"]["sim_time_s"], abs=2
    )


def test_a_control_rate_off_the_physics_steps_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"control\.rate_hz"):
        load_config(None, ["control.rate_hz=300"])


def test_the_default_force_cleans_the_whole_region(plane_trial) -> None:
    assert plane_trial.metrics["coverage"]["covered_fraction"] >= 0.999
    assert plane_trial.metrics["cleanliness"]["removed_fraction"] >= 0.999


def test_half_the_force_leaves_soil_behind(tmp_path: Path) -> None:
    # 10 N spreads 1000 Pa over the pad, the soil's adhesion pressure: only where the pressure
    # rises above it (the passes' overlaps, pressure ripple) does soil come off. Measured when
    # set: 46 % covered, 57 % removed.
    config = load_config(None, [*SMALL_PLANE, "output.images=false", "task.force_n=10"])
    result = run_trial(config, tmp_path, progress=False)
    assert result.status == "completed", result.abort_reason
    assert result.metrics["force"]["mean_n"] == pytest.approx(10.0, abs=0.05)
    assert result.metrics["cleanliness"]["removed_fraction"] <= 0.8
    assert result.metrics["coverage"]["covered_fraction"] <= 0.8


def test_on_a_plane_the_fitted_plane_under_the_pad_is_the_plane(plane_trial) -> None:
    log = read_log(plane_trial.out_dir / "trial.parquet")
    sweep = log["phase"] == PHASES.index("sweep")
    centre = log.stack("true_nx", "true_ny", "true_nz")[sweep]
    fitted = log.stack("true_pad_nx", "true_pad_ny", "true_pad_nz")[sweep]
    assert np.abs(fitted - centre).max() < 1e-9
    alignment = plane_trial.metrics["alignment"]
    assert alignment["max_pad_tilt_deg"] == pytest.approx(alignment["max_tilt_deg"], abs=1e-6)


def test_grid_and_image_coverage_agree_within_one_point(plane_trial) -> None:
    coverage = plane_trial.metrics["coverage"]
    assert abs(coverage["covered_fraction"] - coverage["image_covered_fraction"]) <= 0.01


def test_trial_folder_holds_config_log_soil_images_and_metrics(plane_trial) -> None:
    names = {p.name for p in plane_trial.out_dir.iterdir()}
    expected = {"config.yaml", "trial.parquet", "soil.npz", "metrics.json", "before.png"}
    assert expected | {"after.png", "clean.png", "region_mask.png"} <= names
    saved = json.loads((plane_trial.out_dir / "metrics.json").read_text())
    assert saved["status"] == "completed"


def _cleans_the_plane_as_the_seven_dof_arm_measured(result) -> None:
    """The 7-DoF arm's short plane trial within about twice what it measured on 2026-12-20:
    true force spread 0.077 N, mean / max projected error 0.27 / 1.63 mm, tracking 0.50 mm,
    mean / max pad tilt 0.13 / 0.57 deg, overshoot 4.7 %, every cell covered."""
    assert result.status == "completed", result.abort_reason
    figures = {key: figure(result.metrics, key) for key in SEVEN_DOF_BOUNDS}
    assert {k: v for k, v in figures.items() if not v <= SEVEN_DOF_BOUNDS[k]} == {}
    assert result.metrics["coverage"]["covered_fraction"] >= 0.995


SEVEN_DOF_BOUNDS = {
    "force.std_n": 0.15,
    "trajectory.mean_projected_error_m": 0.0005,
    "trajectory.max_projected_error_m": 0.003,
    "trajectory.mean_tracking_error_m": 0.001,
    "alignment.mean_pad_tilt_deg": 0.3,
    "alignment.max_pad_tilt_deg": 1.2,
    "transition.overshoot_fraction": 0.08,
}


def test_seven_dof_arm_completes_a_short_plane_trial(tmp_path: Path) -> None:
    config = load_trial_config(REPO / "configs" / "arm7_plane.yaml", [*SMALL_PLANE[1:]])
    result = run_trial(config, tmp_path, progress=False)
    _cleans_the_plane_as_the_seven_dof_arm_measured(result)
    assert result.metrics["force_sensor"]["std_n"] <= 0.03 * 20.0


# The user's 7-DoF arm of issue 12: straight up (all zeros, a singular seed), and pointing down
# at a table in front (shoulder 0.5, elbow 1.9, wrist 0.74 rad: the pitches add up to pi).
HOME_POSTURES = {"straight-up": [0.0] * 7, "down-at-a-table": [0, 0.5, 0, 1.9, 0, 0.7416, 0]}


@pytest.mark.parametrize("home_q", HOME_POSTURES.values(), ids=HOME_POSTURES.keys())
def test_seven_dof_arm_from_another_home_posture_completes(
    tmp_path: Path, home_q: list[float]
) -> None:
    overrides = [*SMALL_PLANE[1:], "output.images=false", f"robot.home_q={home_q}"]
    config = load_trial_config(REPO / "configs" / "arm7_plane.yaml", overrides)
    result = run_trial(config, tmp_path, progress=False)
    _cleans_the_plane_as_the_seven_dof_arm_measured(result)


def test_force_limit_aborts_with_a_retract_and_its_reason(tmp_path: Path) -> None:
    limit = ["safety.force_limit_factor=1.01"]  # the contact ramp overshoots 1 %: a safety stop
    config = load_config(None, [*SMALL_PLANE, "output.images=false", *limit])
    result = run_trial(config, tmp_path, progress=False)
    assert result.status == "aborted"
    assert result.abort_reason is not None and "above the limit" in result.abort_reason
    log = read_log(tmp_path / "trial.parquet")
    assert PHASES.index("abort") in set(log["phase"].astype(int))
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "aborted"


def _stop_row(log) -> int:
    """The row of the step that stopped the trial: the first in the abort phase."""
    return int(np.flatnonzero(log["phase"].astype(int) == PHASES.index("abort"))[0])


def test_a_force_stop_quotes_the_logged_force_at_its_step(tmp_path: Path) -> None:
    limit = ["safety.force_limit_factor=1.01", "sim.log_every=10"]  # the stop's row is logged
    config = load_config(None, [*SMALL_PLANE, "output.images=false", *limit])
    result = run_trial(config, tmp_path, progress=False)
    assert stop_kind(result.abort_reason or "") == "force limit"
    quoted_n = float(re.search(r"force (\S+) N above", result.abort_reason or "")[1])
    log = read_log(tmp_path / "trial.parquet")
    raw_n = np.linalg.norm(
        log.stack("sensor_raw_fx_n", "sensor_raw_fy_n", "sensor_raw_fz_n"), axis=1
    )
    assert quoted_n == pytest.approx(raw_n[_stop_row(log)], abs=0.05)
    assert raw_n[_stop_row(log)] > 1.01 * 20.0  # the row holds the force over the limit


def test_the_pads_upper_edge_over_the_wash_line_stops_the_trial(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The line at 1.20 m: under the top pass's pad edge (the region's top, 1.23 m), over its
    # centre (1.18 m). The configuration and the cell's builder refuse such a line, so it is
    # put in past both checks, as a fault that lifted the pad towards the line would bring it.
    monkeypatch.setattr("cabclean.sim.scene.check_region_on_surface", lambda *args: None)
    config = load_config(None, [*SMALL_PLANE, "output.images=false"])
    surface = config.surface.model_copy(update={"wash_line_m": 1.20})
    result = run_trial(config.model_copy(update={"surface": surface}), tmp_path, progress=False)
    assert stop_kind(result.abort_reason or "") == "wash line crossed"
    quoted_m = float(re.search(r"height of (\S+) m", result.abort_reason or "")[1])
    log = read_log(tmp_path / "trial.parquet")
    stop = _stop_row(log)
    assert quoted_m == pytest.approx(log["pad_top_m"][stop], abs=5e-4)
    assert quoted_m > 1.20 > np.max(log["pz_m"][: stop + 1]) + 0.01


def test_a_pad_snagged_in_the_3_cm_gap_stops_with_the_true_total_force_within_the_limit(
    tmp_path: Path,
) -> None:
    # The fault table's gap row (benchmarks/faults.py): a cell jams against the gap's far edge
    # and the sideways force rises by up to 4 N a millisecond; the stop must come before the
    # true net contact force, the whole of it, passes the limit.
    quiet = ["output.report=false", "output.images=false"]
    config = load_config(REPO / "configs" / "patch.yaml", [*quiet, "surface.gap_width_m=0.03"])
    result = run_trial(config, tmp_path, progress=False)
    assert result.status == "aborted" and "the pad snagged" in (result.abort_reason or "")
    safety = result.metrics["safety"]
    assert safety["limit_n"] == config.safety.force_limit_factor * config.task.force_n
    assert safety["total"]["max_n"] <= safety["limit_n"]
    log = read_log(tmp_path / "trial.parquet")
    true_total_n = np.linalg.norm(
        np.column_stack([log["true_fx_n"], log["true_fy_n"], log["true_fz_n"]]), axis=1
    )
    assert np.nanmax(true_total_n) <= safety["limit_n"]


def test_missing_flange_names_what_exists() -> None:
    with pytest.raises(ArmModelError, match=r"robot\.flange: no site or body 'tool0'.*flange"):
        build_cell(*plan_job(load_config(None, [*PATCH, "robot.flange=tool0"])))


def test_arm_without_hinge_joints_is_refused(tmp_path: Path) -> None:
    model = tmp_path / "slider.xml"
    model.write_text(
        "<mujoco><worldbody><body name='base'><joint type='slide'/><geom size='.1'/>"
        "<site name='flange'/></body></worldbody></mujoco>"
    )
    with pytest.raises(ArmModelError, match="no hinge joints"):
        build_cell(*plan_job(load_config(None, [*PATCH, f"robot.mjcf={model}"])))


def test_non_positive_pad_stiffness_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"tool\.pad_stiffness_n_m"):
        load_config(None, ["tool.pad_stiffness_n_m=0"])


def test_region_out_of_reach_names_the_placement() -> None:
    with pytest.raises(PlacementError, match=r"robot\.base_pos_m: .*\(u, v\) = "):
        build_cell(*plan_job(load_config(None, [*PATCH, "robot.base_pos_m=[-2.5, 0.62, 1.02]"])))


FLAT_PRIOR = ("prior.plan_radius_m=null", "prior.slope_deg=0")  # the robot is told a flat plate
PLANE_PATCH = (*PATCH, "surface.kind=plane", *FLAT_PRIOR, "output.report=false")
# A patch swept slowly enough (about 5 minutes simulated) that a signal 3 s into the loop lands
# mid-trial even at 20x real time.
SLOW_PLANE_PATCH = (*PLANE_PATCH, "task.speed_m_s=0.01", "output.images=false")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_trial_still_writes_log_and_aborted_metrics(
    signum: signal.Signals, tmp_path: Path
) -> None:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    command = [sys.executable, "-m", "cabclean.cli", "run", "--out", str(tmp_path)]
    process = subprocess.Popen(
        [*command, *(arg for key in SLOW_PLANE_PATCH for arg in ("--set", key))],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while not (tmp_path / "trial.parquet").exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(3.0)
    process.send_signal(signum)
    process.wait(timeout=60)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["status"] == "aborted"
    assert metrics["abort_reason"] == "interrupted"
    assert len(read_log(tmp_path / "trial.parquet")) > 0


def test_video_has_one_frame_per_period_of_sim_time(tmp_path: Path) -> None:
    video = ["output.video=true", "output.video_fps=2", "output.images=false"]
    result = run_trial(load_config(None, [*SMALL_PLANE, *video]), tmp_path, progress=False)
    frames = imageio.get_reader(tmp_path / "trial.mp4").count_frames()
    sim_time_s = result.metrics["timing"]["sim_time_s"]
    assert abs(frames - sim_time_s * 2) <= 1


def test_a_video_leaves_the_trial_as_it_was_and_the_sweep_compiled(tmp_path: Path) -> None:
    video = ["output.video=true", "output.video_fps=5", "output.images=false"]
    plain_config = load_config(None, [*SMALL_PLANE, "output.images=false"])
    plain = run_trial(plain_config, tmp_path / "a", progress=False)
    filmed = run_trial(load_config(None, [*SMALL_PLANE, *video]), tmp_path / "b", progress=False)
    assert filmed.metrics["timing"]["compiled_steps"] > 0
    assert filmed.metrics["timing"]["compiled_steps"] == plain.metrics["timing"]["compiled_steps"]
    without, with_video = (
        read_log(tmp_path / "a" / "trial.parquet"),
        read_log(tmp_path / "b" / "trial.parquet"),
    )
    for column in ("t_s", "sensor_fz_n", "px_m", "py_m", "pz_m", "true_fz_n"):
        assert np.array_equal(without[column], with_video[column]), column


@pytest.mark.parametrize("prior_error_m", [-0.03, 0.03])
def test_a_wrong_prior_depth_moves_the_approach_not_the_outcome(
    prior_error_m: float, tmp_path: Path
) -> None:
    # The plane lies at depth 0; the robot is told it lies at prior_error_m (-: nearer, +:
    # farther). The approach must start the stand-off (5 cm) from where it was told, so it
    # travels 5 cm - prior_error_m to the real surface, and still ends well.
    told = [f"task.surface_depth_m={prior_error_m}", "output.images=false"]
    result = run_trial(load_config(None, [*SMALL_PLANE, *told]), tmp_path, progress=False)
    assert result.status == "completed", result.abort_reason
    assert result.metrics["safety"]["total"]["max_n"] <= result.metrics["safety"]["limit_n"]
    log = read_log(tmp_path / "trial.parquet")
    approach = np.flatnonzero(log["phase"] == PHASES.index("approach"))
    start_depth_m = log["pos_depth_m"][approach[0]]
    assert start_depth_m == pytest.approx(prior_error_m - 0.05, abs=2e-3)
    first_contact = np.flatnonzero(log["phase"] == PHASES.index("contact"))[0]
    travel_m = log["pos_depth_m"][first_contact] - start_depth_m
    assert travel_m == pytest.approx(0.05 - prior_error_m, abs=2e-3)  # + a 2 N squash, 0.7 mm


def test_a_state_mujoco_resets_as_not_a_number_stops_the_stack_as_diverged() -> None:
    # MuJoCo resets a state with a NaN at the next step, and warns: the trial must not go on
    # from the reset as if nothing had happened.
    config = load_config(None, SMALL_PLANE)
    loop = TrialLoop(config, build_cell(*plan_job(config)))
    loop.step(interrupt=False)
    assert loop.stack.abort_reason is None
    loop.data.qvel[-1] = np.nan  # the last entry: a sponge cell, not the arm
    loop.step(interrupt=False)
    assert loop.stack.abort_reason == "simulation diverged (MuJoCo found and reset a bad qvel)"
