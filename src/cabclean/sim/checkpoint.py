"""A whole-front job's checkpoint: what a job stopped at any instant resumes from (issue 32).

As each patch but the first begins (the one before lifted off from, the transfer to a new
station made), a simulated whole-front job writes into its folder's ``parts/`` the log part
that ends there (``log-NNN.parquet``: patch NNN and the way from it), the soil map's and the
touch map's grids as the patches left them (``state-NNN.npz``) and ``checkpoint.json``: the
patches finished, the simulated time, the arm's joint angles and the rail's coordinate then,
the sweeps' counts, the loop's wall time and compiled steps so far, and the patches the job was
resumed at. Each file is written under a temporary name, flushed to disk and renamed over its
name (``os.replace``), the checkpoint last: a kill at any instant leaves the last checkpoint
and the files it names whole. A run writes them in the log's thread, in that order, while the
loop goes on (``LogWriter.then``), of copies of the maps taken as the patch began. A resumed
job (``resume_from``) drops what came after them, records the resume and goes on at the next
patch, the arm and the rail where they stood (at rest), the maps restored.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any, NamedTuple

import numpy as np

from cabclean.config import ConfigError
from cabclean.planning.touch_map import TouchMap
from cabclean.run_files import (
    CHECKPOINT_FILE,
    LOG_FILE,
    METRICS_FILE,
    PARTIAL_SUFFIX,
    PARTS_DIR,
    log_part_name,
)
from cabclean.sim.soil import SoilMap
from cabclean.stack import PatchCounts

CHECKPOINT_FORMAT = 1


class Checkpoint(NamedTuple):
    """What a whole-front job had done as its next patch began, and where its robot stood."""

    patches_finished: int  # patches 0 .. patches_finished - 1: the job goes on at this one
    t_s: float  # the simulated time as the next patch began
    wall_s: float  # the loop's wall time of the work kept (a stopped run's later work is lost)
    compiled_steps: int  # control steps of that work the compiled sweep ran
    counts: PatchCounts  # the finished patches' sweeps' counts
    resumed_at: tuple[int, ...]  # the patch each resume went on at, in order
    arm_q_rad: tuple[float, ...]  # the arm's joint angles as the next patch began
    rail_m: float | None  # the rail's coordinate then (None: no rail)
    recoveries: tuple[dict[str, Any], ...] = ()  # the finished patches' (``CleaningStack``'s)
    skipped: tuple[dict[str, Any], ...] = ()  # the strips their skips left

    def resumed(self) -> dict[str, Any]:
        """``metrics.json``'s ``resumed``: how many times, at which patches (0 first)."""
        return {"count": len(self.resumed_at), "at_patch_index": list(self.resumed_at)}


def parts_dir(run_dir: Path) -> Path:
    return Path(run_dir) / PARTS_DIR


def partial_path(path: Path) -> Path:
    """Where ``path`` is written before it is whole."""
    return path.with_name(path.name + PARTIAL_SUFFIX)


def _state_name(patches_finished: int) -> str:
    return f"state-{patches_finished:03d}.npz"


