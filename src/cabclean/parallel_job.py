"""A whole-front job's stations run apart: in parallel processes, or as Dask tasks (issue 34).

Once the plan is fixed, a station needs nothing of the ones before it but where they left the
robot and what the touch map felt. Run apart (``sim.station_processes`` above 1), each station
starts as the job's first does: the pad facing its first patch behind the approach start
(``arm.reach.start_placement``) on the IK branch of the job's start pose, which the serial
job's arm keeps through its transfers, the base at the station's rail coordinate, at time 0,
at rest, the touch map empty (``CleaningStack.run_apart``); it ends at its last patch's
lift-off, with no transfer or rail move after it. Each writes its folder under ``stations/``
(``S1``, ...), in a process of its own (spawned: MuJoCo does not survive a fork reliably; a
script that runs a job so needs ``if __name__ == "__main__"``) or on a Dask worker that sees
the run folder at the same path.

The job's folder then gets the files of a serial job: ``trial.parquet``, the stations' logs in
plan order, each one's ``t_s`` shifted to start where the one before ended (``log.join_logs``);
``soil.npz``, the soil the stations removed summed per cell and a cell wiped if any station
wiped it (removal adds up and what remains is clipped once, ``sim.soil``, so the sum is the
serial map's law); ``touch_map.npz``, the felt points' counts and sums added, the latest time
seen (shifted as the log) and the largest lag; the images of the merged soil; and one
``metrics.json`` over it all. The stations' folders keep their own maps; their logs are in the
job's.
"""

from __future__ import annotations

import multiprocessing
import shutil
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

from cabclean import jit  # no kernels here: kept out of the kernels' cache digest
from cabclean.config import ConfigError, TrialConfig
from cabclean.job import JobPlan
from cabclean.log import join_logs
from cabclean.planning.touch_map import TouchMap
from cabclean.rail import base_position_m
from cabclean.run_files import LOG_FILE, SOIL_FILE, TOUCH_MAP_FILE, TOUCH_TRUTH_FILE
from cabclean.signals import Interrupted, signals_as_stop_requests
from cabclean.sim.checkpoint import partial_path, remove_parts, replace_whole
from cabclean.sim.render import ImageRecorder
from cabclean.sim.scene import Cell
from cabclean.sim.soil import SoilMap
from cabclean.sim.trial import TrialOutcome, TrialRun, save_touch_truth
from cabclean.stack import PatchCounts, recovery_metrics

STATIONS_DIR = "stations"  # in the job's folder: one folder a station run apart


class StationRun(NamedTuple):
    """What a station run apart hands back to the job (picklable: a process's or a worker's)."""

    patches: range  # the job's patches it cleaned
    status: str  # ``CleaningStack.status``
    abort_reason: str | None
    end_s: float  # its simulated time at the end, from 0 at its start
    start_wall_s: float  # its start's wall time: kernels loaded, cell built, log opened
    wall_s: float  # its loop's wall time
    loop_cpu_s: float  # its loop's CPU time (its process's)
    compiled_steps: int
    counts: PatchCounts
    recoveries: tuple[dict[str, Any], ...]
    skipped: tuple[dict[str, Any], ...]
    soil_removed: np.ndarray  # the soil map's bordered grids (``SoilGrids``)
    soil_pressed: np.ndarray
    touch: tuple[np.ndarray, ...]  # the touch map's count, point and normal sums, times, lags


def stations_apart(config: TrialConfig, job: JobPlan, scheduler: str | None = None) -> bool:
    """Whether ``job``'s stations run apart (``sim.station_processes`` not 1, more than one
    station); ConfigError for what a run apart cannot do, naming the key."""
    wanted = config.sim.station_processes
    if scheduler is not None and wanted == 1:
        raise ConfigError(
            "--scheduler runs a job's stations as Dask tasks: set sim.station_processes "
            "above 1 (or auto)"
        )
    if wanted == 1 or job.stations == 1:
        return False
    refused = {
        "output.video": config.output.video,  # one film of one process
        "control.identify_payload": config.control.identify_payload,  # at the first start only
        "safety.link_clearance_m": config.safety.link_clearance_m is not None,  # branch moves
    }
    for key, on in refused.items():
        if on:
            raise ConfigError(f"sim.station_processes: stations run apart do not take {key}")
    return True


