"""The whole-front job on a reduced front: two stations on the rail, one patch each.

The reduced front is the default cab's prior cut to 1.0 m wide and 0.34 m high (below a wash line
at 1.3 m): the station planner gives two columns, so the job cleans two patches with a transfer
and a rail move between them, in about 38 s simulated. The same job runs on the default cab, on a
cab whose true shape is not the prior's, and on a plane. The figures are checked against what
MuJoCo reports by other routes: the carriage's travel, the tool's net contact force in the free
moves, the soil map itself in the seam between the two patches.
"""

from __future__ import annotations

import contextlib
import json
import shutil
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from cabclean.arm.mjcf import ARM_PREFIX
from cabclean.config import load_config
from cabclean.log import PHASES, TrialLog, read_log
from cabclean.metrics.coverage import CLEAN_BELOW, SoilRecord, load_soil, widest_gap_m
from cabclean.metrics.job import time_split_s, worst_patch_figures
from cabclean.planning.job import front_plan, plan_job
from cabclean.run_files import TrialResult
from cabclean.runner import run_trial
from cabclean.sim.render import follow_view, set_free_camera
from cabclean.sim.scene import SURFACE_GEOM, build_cell
from cabclean.sim.trial import TrialLoop, passive_viewer
from cabclean.sweep import parse_grid, plan_sweep, run_sweep, write_summary_csv

REDUCED_FRONT = [  # two columns of one row: two stations, two patches
    "prior.width_m=1.0",
    "prior.bottom_m=0.9",
    "surface.wash_line_m=1.3",
    "task.speed_m_s=0.2",
    "output.report=false",
]
OTHER_CAB = [  # the truth differs from the prior: flatter in plan, leaning from lower, headlights
    "surface.cab_front.plan_radius_m=3.0",  # in both patches
    "surface.cab_front.slope_start_m=1.2",
    "surface.cab_front.slope_deg=15",
    "surface.cab_front.headlight_u_m=0.25",
    "surface.cab_front.headlight_v_m=1.1",
    "output.images=false",
]
PLANE = [  # a flat plate wide enough for the reduced front, and a prior that says so
    "surface.kind=plane",
    "surface.center_u_m=0.0",
    "surface.width_m=1.3",
    "surface.center_v_m=1.1",
    "surface.height_m=0.7",
    "prior.plan_radius_m=null",
    "prior.slope_deg=0",
    "output.images=false",
]


def run(tmp_path_factory: pytest.TempPathFactory, name: str, overrides: list[str]) -> TrialResult:
    config = load_config(None, [*REDUCED_FRONT, *overrides])
    return run_trial(config, tmp_path_factory.mktemp(name), progress=False)


