"""The HTML report and its plots, for a synthetic trial written as the simulator would."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from cabclean.log import BASE_COLUMNS, PHASES, LogWriter, TrialLog, read_log
from cabclean.metrics import distance_to_polyline_m, load_soil, score_run_dir, write_metrics
from cabclean.metrics.image import INK_RGB, PAINT_RGB
from cabclean.report import rebuild_report, write_report, write_video
from cabclean.report.html import format_value

ROW_DT_S = 0.002  # 1 ms steps, one row logged in two
SETPOINT_N = 20.0
SPEED_M_S = 0.25
REGION = {"u_min_m": 0.32, "u_max_m": 0.92, "v_min_m": 0.90, "v_max_m": 1.30}
PASS_V_M = (0.95, 1.03, 1.11, 1.19, 1.27)
SECTIONS = ("summary", "criteria", "force", "path", "coverage", "tilt", "phases", "images")
PLOTS = ("force.png", "path.png", "coverage.png", "tilt.png", "phases.png")


def raster_uv_m() -> np.ndarray:
    """A boustrophedon over the region: passes 0.08 m apart, 0.05 m in from the sides."""
    vertices = []
    for index, v_m in enumerate(PASS_V_M):
        ends = [0.37, 0.87] if index % 2 == 0 else [0.87, 0.37]
        vertices += [[u_m, v_m] for u_m in ends]
    return np.array(vertices)


def along_polyline(vertices: np.ndarray, arc_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points at arc lengths ``arc_m`` along the polyline, and the index of their segment."""
    lengths = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    starts = np.r_[0.0, np.cumsum(lengths)]
    segment = np.clip(np.searchsorted(starts, arc_m, side="right") - 1, 0, len(lengths) - 1)
    fraction = np.clip((arc_m - starts[segment]) / lengths[segment], 0.0, 1.0)
    points = vertices[segment] + fraction[:, None] * (vertices[segment + 1] - vertices[segment])
    return points, segment


def phase_rows(seconds: float, name: str) -> np.ndarray:
    return np.full(round(seconds / ROW_DT_S), float(PHASES.index(name)))


def synthetic_log(ground_truth: bool = True, reach_sweep: bool = True) -> TrialLog:
    """Move, approach, contact (ramp with overshoot), sweep over the raster, retract, done."""
    raster = raster_uv_m()
    sweep_s = float(np.sum(np.linalg.norm(np.diff(raster, axis=0), axis=1))) / SPEED_M_S
    phases = [("move", 0.6), ("approach", 0.3), ("contact", 0.8)]
    phases += [("sweep", sweep_s), ("retract", 0.4), ("done", ROW_DT_S)] if reach_sweep else []
    phase = np.concatenate([phase_rows(seconds, name) for name, seconds in phases])
    n = len(phase)
    t_s = np.arange(n) * ROW_DT_S
    rng = np.random.default_rng(7)
    contact_start_s = t_s[np.argmax(phase == PHASES.index("contact"))]
    in_contact = phase >= PHASES.index("contact")
    tc_s = np.clip(t_s - contact_start_s, 0.0, None)
    step = 1 - np.exp(-tc_s / 0.08) * (np.cos(18 * tc_s) - 0.3 * np.sin(18 * tc_s))
    true_force_n = np.where(in_contact, SETPOINT_N * step + 0.3 * np.sin(2 * np.pi * 1.3 * t_s), 0)
    true_force_n[phase >= PHASES.index("retract")] = 0.0
    sweep = phase == PHASES.index("sweep")
    arc_m = np.clip((t_s - t_s[np.argmax(sweep)]) * SPEED_M_S, 0, None) if sweep.any() else t_s
    reference, _ = along_polyline(raster, arc_m)
    reference[~sweep] = raster[0]
    position, _ = along_polyline(raster, np.clip(arc_m - 0.001, 0, None))
    position[:, 1] += 0.0004 * np.sin(2 * np.pi * 0.7 * t_s) * sweep
    tilt_rad = np.radians(0.4 + 0.3 * np.sin(2 * np.pi * 0.5 * t_s))
    columns = {name: np.zeros(n) for name in BASE_COLUMNS}
    columns.update(
        t_s=t_s,
        phase=phase,
        pass_index=np.where(sweep, np.floor(arc_m / (0.5 + 0.08)), -1),
        setpoint_n=np.where(in_contact, SETPOINT_N * np.clip(tc_s / 0.4, 0, 1), 0.0),
        sensor_fz_n=true_force_n + rng.normal(0, 0.15, n),
        ref_u_m=reference[:, 0],
        ref_v_m=reference[:, 1],
        pos_u_m=position[:, 0],
        pos_v_m=position[:, 1],
        true_force_n=true_force_n if ground_truth else np.full(n, np.nan),
        zx=np.cos(tilt_rad),
        zy=np.sin(tilt_rad),
        true_nx=np.ones(n) if ground_truth else np.full(n, np.nan),
        true_ny=np.zeros(n) if ground_truth else np.full(n, np.nan),
        true_nz=np.zeros(n) if ground_truth else np.full(n, np.nan),
    )
    meta = {
        "format": 1,
        "ground_truth": ground_truth,
        "timestep_s": 0.001,
        "log_every": 2,
        "region": REGION,
        "wash_line_m": 1.45,
        "pad_width_m": 0.1,
        "force_setpoint_n": SETPOINT_N,
        "speed_m_s": SPEED_M_S,
        "raster_uv_m": raster.tolist(),
        "robot": "ur10e",
    }
    return TrialLog(columns=columns, meta=meta)