def station_patches(job: JobPlan) -> list[range]:
    """Each station's patches, in plan order (a station's patches are consecutive)."""
    stations = [patch.station for patch in job.patches]
    firsts = [i for i, station in enumerate(stations) if i == 0 or station != stations[i - 1]]
    ends = [*firsts[1:], len(stations)]
    return [range(first, end) for first, end in zip(firsts, ends, strict=True)]


def processes_for(config: TrialConfig, job: JobPlan) -> int:
    """The processes the stations run in: ``sim.station_processes`` (auto: one a core), at
    most one a station."""
    wanted = config.sim.station_processes
    return min(jit.cores() if wanted == "auto" else int(wanted), job.stations)


def station_cell_config(cell_config: TrialConfig, job: JobPlan, first: int) -> TrialConfig:
    """The cell a station starts in: the job's (the first station's) with the base at the
    station of patch ``first``, on the rail at that station's coordinate."""
    rail, rail_m = cell_config.robot.rail, job.patches[first].rail_position_m
    if first == 0 or rail is None or rail_m is None:
        return cell_config
    base_m = tuple(float(x) for x in base_position_m(rail, rail_m))
    return cell_config.model_copy(
        update={"robot": cell_config.robot.model_copy(update={"base_pos_m": base_m})}
    )


def run_station(
    config: TrialConfig, cell_config: TrialConfig, job: JobPlan, patches: range, folder: Path,
    branch_q_rad: np.ndarray,
) -> StationRun:  # fmt: skip
    """Run one station apart into ``folder``: its kernels loaded, its cell built with the base
    at the station, the arm in its first patch's start pose on the IK branch of
    ``branch_q_rad`` (the job's start pose, whose branch the serial job keeps), the loop from
    there, its log and maps written (no images)."""
    with signals_as_stop_requests():  # a SIGTERM before the loop: a stop at its first step
        return _run_station(config, cell_config, job, patches, folder, branch_q_rad)


def _run_station(
    config: TrialConfig, cell_config: TrialConfig, job: JobPlan, patches: range, folder: Path,
    branch_q_rad: np.ndarray,
) -> StationRun:  # fmt: skip
    started_s = time.perf_counter()
    jit.warm_up()
    output = config.output.model_copy(update={"images": False, "report": False, "video": False})
    quiet = config.model_copy(update={"output": output})
    folder.mkdir(parents=True, exist_ok=True)
    cell_config = station_cell_config(cell_config, job, patches.start)
    branch = None if patches.start == 0 else branch_q_rad  # the first: the job's own start
    trial = TrialRun(quiet, cell_config, job, folder, apart=patches, branch_q_rad=branch)
    trial.open()
    start_wall_s, cpu_started_s = time.perf_counter() - started_s, time.process_time()
    error: str | None = None
    try:
        trial.run(False, False, None)
    except Exception as exc:
        error = f"error: {type(exc).__name__}: {exc}"
        raise
    finally:
        loop_cpu_s = time.process_time() - cpu_started_s
        outcome = trial.finish(error)
    stack, soil = trial.loop.stack, trial.loop.soil.grids
    felt = stack.touch_map.grids
    return StationRun(
        patches, outcome.status, outcome.abort_reason, float(trial.loop.data.time),
        start_wall_s, outcome.wall_s, loop_cpu_s, outcome.compiled_steps, stack.patch_counts,
        tuple(stack.recoveries), tuple(stack.skipped), soil.removed, soil.pressed,
        (felt.felt_count, felt.point_sum, felt.normal_sum, felt.last_seen_s, felt.lag_s),
    )  # fmt: skip