def replace_whole(partial: Path, path: Path) -> None:
    """Flush the closed file ``partial`` to disk and rename it to ``path``, atomically."""
    descriptor = os.open(partial, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
    os.replace(partial, path)
    folder = os.open(path.parent, os.O_RDONLY)  # the rename itself, on disk
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def write_whole(path: Path, write: Callable[[IO[bytes]], object]) -> None:
    """Write ``path`` with ``write`` so that it is, at any instant, the old file or the new."""
    partial = partial_path(path)
    with open(partial, "wb") as stream:
        write(stream)
    replace_whole(partial, path)


def write_checkpoint(run_dir: Path, checkpoint: Checkpoint, maps: dict[str, np.ndarray]) -> None:
    """The maps' state (``maps_state``), then ``checkpoint.json`` naming it; the older state is
    then removed. The log parts it counts must be whole already (``replace_whole``)."""
    folder = parts_dir(run_dir)
    state = _state_name(checkpoint.patches_finished)
    write_whole(folder / state, lambda stream: np.savez(stream, allow_pickle=False, **maps))
    _write_record(folder, checkpoint)
    for older in folder.glob("state-*.npz"):
        if older.name != state:
            older.unlink()


def maps_state(soil: SoilMap, touch: TouchMap) -> dict[str, np.ndarray]:
    """A copy of the maps' grids a checkpoint keeps (``write_checkpoint``), as they are now."""
    return {key: grid.copy() for key, grid in _state_arrays(soil, touch).items()}


def _write_record(folder: Path, checkpoint: Checkpoint) -> None:
    record = {
        "format": CHECKPOINT_FORMAT,
        "patches_finished": checkpoint.patches_finished,
        "t_s": checkpoint.t_s,
        "wall_s": checkpoint.wall_s,
        "compiled_steps": checkpoint.compiled_steps,
        "counts": checkpoint.counts._asdict(),
        "resumed_at": list(checkpoint.resumed_at),
        "arm_q_rad": list(checkpoint.arm_q_rad),
        "rail_m": checkpoint.rail_m,
        "recoveries": list(checkpoint.recoveries),
        "skipped": list(checkpoint.skipped),
        "state": _state_name(checkpoint.patches_finished),
        "parts": [log_part_name(index) for index in range(checkpoint.patches_finished)],
    }
    text = json.dumps(record, indent=2) + "\n"
    write_whole(folder / CHECKPOINT_FILE, lambda stream: stream.write(text.encode()))


def read_checkpoint(run_dir: Path) -> Checkpoint | None:
    """The folder's checkpoint, or None when it has none."""
    path = parts_dir(run_dir) / CHECKPOINT_FILE
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        return Checkpoint(
            int(record["patches_finished"]), float(record["t_s"]), float(record["wall_s"]),
            int(record["compiled_steps"]), PatchCounts(**record["counts"]),
            tuple(int(index) for index in record["resumed_at"]),
            tuple(float(q) for q in record["arm_q_rad"]),
            None if record["rail_m"] is None else float(record["rail_m"]),
            tuple(record.get("recoveries", [])), tuple(record.get("skipped", [])),
        )  # fmt: skip
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{path}: not a checkpoint ({exc})") from exc


def resumable_checkpoint(run_dir: Path) -> Checkpoint:
    """The checkpoint ``--resume run_dir`` goes on from; ConfigError when there is none."""
    checkpoint = read_checkpoint(run_dir)
    if checkpoint is None:
        raise ConfigError(
            f"--resume {run_dir}: no checkpoint ({PARTS_DIR}/{CHECKPOINT_FILE}): its job ended "
            "completed, or stopped before its first patch was finished (run it again)"
        )
    return checkpoint


def resume_from(run_dir: Path) -> Checkpoint:
    """Make ``run_dir`` ready to go on from its checkpoint, and record the resume in it.

    What came after the checkpoint goes: the log parts of later patches, files half written,
    and the joined log and metrics of a run that ended after it (they are written again when
    the resumed job ends). ConfigError when the folder has no checkpoint.
    """
    run_dir = Path(run_dir)
    checkpoint = resumable_checkpoint(run_dir)
    folder = parts_dir(run_dir)
    kept = {log_part_name(index) for index in range(checkpoint.patches_finished)}
    kept |= {CHECKPOINT_FILE, _state_name(checkpoint.patches_finished)}
    for path in folder.iterdir():
        if path.name not in kept:
            path.unlink()
    _remove_joined(run_dir)
    resumed = checkpoint._replace(resumed_at=(*checkpoint.resumed_at, checkpoint.patches_finished))
    _write_record(folder, resumed)
    return resumed


def restore_maps(run_dir: Path, checkpoint: Checkpoint, soil: SoilMap, touch: TouchMap) -> None:
    """Put the checkpoint's state into the maps' own grids, in place (a compiled step holds
    them)."""
    path = parts_dir(run_dir) / _state_name(checkpoint.patches_finished)
    with np.load(path) as state:
        for key, grid in _state_arrays(soil, touch).items():
            np.copyto(grid, state[key])


def _state_arrays(soil: SoilMap, touch: TouchMap) -> dict[str, np.ndarray]:
    """The maps' own grids that a checkpoint keeps, by name: the soil taken off and where it
    was pressed; the touch map's counts, sums, last times seen and largest lags."""
    wiped, felt = soil.grids, touch.grids
    return {
        "soil_removed": wiped.removed, "soil_pressed": wiped.pressed,
        "touch_count": felt.felt_count, "touch_point_sum": felt.point_sum,
        "touch_normal_sum": felt.normal_sum, "touch_last_seen_s": felt.last_seen_s,
        "touch_lag_s": felt.lag_s,
    }  # fmt: skip


def start_afresh(run_dir: Path) -> None:
    """Clear what an earlier run left in ``run_dir`` that this new job would be read by: its
    log, whole or in parts (``run_files.log_paths`` takes a ``trial.parquet`` before any part,
    so a job run again into its folder was judged on the old log), its checkpoint and its
    metrics."""
    remove_parts(run_dir)
    _remove_joined(run_dir)


def _remove_joined(run_dir: Path) -> None:
    """Remove the joined log and the metrics, whole or half written."""
    for name in (LOG_FILE, METRICS_FILE):
        for path in (run_dir / name, partial_path(run_dir / name)):
            path.unlink(missing_ok=True)


def remove_parts(run_dir: Path) -> None:
    """Remove the parts and the checkpoint: a completed job has nothing left to resume."""
    shutil.rmtree(parts_dir(run_dir), ignore_errors=True)
