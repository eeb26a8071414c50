"""One trial from configuration to report: simulate (``sim/``), score (``metrics/``), report.

The runner is the only module that sees all three: the simulator writes the log, the soil map
and the images; the judge turns them into ``metrics.json`` (Sec. 4), whatever ended the trial;
the report, if asked for, makes ``report.html``, and ``report.VideoWriter`` films the frames the
simulator hands it. Before all that the control step's compiled kernels are loaded (or
compiled), and the time it took is reported apart from the trial's wall time. A whole-front job
stopped by anything goes on from its folder's checkpoint (``sim.checkpoint``) when resumed.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from cabclean.config import ConfigError, RegionConfig, TrialConfig, dump_config
from cabclean.jit import cache_filled, compile_processes, held_workers, loop_kernels, warm_up
from cabclean.metrics.recovery import add_recoveries
from cabclean.metrics.scan import SCAN_TRUTH_CELL_M
from cabclean.metrics.score import metrics_before_the_loop, score_run_dir, write_metrics
from cabclean.parallel_job import (
    apart_metrics,
    merge_stations,
    processes_for,
    run_stations,
    stations_apart,
)
from cabclean.planning.job import plan_job
from cabclean.prior import CoarseShape
from cabclean.prior_scan import scan_prior
from cabclean.run_files import CONFIG_FILE, SCAN_TRUTH_FILE, TrialResult
from cabclean.signals import installed_stop_requests
from cabclean.sim.checkpoint import remove_parts, resume_from, start_afresh
from cabclean.sim.scene import Cell, build_cell
from cabclean.sim.surfaces import Surface
from cabclean.sim.trial import LiveView, TrialOutcome, TrialRun
from cabclean.sim.video import FrameSink
from cabclean.stop_reasons import INTERRUPTED


def run_trial(
    config: TrialConfig,
    out_dir: Path,
    progress: bool = True,
    viewer: bool = False,
    resume: bool = False,
    live: LiveView | None = None,
    scheduler: str | None = None,
) -> TrialResult:
    """Run one cleaning trial and write its folder: config, log, soil, metrics, report.

    With ``sim.station_processes`` above 1, a whole-front job's stations run apart, in that
    many processes or as tasks of the Dask cluster at ``scheduler`` (``parallel_job``).

    With ``resume``, go on with the whole-front job of ``out_dir`` from the first patch its
    checkpoint does not count finished (``sim.checkpoint.resume_from``; ConfigError if it has
    none); ``config`` is the folder's own.

    Once ``cabclean run`` has taken Ctrl-C and SIGTERM (``cabclean.signals``), one while the
    kernels load or the cell is built stops the trial at once, with a ``metrics.json`` of status
    ``aborted`` and the reason ``interrupted``; from the opening of its log on, the first is a
    stop the loop answers (the folder is then written in full, report included) and a second
    stops at once. Elsewhere (a sweep's workers, which the sweep stops with SIGTERM) only the
    loop answers them. An error inside the loop, or a second signal, still leaves
    ``metrics.json`` (status ``aborted``) before it propagates. ``live``: a view the loop
    writes snapshots into for a reader in another thread (``cabclean run --web``).
    """
    out_dir = Path(out_dir)
    requests = installed_stop_requests()
    try:
        start = resume_from(out_dir) if resume else None
        out_dir.mkdir(parents=True, exist_ok=True)
        if start is None:
            start_afresh(out_dir)  # an earlier run's log in the folder is not this one's
        (out_dir / CONFIG_FILE).write_text(dump_config(config))
        compiling = not cache_filled()  # a first run in this cache: the kernels compile
        processes = compile_processes()
        with _warming_up(progress, compiling, processes, config.sim.compiled_sweep), held_workers():
            kernels_s = warm_up(processes)  # before the cell: a touch map's planning uses them
            cell_config, job = plan_job(config)
            if job.base_placed is not None:  # the folder's configuration: the base as placed
                (out_dir / CONFIG_FILE).write_text(dump_config(cell_config))
                if progress:
                    print(job.base_placed, flush=True)
            apart = stations_apart(config, job, scheduler)
            if apart and (resume or viewer or live is not None):
                raise ConfigError(
                    "sim.station_processes: stations run apart cannot be resumed, viewed or "
                    "streamed: set it to 1"
                )
            trial = None if apart else TrialRun(config, cell_config, job, out_dir, start)
            cell = build_cell(cell_config, job) if trial is None else trial.cell
            sweep_s = 0.0 if trial is None else trial.warmup_s  # the compiled steps' kernels
            jit_warmup_s = kernels_s + sweep_s
        if config.prior.scan is not None:
            cab = config.surface.cab_front
            true_gaps = (cab.panel_gap_u_m, cab.panel_gap_v_m) if config.prior.scan_gaps else None
            save_scan_truth(
                out_dir / SCAN_TRUTH_FILE, scan_prior(config), cell.surface, cell.job.target,
                true_gaps,
            )  # fmt: skip
        if progress and compiling:
            print(_compiled(kernels_s, sweep_s), flush=True)
        if progress:
            print(f"kernels ready in {jit_warmup_s:.1f} s", flush=True)
        held = requests is not None and requests.hold()  # the loop answers the first signal
    except KeyboardInterrupt:
        if out_dir.is_dir():
            write_metrics(out_dir, metrics_before_the_loop(INTERRUPTED))
        raise
    try:
        if trial is None:
            return _run_apart(config, cell_config, cell, out_dir, jit_warmup_s, progress, scheduler)
        return _run_and_score(trial, config, out_dir, jit_warmup_s, progress, viewer, live)
    finally:
        if requests is not None:
            requests.held = held


def save_scan_truth(
    path: Path, shape: CoarseShape, surface: Surface, target: RegionConfig,
    true_gaps: tuple[Sequence[float], Sequence[float]] | None = None,
) -> None:  # fmt: skip
    """``scan_truth.npz`` (``metrics.scan``): the depths of the scan's shape and of the true
    surface over ``target``, cell centres ``SCAN_TRUTH_CELL_M`` apart, along the cab's normal
    (both on the world's reference plane); with ``true_gaps`` (``prior.scan_gaps``), the true
    panel gaps' u and v the ones found are judged against."""
    step_m = SCAN_TRUTH_CELL_M
    u_m = np.arange(target.u_min_m + 0.5 * step_m, target.u_max_m, step_m)
    v_m = np.arange(target.v_min_m + 0.5 * step_m, target.v_max_m, step_m)
    u_grid, v_grid = np.meshgrid(u_m, v_m)
    gaps: dict[str, Any] = {} if true_gaps is None else {
        "true_gap_u_m": np.asarray(true_gaps[0], dtype=float),
        "true_gap_v_m": np.asarray(true_gaps[1], dtype=float),
    }  # fmt: skip
    np.savez_compressed(
        path,
        scan_depth_m=shape.point(u_grid, v_grid).depth_m,
        true_depth_m=surface.depth(u_grid, v_grid),
        **gaps,
    )


def _run_and_score(
    trial: TrialRun,
    config: TrialConfig,
    out_dir: Path,
    jit_warmup_s: float,
    progress: bool,
    viewer: bool,
    live: LiveView | None = None,
) -> TrialResult:
    """Open the trial's log, run its loop, score it and write its metrics (and report)."""
    trial.open()
    error: str | None = None
    try:
        with _video(config, out_dir) as on_frame:
            trial.run(progress, viewer, on_frame, live)
    except Exception as exc:
        error = f"error: {type(exc).__name__}: {exc}"
        raise
    finally:
        outcome = trial.finish(error)
        metrics = _scored(outcome, out_dir, jit_warmup_s)
        if outcome.status != "aborted":
            remove_parts(out_dir)  # nothing is left to resume
    return _reported(config, outcome, metrics, out_dir)


def _run_apart(
    config: TrialConfig, cell_config: TrialConfig, cell: Cell, out_dir: Path,
    jit_warmup_s: float, progress: bool, scheduler: str | None,
) -> TrialResult:  # fmt: skip
    """Run the job's stations apart (``parallel_job``), merge their folders into the job's,
    score it and write its metrics (and report); the wall time is the stations' runs', their
    processes' starts and cells included."""
    started_s = time.perf_counter()
    try:
        runs = run_stations(
            config, cell_config, cell.job, out_dir, cell.start_q_rad, scheduler, progress
        )
    except KeyboardInterrupt:  # a station stopped before it could answer: no figures
        write_metrics(out_dir, metrics_before_the_loop(INTERRUPTED))
        raise
    outcome = merge_stations(runs, config, cell, out_dir, time.perf_counter() - started_s)
    metrics = _scored(outcome, out_dir, jit_warmup_s)
    processes = "dask" if scheduler is not None else processes_for(config, cell.job)
    metrics["stations_apart"] = apart_metrics(runs, processes)
    write_metrics(out_dir, metrics)
    return _reported(config, outcome, metrics, out_dir)


def _scored(outcome: TrialOutcome, out_dir: Path, jit_warmup_s: float) -> dict[str, Any]:
    """The folder's metrics with what the loop counted, written to ``metrics.json``."""
    metrics = score_run_dir(
        out_dir, outcome.status, outcome.abort_reason, outcome.wall_s, jit_warmup_s
    )
    metrics.update(outcome.counts)
    add_recoveries(metrics, outcome.recovery)
    metrics["timing"]["compiled_steps"] = outcome.compiled_steps
    if outcome.identification is not None:
        metrics["identification"] = outcome.identification
    write_metrics(out_dir, metrics)
    return metrics


def _reported(
    config: TrialConfig, outcome: TrialOutcome, metrics: dict[str, Any], out_dir: Path
) -> TrialResult:
    """The report, if asked for, and the trial's result."""
    if config.output.report:
        from cabclean.report import write_report

        write_report(out_dir, metrics)
    return TrialResult(outcome.status, outcome.abort_reason, metrics, out_dir)


@contextmanager
def _warming_up(shown: bool, compiling: bool, processes: int, sweep: bool) -> Iterator[None]:
    """A line, then a spinner on a terminal, while the kernels load (``cabclean.jit``) and the
    cell is built; on a cache not yet filled (a first run) a second line says that they
    compile, how many, in how many processes (``jit.compile_processes``), and that the compiled
    steps' two kernels follow, if they are on (a line in a log file, where a spinner shows
    nothing)."""
    if not shown:
        yield
        return
    from rich.console import Console

    print("loading the control step's kernels", flush=True)
    if compiling:
        then = ", then the compiled steps' two" if sweep else ""
        print(
            f"compiling {loop_kernels()} kernels in {processes} "
            f"process{'es' if processes > 1 else ''}{then} (once, on a first run)", flush=True,
        )  # fmt: skip
    with Console().status("loading the kernels and building the cell"):
        yield


def _compiled(kernels_s: float, sweep_s: float) -> str:
    """The line after a first run's compile: the seconds of ``warm_up``'s kernels and of the
    compiled steps' (the sweep's and the line moves', ``TrialLoop.warm_up``; none if off)."""
    sweep = f", the compiled steps' in {sweep_s:.1f} s" if sweep_s > 0.0 else ""
    return f"compiled: the {loop_kernels()} kernels in {kernels_s:.1f} s{sweep}"


@contextmanager
def _video(config: TrialConfig, out_dir: Path) -> Iterator[FrameSink | None]:
    """``trial.mp4`` of the frames the simulator hands over, at ``output.video_fps``."""
    if not config.output.video:
        yield None
        return
    from cabclean.report import VIDEO_FILE, VideoWriter

    video = VideoWriter(out_dir / VIDEO_FILE, config.output.video_fps)
    try:
        yield video.append
    finally:
        video.close()