def run_stations(
    config: TrialConfig, cell_config: TrialConfig, job: JobPlan, out_dir: Path,
    start_q_rad: np.ndarray, scheduler: str | None = None, progress: bool = True,
) -> list[StationRun]:  # fmt: skip
    """Every station of ``job`` apart (``run_station``, on the branch of the job's start pose
    ``start_q_rad``), in ``processes_for`` processes or on the Dask cluster at ``scheduler``;
    their runs in plan order. The first Ctrl-C or SIGTERM is passed on to the stations as
    SIGTERM, which each answers with its retract."""
    folder = Path(out_dir).resolve() / STATIONS_DIR
    shutil.rmtree(folder, ignore_errors=True)  # an earlier run's
    tasks = [
        (config, cell_config, job, patches, folder / f"S{index + 1}", start_q_rad)
        for index, patches in enumerate(station_patches(job))
    ]

    def done(run: StationRun) -> None:
        if progress:
            print(_station_line(job, run), flush=True)

    processes = processes_for(config, job)
    if progress:
        where = f"{processes} processes" if scheduler is None else f"the Dask cluster {scheduler}"
        print(f"{len(tasks)} stations apart on {where}", flush=True)
    if scheduler is not None:
        return _on_dask(tasks, scheduler, done)
    return _in_processes(tasks, processes, done)


def _station_line(job: JobPlan, run: StationRun) -> str:
    station = job.patches[run.patches.start].station + 1
    reason = "" if run.abort_reason is None else f" ({run.abort_reason})"
    return (
        f"station S{station} (patches {run.patches.start + 1}-{run.patches.stop}): "
        f"{run.status}{reason}, {run.end_s:.1f} s simulated in {run.wall_s:.1f} s"
    )


Task = tuple[TrialConfig, TrialConfig, JobPlan, range, Path, np.ndarray]


def _in_processes(
    tasks: Sequence[Task], processes: int, done: Callable[[StationRun], None]
) -> list[StationRun]:
    """The stations in ``processes`` spawned processes, which leave Ctrl-C to this one: it
    passes the first Ctrl-C or SIGTERM on as SIGTERM, and starts no station after it. A
    station that could not answer it (stopped before its loop, or never started) makes the
    job ``Interrupted``."""
    pool = ProcessPoolExecutor(
        processes, mp_context=multiprocessing.get_context("spawn"), initializer=_no_ctrl_c
    )
    futures: list[Future[StationRun]] = [pool.submit(run_station, *task) for task in tasks]
    passed_on = False
    try:
        with signals_as_stop_requests() as requests:
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                for future in finished:
                    done(future.result())
                if requests.count > 0 and not passed_on:
                    passed_on = True
                    for future in pending:
                        future.cancel()  # those not started
                    for worker in multiprocessing.active_children():
                        worker.terminate()  # SIGTERM: the station's loop stops and retracts
    except BaseException as exc:
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in multiprocessing.active_children():
            worker.terminate()
        if passed_on and not isinstance(exc, KeyboardInterrupt):
            raise Interrupted from exc
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return [future.result() for future in futures]