def write_run(run_dir: Path, log: TrialLog, with_soil: bool = True) -> None:
    """The files a trial leaves: trial.parquet, soil.npz, before/after images and a mask."""
    writer = LogWriter(run_dir / "trial.parquet", BASE_COLUMNS, log.meta)
    for row in log.stack(*BASE_COLUMNS):
        writer.append(row)
    writer.close()
    if not with_soil:
        return
    cell_m = 0.005
    u_m = REGION["u_min_m"] + (np.arange(120) + 0.5) * cell_m
    v_m = REGION["v_min_m"] + (np.arange(80) + 0.5) * cell_m
    centres = np.stack(np.meshgrid(u_m, v_m), axis=-1).reshape(-1, 2)
    path = log.stack("pos_u_m", "pos_v_m")[log.phase_mask("sweep")]
    wiped = (distance_to_polyline_m(centres, path[::10]) < 0.048).reshape(80, 120)
    remaining = np.where(wiped, 0.05, 1.0)
    np.savez(
        run_dir / "soil.npz",
        remaining=remaining,
        initial=np.ones_like(remaining),
        wiped=wiped,
        cell_m=cell_m,
        u0_m=REGION["u_min_m"],
        v0_m=REGION["v_min_m"],
    )
    before = np.full((160, 200, 3), 30, dtype=np.uint8)
    before[20:140, 10:190] = PAINT_RGB
    before[40:120, 40:160] = INK_RGB
    after = before.copy()
    after[40:120, 40:160][np.flipud(wiped)] = PAINT_RGB  # image rows run down, soil rows up
    mask = np.zeros((160, 200), dtype=np.uint8)
    mask[40:120, 40:160] = 255
    iio.imwrite(run_dir / "before.png", before)
    iio.imwrite(run_dir / "after.png", after)
    iio.imwrite(run_dir / "region_mask.png", mask)
    clean = before.copy()
    clean[40:120, 40:160] = PAINT_RGB
    iio.imwrite(run_dir / "clean.png", clean)