@pytest.fixture(scope="module")
def cab_job(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    return run(tmp_path_factory, "cab", [])


@pytest.fixture(scope="module")
def other_cab_job(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    return run(tmp_path_factory, "other_cab", OTHER_CAB)


@pytest.fixture(scope="module")
def plane_job(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    return run(tmp_path_factory, "plane", PLANE)


@pytest.fixture(scope="module", params=["cab", "other_cab", "plane"])
def job(request: pytest.FixtureRequest) -> TrialResult:
    result: TrialResult = request.getfixturevalue(f"{request.param}_job")
    return result


def log_of(result: TrialResult) -> TrialLog:
    return read_log(result.out_dir / "trial.parquet")


def rows_in(log: TrialLog, *phases: str) -> np.ndarray:
    return np.isin(log["phase"], [PHASES.index(phase) for phase in phases])


# --- the job runs ---------------------------------------------------------------------------------
def test_the_job_cleans_both_patches_from_their_stations(job: TrialResult) -> None:
    assert job.status == "completed", job.abort_reason
    assert [patch["status"] for patch in job.metrics["patches"]] == ["completed", "completed"]
    assert [patch["station"] for patch in job.metrics["patches"]] == [0, 1]
    assert job.metrics["job"]["stations"] == 2


def test_the_base_rides_the_rail_as_far_as_the_stations_lie_apart(cab_job: TrialResult) -> None:
    """The pad, held still relative to the base, travels with the carriage along world y."""
    log = log_of(cab_job)
    rail = rows_in(log, "rail")
    assert rail.any()
    p_0 = log.stack("px_m", "py_m", "pz_m")[rail]
    stations = front_plan(load_config(None, REDUCED_FRONT)).stations
    apart_m = float(np.linalg.norm(stations[1].base_m - stations[0].base_m))
    assert p_0[-1, 1] - p_0[0, 1] == pytest.approx(apart_m, abs=0.002)
    assert np.ptp(p_0[:, 0]) < 0.002 and np.ptp(p_0[:, 2]) < 0.002  # only along the rail


def test_nothing_touches_the_tool_in_free_moves_and_rail_moves(job: TrialResult) -> None:
    log = log_of(job)
    free = rows_in(log, "move", "rail")
    net_n = np.linalg.norm(log.stack("true_fx_n", "true_fy_n", "true_fz_n")[free], axis=1)
    assert free.sum() > 1000 and np.max(net_n) == 0.0


def test_the_highest_contact_is_the_pads_upper_edge_under_the_wash_line(job: TrialResult) -> None:
    # The pad lies on the top patch's plane (leaning back), its x axis down it: the face's upper
    # edge rises half a pad times the plane's rise above S, the centre of the face.
    log = log_of(job)
    touching = np.isfinite(log["true_contact_top_m"])
    top_patch = int(log["patch_index"][touching][np.argmax(log["pz_m"][touching])])
    rise = np.asarray(log.meta["patches"][top_patch]["plane"]["R_0P"])[2, 1]
    edge_m = np.max(log["pz_m"][touching]) + 0.5 * log.meta["pad_width_m"] * rise
    highest_m = job.metrics["job"]["max_contact_height_m"]
    assert job.metrics["job"]["max_contact_height_source"] == "contact"
    assert highest_m == pytest.approx(edge_m, abs=0.002)
    assert highest_m < log.meta["wash_line_m"]


# --- every patch within bounds near what it measures (2x, see BENCHMARKS.md) ---------------------
def patch_figures(result: TrialResult) -> list[dict[str, Any]]:
    return list(result.metrics["patches"])


def test_every_patch_holds_the_force_within_two_percent(job: TrialResult) -> None:
    for patch in patch_figures(job):
        assert abs(patch["force"]["mean_n"] - 20.0) < 0.2
        assert patch["force"]["std_n"] < 0.8, patch["index"]  # measured 0.40 N on the cab


def test_every_patch_follows_its_raster_within_a_millimetre(job: TrialResult) -> None:
    for patch in patch_figures(job):
        trajectory = patch["trajectory"]
        assert trajectory["mean_projected_error_m"] < 0.001  # measured 0.47 mm
        assert trajectory["max_projected_error_m"] < 0.003  # measured 2.1 mm
        assert trajectory["mean_tracking_error_m"] < 0.0016  # measured 0.80 mm


def test_every_patch_keeps_the_pad_flat_and_lands_softly(job: TrialResult) -> None:
    for patch in patch_figures(job):
        assert patch["alignment"]["max_pad_tilt_deg"] < 2.0  # measured 0.73 deg on the cab
        assert patch["transition"]["overshoot_fraction"] < 0.09  # measured 4.7 %


def test_the_job_figures_are_the_worst_patch_and_the_whole_sweep(cab_job: TrialResult) -> None:
    metrics = cab_job.metrics
    patches = patch_figures(cab_job)
    worst = metrics["job"]["worst"]
    assert worst["force_std_n"] == max(patch["force"]["std_n"] for patch in patches)
    assert metrics["transition"]["overshoot_fraction"] == max(
        patch["transition"]["overshoot_fraction"] for patch in patches
    )
    mean_projected = [patch["trajectory"]["mean_projected_error_m"] for patch in patches]
    assert min(mean_projected) <= metrics["trajectory"]["mean_projected_error_m"]
    assert metrics["trajectory"]["mean_projected_error_m"] <= max(mean_projected)


# --- coverage on one soil map ---------------------------------------------------------------------
def test_the_whole_target_is_cleaned_seam_included(cab_job: TrialResult) -> None:
    metrics = cab_job.metrics
    assert metrics["coverage"]["covered_fraction"] >= 0.999
    assert metrics["coverage"]["image_covered_fraction"] >= 0.995
    assert metrics["coverage"]["widest_gap_m"] == 0.0
    soil = load_soil(cab_job.out_dir / "soil.npz")
    first, second = (patch["area"] for patch in patch_figures(cab_job))
    seam = soil_cells_between(soil, second["u_min_m"], first["u_max_m"])
    assert seam.size > 100 and np.all(seam < CLEAN_BELOW)  # the overlap of the two areas


def soil_cells_between(soil: SoilRecord, u_low_m: float, u_high_m: float) -> np.ndarray:
    u_m = soil.u0_m + (np.arange(soil.remaining.shape[1]) + 0.5) * soil.cell_m
    return soil.remaining[:, (u_m >= u_low_m) & (u_m <= u_high_m)]


def test_each_patch_is_judged_on_its_own_area_of_the_soil_map(cab_job: TrialResult) -> None:
    for patch in patch_figures(cab_job):
        assert patch["coverage"]["covered_fraction"] >= 0.999
        assert patch["cleanliness"]["removed_fraction"] >= 0.999


# --- time and area rate ---------------------------------------------------------------------------
def test_the_time_split_adds_up_to_the_job_and_the_rate_to_its_area(cab_job: TrialResult) -> None:
    job = cab_job.metrics["job"]
    times = job["time"]
    parts_s = sum(value for key, value in times.items() if key != "total_s")
    assert parts_s == pytest.approx(times["total_s"], abs=0.01)
    assert times["rail_s"] > 0.2 and times["turn_s"] > 0.0 and times["transition_s"] > 4.0
    assert times["total_s"] == pytest.approx(cab_job.metrics["timing"]["sim_time_s"], abs=0.01)
    minutes = times["total_s"] / 60.0
    expected = cab_job.metrics["coverage"]["covered_fraction"] * job["target_area_m2"] / minutes
    assert job["area_rate_m2_per_min"] == pytest.approx(expected)


def test_the_job_takes_the_time_its_plan_estimates_phase_by_phase(cab_job: TrialResult) -> None:
    """The planner's estimate (the station plan's times, recorded in the log) against the time
    the log measured: passes, turns, transitions, free moves, rail moves, each within 3 % (and
    0.1 s); the whole job within 0.5 % (measured 2026-12-20: 36.39 s against 36.40)."""
    plan = front_plan(load_config(None, REDUCED_FRONT)).times
    estimate = cab_job.metrics["job"]["time_estimate"]
    assert estimate["total_s"] == pytest.approx(plan.total_s, rel=1e-12)
    times = cab_job.metrics["job"]["time"]
    over = cab_job.metrics["job"]["time_over_estimate_s"]
    for phase in ("sweep_s", "turn_s", "transition_s", "move_s", "rail_s"):
        assert times[phase] == pytest.approx(estimate[phase], rel=0.03, abs=0.1), phase
        assert over[phase] == pytest.approx(times[phase] - estimate[phase]), phase
    assert times["total_s"] == pytest.approx(estimate["total_s"], rel=0.005)


def test_metrics_json_keeps_the_single_patch_keys_and_adds_the_job(cab_job: TrialResult) -> None:
    saved = json.loads((cab_job.out_dir / "metrics.json").read_text())
    for key in ("force", "trajectory", "coverage", "cleanliness", "transition", "alignment"):
        assert key in saved
    assert len(saved["patches"]) == 2 and saved["job"]["patches"] == 2


# --- the judge's job figures on made-up inputs ----------------------------------------------------
def soil_with_gap(rows: slice, cols: slice) -> SoilRecord:
    remaining = np.zeros((40, 60))
    remaining[rows, cols] = 1.0
    initial = np.ones_like(remaining)
    return SoilRecord(remaining, initial, remaining < 0.5, 0.005, 0.0, 0.0)


@pytest.mark.parametrize(
    ("rows", "cols", "width_m"),
    [
        (slice(0, 0), slice(0, 0), 0.0),  # no gap
        (slice(0, 40), slice(30, 31), 0.005),  # a seam one cell wide
        (slice(10, 13), slice(20, 50), 0.015),  # a strip three cells high
    ],
)
def test_widest_gap_is_the_narrow_side_of_the_widest_uncovered_strip(
    rows: slice, cols: slice, width_m: float
) -> None:
    assert widest_gap_m(soil_with_gap(rows, cols)) == pytest.approx(width_m)


def test_the_time_split_counts_each_phase_row_once() -> None:
    phases = ["move"] * 3 + ["approach"] * 2 + ["sweep"] * 5 + ["retract"] + ["rail"] * 4
    n = len(phases)
    columns = {
        "t_s": np.arange(n) * 0.001,
        "phase": np.array([PHASES.index(phase) for phase in phases], dtype=float),
        "patch_index": np.zeros(n),
        "ref_u_m": np.linspace(0.0, 0.5, n),
        "ref_v_m": np.zeros(n),
    }
    meta = {"timestep_s": 0.001, "log_every": 1, "raster_uv_m": [[0.0, 0.0], [1.0, 0.0]]}
    split = time_split_s(TrialLog(columns, meta))
    assert split == pytest.approx(
        {"sweep_s": 0.005, "turn_s": 0.0, "transition_s": 0.003, "move_s": 0.003,
         "rail_s": 0.004, "total_s": 0.015}
    )  # fmt: skip


def test_the_worst_patch_is_named_with_its_figure() -> None:
    patches = [
        {"index": 0, "force": {"std_n": 0.3}, "coverage": {"covered_fraction": 0.999}},
        {"index": 1, "force": {"std_n": 0.5}, "coverage": {"covered_fraction": 1.0}},
    ]
    worst = worst_patch_figures(patches)
    assert (worst["force_std_n"], worst["force_std_n_patch"]) == (0.5, 1)
    assert (worst["covered_fraction"], worst["covered_fraction_patch"]) == (0.999, 0)
    assert worst["overshoot_fraction"] is None


# --- the viewer's framing -------------------------------------------------------------------------
def test_the_viewer_frames_the_arm_and_the_patch_it_cleans() -> None:
    """Rendered from the follow camera, the arm and the surface both fill part of the image."""
    config = load_config(None, [*REDUCED_FRONT, "output.images=false"])
    cell = build_cell(*plan_job(config))
    loop = TrialLoop(config, cell)
    renderer = mujoco.Renderer(cell.model, 240, 320)
    renderer.enable_segmentation_rendering()
    camera = mujoco.MjvCamera()
    surface = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_GEOM, SURFACE_GEOM)
    arm_geoms = [
        g for g in range(cell.model.ngeom)
        if (mujoco.mj_id2name(cell.model, mujoco.mjtObj.mjOBJ_BODY, cell.model.geom_bodyid[g])
            or "").startswith(ARM_PREFIX)
    ]  # fmt: skip
    for patch in range(len(cell.job.patches)):
        set_free_camera(camera, follow_view(cell, loop.data, patch))
        renderer.update_scene(loop.data, camera=camera)
        ids = renderer.render()[..., 0]
        assert np.mean(np.isin(ids, arm_geoms)) > 0.03
        assert np.mean(ids == surface) > 0.2
    renderer.close()


class RecordingViewer:
    """MuJoCo's passive viewer's handle, recording what the trial asks of it (no screen)."""

    def __init__(self, options: dict[str, Any]) -> None:
        self.options = options
        self.cam = mujoco.MjvCamera()
        self.cameras_at_sync: list[np.ndarray] = []

    def __enter__(self) -> RecordingViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def lock(self) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()

    def sync(self) -> None:
        self.cameras_at_sync.append(np.array([*self.cam.lookat, self.cam.distance]))


def test_the_viewer_opens_with_its_panels_hidden_and_framed_before_its_first_frame(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Its first frame is already the follow camera's on the first patch, not MuJoCo's default
    view of the cell (issue 35: the first seconds showed a close-up of the cab's edge)."""
    import mujoco.viewer

    opened: list[RecordingViewer] = []

    def launch_passive(model: Any, data: Any, **options: Any) -> RecordingViewer:
        opened.append(RecordingViewer(options))
        return opened[-1]

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch_passive)
    config = load_config(None, [*REDUCED_FRONT, "output.images=false"])
    loop = TrialLoop(config, build_cell(*plan_job(config)))
    with passive_viewer(True, loop):
        pass
    (viewer,) = opened
    assert viewer.options == {"show_left_ui": False, "show_right_ui": False}
    expected = mujoco.MjvCamera()
    set_free_camera(expected, follow_view(loop.cell, loop.data, 0))
    first = viewer.cameras_at_sync[0]
    assert np.allclose(first, [*expected.lookat, expected.distance])


def test_under_the_viewer_the_trial_runs_compiled_and_logs_what_it_logs_without(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """The compiled steps' chunks end at each of the viewer's frames (every
    ``VIEWER_SYNC_STEPS``), so the viewer shows the trial a run without it makes, row for row,
    and nearly every step is the kernels'. Real-time pacing is skipped (no sleep)."""
    import mujoco.viewer

    from cabclean.sim import trial as trial_module

    opened: list[RecordingViewer] = []

    def launch_passive(model: Any, data: Any, **options: Any) -> RecordingViewer:
        opened.append(RecordingViewer(options))
        return opened[-1]

    monkeypatch.setattr(mujoco.viewer, "launch_passive", launch_passive)
    monkeypatch.setattr(trial_module.time, "sleep", lambda _: None)
    short_patch = [
        "task.scope=patch", "task.region.u_min_m=0.45", "task.region.u_max_m=0.80",
        "task.region.v_min_m=1.05", "task.region.v_max_m=1.23", "output.images=false",
        "output.report=false",
    ]  # fmt: skip
    config = load_config(None, short_patch)
    viewed = run_trial(config, tmp_path / "viewed", progress=False, viewer=True)
    plain = run_trial(config, tmp_path / "plain", progress=False)
    a, b = (read_log(result.out_dir / "trial.parquet").columns for result in (viewed, plain))
    assert a.keys() == b.keys()
    assert [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)] == []
    timing = viewed.metrics["timing"]
    assert timing["compiled_steps"] > 0.99 * timing["control_steps"]
    (viewer,) = opened
    frames = timing["control_steps"] // trial_module.VIEWER_SYNC_STEPS
    assert len(viewer.cameras_at_sync) >= frames  # the first frame, then one each 16 steps


# --- sweeps over jobs -----------------------------------------------------------------------------
def test_a_sweep_of_whole_front_jobs_summarises_each_job(
    cab_job: TrialResult, tmp_path: Path
) -> None:
    """The sweep engine over a job: the cab job's folder, put where the sweep keeps its one
    combination, is read back as a finished trial of that configuration (no second run)."""
    points = plan_sweep(
        [parse_grid("task.force_n=20")], lambda extra: load_config(None, [*REDUCED_FRONT, *extra])
    )
    folder = tmp_path / points[0].name
    shutil.copytree(cab_job.out_dir, folder)
    written_ns = (folder / "metrics.json").stat().st_mtime_ns
    (row,) = run_sweep(points, tmp_path, workers=1)
    assert (folder / "metrics.json").stat().st_mtime_ns == written_ns  # read back, not re-run
    write_summary_csv([row], tmp_path / "summary.csv")
    assert row["status"] == "completed", row["abort_reason"]
    assert (row["job.patches"], row["job.patches_completed"], row["job.stations"]) == (2, 2, 2)
    assert row["job.time.rail_s"] > 0.2 and row["job.area_rate_m2_per_min"] > 0.0
    header = (tmp_path / "summary.csv").read_text().splitlines()[0].split(",")
    assert {"job.time.sweep_s", "job.area_rate_m2_per_min", "coverage.widest_gap_m"} <= set(header)