def _no_ctrl_c() -> None:
    """A station's process ignores Ctrl-C, which the terminal sends to every process of the
    run: the job's process passes it on as SIGTERM, once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _on_dask(
    tasks: Sequence[Task], scheduler: str, done: Callable[[StationRun], None]
) -> list[StationRun]:
    from cabclean.cluster import dask_client

    with dask_client(scheduler) as client:
        from dask.distributed import as_completed

        futures = [client.submit(run_station, *task, pure=False) for task in tasks]
        runs: dict[str, StationRun] = {}
        try:
            for future in as_completed(futures):
                runs[future.key] = future.result()
                done(runs[future.key])
        except BaseException:
            client.cancel(futures)
            raise
        return [runs[future.key] for future in futures]


def merge_stations(
    runs: Sequence[StationRun], config: TrialConfig, cell: Cell, out_dir: Path, wall_s: float
) -> TrialOutcome:
    """Write the job's log, soil map, touch map (with its truth) and images from its stations'
    (module docstring); how the job ended: stopped if any station stopped (the first's
    reason, in plan order), else with skips if any skipped."""
    out_dir = Path(out_dir)
    job = cell.job
    shifts_s = np.cumsum([0.0] + [run.end_s for run in runs[:-1]])
    logs = [out_dir / STATIONS_DIR / f"S{index + 1}" / LOG_FILE for index in range(len(runs))]
    join_logs(logs, partial_path(out_dir / LOG_FILE), shifts_s=shifts_s.tolist())
    replace_whole(partial_path(out_dir / LOG_FILE), out_dir / LOG_FILE)
    for log in logs:
        log.unlink()
        remove_parts(log.parent)
    soil = SoilMap(cell.soil_region, config.soil)
    touch = TouchMap(job.cab_plane, job.target, pad_spread_m2=cell.tool.pad_spread_m2)
    touch.mark_gaps(job.gap_u_m, job.gap_v_m)
    for run, shift_s in zip(runs, shifts_s, strict=True):
        _add_soil(soil, run)
        _add_touch(touch, run, float(shift_s))
    soil.save(out_dir / SOIL_FILE)
    touch.save(out_dir / TOUCH_MAP_FILE)
    touch.save_exports(out_dir)
    save_touch_truth(out_dir / TOUCH_TRUTH_FILE, cell.surface, touch, 0.5 * config.tool.pad_width_m)
    if config.output.images:
        _save_images(cell, soil, out_dir)
    return _outcome(runs, wall_s)


def _add_soil(soil: SoilMap, run: StationRun) -> None:
    grids = soil.grids
    np.add(grids.removed, run.soil_removed, out=grids.removed)
    np.maximum(grids.pressed, run.soil_pressed, out=grids.pressed)


def _add_touch(touch: TouchMap, run: StationRun, shift_s: float) -> None:
    grids = touch.grids
    count, point_sum, normal_sum, last_seen_s, lag_s = run.touch
    for grid, station_grid in (
        (grids.felt_count, count),
        (grids.point_sum, point_sum),
        (grids.normal_sum, normal_sum),
    ):
        np.add(grid, station_grid, out=grid)
    np.fmax(grids.last_seen_s, last_seen_s + shift_s, out=grids.last_seen_s)
    np.maximum(grids.lag_s, lag_s, out=grids.lag_s)


def _save_images(cell: Cell, soil: SoilMap, out_dir: Path) -> None:
    """The before and after images of the front camera, which shows the surface alone."""
    data = mujoco.MjData(cell.model)
    data.qpos[cell.arm.qpos_adr] = cell.start_q_rad
    mujoco.mj_forward(cell.model, data)
    images = ImageRecorder(cell, cell.soil_texture)
    try:
        images.save_before(out_dir, data, SoilMap(cell.soil_region, cell.config.soil))
        images.save_after(out_dir, data, soil)
    finally:
        images.close()


def _outcome(runs: Sequence[StationRun], wall_s: float) -> TrialOutcome:
    stopped = [run for run in runs if run.status == "aborted"]
    skipped = tuple(area for run in runs for area in run.skipped)
    status = "aborted" if stopped else "completed_with_skips" if skipped else "completed"
    counts = PatchCounts(
        sum(run.counts.contact_loss_events for run in runs),
        sum(run.counts.contact_lost_s for run in runs),
        sum(run.counts.slowed_s for run in runs),
    )
    recovery = recovery_metrics([event for run in runs for event in run.recoveries], skipped)
    return TrialOutcome(
        status, stopped[0].abort_reason if stopped else None, wall_s, dict(counts.metrics()),
        sum(run.compiled_steps for run in runs), None, recovery,
    )  # fmt: skip


def apart_metrics(runs: Sequence[StationRun], processes: int | str) -> dict[str, Any]:
    """``metrics.json``'s ``stations_apart``: where they ran, and each one's times."""
    return {
        "processes": processes,
        "stations": [
            {
                "patches": [run.patches.start, run.patches.stop - 1], "status": run.status,
                "sim_time_s": round(run.end_s, 4), "start_wall_s": round(run.start_wall_s, 3),
                "loop_wall_s": round(run.wall_s, 3), "loop_cpu_s": round(run.loop_cpu_s, 3),
            }
            for run in runs
        ],
    }  # fmt: skip