def test_report_has_every_section_and_saves_every_plot(tmp_path: Path) -> None:
    log = synthetic_log()
    write_run(tmp_path, log)
    metrics = score_run_dir(tmp_path, "completed", None, wall_time_s=3.0)
    assert metrics["coverage"]["image_covered_fraction"] == pytest.approx(
        metrics["coverage"]["covered_fraction"], abs=1e-9
    )
    write_metrics(tmp_path, metrics)
    saved_log = read_log(tmp_path / "trial.parquet")
    page_path = write_report(tmp_path, metrics, saved_log, load_soil(tmp_path / "soil.npz"))
    page = page_path.read_text()
    for anchor in SECTIONS:
        assert f'<section id="{anchor}">' in page
    for name in PLOTS:
        assert (tmp_path / name).stat().st_size > 10_000
    assert page.count("data:image/png;base64,") == len(PLOTS) + 2  # plots, before and after
    assert "mean projected trajectory error" in page
    assert 'src="file:' not in page and "http" not in page  # self-contained


def test_report_reads_log_and_soil_from_the_run_folder(tmp_path: Path) -> None:
    write_run(tmp_path, synthetic_log())
    metrics = score_run_dir(tmp_path, "completed", None, wall_time_s=3.0)
    write_metrics(tmp_path, metrics)
    (tmp_path / "coverage.png").unlink(missing_ok=True)
    page_path = write_report(tmp_path, metrics)
    assert (tmp_path / "coverage.png").is_file()
    (tmp_path / "report.html").unlink()
    assert rebuild_report(tmp_path) == page_path
    assert '<section id="coverage">' in page_path.read_text()


def test_report_of_a_real_robot_log_notes_what_is_missing(tmp_path: Path) -> None:
    log = synthetic_log(ground_truth=False)
    write_run(tmp_path, log, with_soil=False)
    metrics = score_run_dir(tmp_path, "completed", None, wall_time_s=3.0)
    page = write_report(tmp_path, metrics, log, None).read_text()
    assert "No ground-truth surface normal in the log." in page
    assert "No soil map in this run" in page
    assert not (tmp_path / "tilt.png").exists()
    assert not (tmp_path / "coverage.png").exists()


def test_report_of_a_trial_aborted_before_the_sweep(tmp_path: Path) -> None:
    log = synthetic_log(reach_sweep=False)
    write_run(tmp_path, log, with_soil=False)
    metrics = score_run_dir(tmp_path, "aborted", "force above 1.5 x set point", wall_time_s=1.0)
    page = write_report(tmp_path, metrics, log, None).read_text()
    assert "force above 1.5 x set point" in page
    assert "aborted" in page


def test_format_value_uses_the_unit_of_the_name() -> None:
    assert format_value("mean_projected_error_m", 0.0012) == "1.200 mm"
    assert format_value("covered_fraction", 0.9961) == "99.61 %"
    assert format_value("std_n", None) == "-"


def test_write_video_pads_odd_frames_and_writes_an_mp4(tmp_path: Path) -> None:
    frames = [np.full((45, 61, 3), 10 * i, dtype=np.uint8) for i in range(6)]
    path = write_video(frames, tmp_path / "trial.mp4", fps=5)
    video = iio.imread(path, plugin="FFMPEG")
    assert video.shape == (6, 46, 62, 3)
    with pytest.raises(ValueError, match="differ in size"):
        write_video([frames[0], frames[0][:-2]], tmp_path / "bad.mp4")


def test_a_jobs_force_plot_zooms_on_the_first_patchs_transition_alone() -> None:
    from cabclean.report.plots import first_transition_rows

    phases = ["approach", "contact", "contact", "sweep", "retract"] * 2
    n = len(phases)
    log = TrialLog(
        {
            "t_s": np.arange(n) * 0.1,
            "phase": np.array([PHASES.index(p) for p in phases], dtype=float),
            "patch_index": np.repeat([0.0, 1.0], n // 2),
        },
        {"patches": [{"index": 0}, {"index": 1}]},
    )
    assert first_transition_rows(log).tolist() == [False, True, True, True] + [False] * 6
