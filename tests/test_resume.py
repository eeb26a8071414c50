"""``cabclean run --resume``: a whole-front job killed at any instant goes on from its checkpoint.

The front is test_ur_front's reduced one: two stations on the rail, a patch of two passes each.
One run goes uninterrupted; another, in its own process, is killed with SIGKILL at a random
moment after its first patch's checkpoint and resumed. The resumed job is checked against the
uninterrupted one (its soil map, its rows up to the checkpoint, its folder's files) and the
killed folder (its checkpoint, the log read from its parts); the refusals and the checkpoint's
atomic writes are checked apart, without a trial.
"""

from __future__ import annotations

import json
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow.parquet as pq
import pytest
from test_ur_front import SMALL_FRONT  # two stations, a patch of two passes each
from typer.testing import CliRunner, Result

from cabclean.cli import app
from cabclean.config import dump_config, load_config
from cabclean.log import PHASES, LogWriter, TrialLog, join_logs, read_log, read_run_log
from cabclean.metrics.coverage import CLEAN_BELOW, SoilRecord, load_soil
from cabclean.planning.touch_map import TouchMap
from cabclean.prior import vertical_plane
from cabclean.run_files import TrialResult
from cabclean.runner import run_trial
from cabclean.sim.checkpoint import (
    Checkpoint,
    maps_state,
    partial_path,
    read_checkpoint,
    restore_maps,
    write_checkpoint,
    write_whole,
)
from cabclean.sim.soil import SoilMap
from cabclean.stack import PatchCounts

KILL_SEED = 32  # the kill comes this seed's random delay after the first checkpoint


def invoke(*args: str | Path) -> Result:
    return CliRunner().invoke(app, [str(arg) for arg in args])


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    config = load_config(None, SMALL_FRONT)
    return run_trial(config, tmp_path_factory.mktemp("uninterrupted"), progress=False)


class Killed(NamedTuple):
    snapshot: Path  # the folder as the kill left it
    out_dir: Path  # the same folder, then resumed
    resumed: Result  # ``cabclean run --resume``'s


def kill_when(ready: Path, *args: str | Path) -> None:
    """``cabclean run *args`` in its own process, killed with SIGKILL a random moment (0 to
    0.3 s) after the file ``ready`` appears."""
    command = [sys.executable, "-m", "cabclean.cli", "run", *(str(arg) for arg in args)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while not ready.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"no {ready.name} in time"
        time.sleep(0.01)
    time.sleep(random.Random(KILL_SEED).uniform(0.0, 0.3))
    assert process.poll() is None, "the job ended before the kill"
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)


@pytest.fixture(scope="module")
def killed(tmp_path_factory: pytest.TempPathFactory) -> Killed:
    """The job killed after its first checkpoint, then resumed with a ``--set`` that changes
    nothing."""
    out_dir = tmp_path_factory.mktemp("killed")
    overrides = [arg for key in SMALL_FRONT for arg in ("--set", key)]
    kill_when(out_dir / "parts" / "checkpoint.json", "--out", out_dir, *overrides)
    snapshot = tmp_path_factory.mktemp("snapshot") / "run"
    shutil.copytree(out_dir, snapshot)
    resumed = invoke("run", "--resume", out_dir, "--set", "task.scope=front")
    return Killed(snapshot, out_dir, resumed)


def metrics_of(folder: Path) -> dict[str, object]:
    metrics: dict[str, object] = json.loads((folder / "metrics.json").read_text())
    return metrics


def rows_equal(a: TrialLog, b: TrialLog, rows: int) -> bool:
    """Whether the first ``rows`` rows of two logs hold the same values (NaN equal to NaN)."""
    return list(a.columns) == list(b.columns) and all(
        np.array_equal(a[name][:rows], b[name][:rows], equal_nan=True) for name in a.columns
    )


# --- the killed folder -----------------------------------------------------------------------
def test_a_killed_job_leaves_its_checkpoint_and_the_log_up_to_it(
    killed: Killed, uninterrupted: TrialResult
) -> None:
    checkpoint = read_checkpoint(killed.snapshot)
    assert checkpoint is not None and checkpoint.patches_finished == 1
    log = read_run_log(killed.snapshot)  # the whole parts, read as one log
    assert set(log["patch_index"]) == {0.0}
    whole = read_log(uninterrupted.out_dir / "trial.parquet")
    assert rows_equal(log, whole, len(log))  # value for value the uninterrupted run's
    assert log["t_s"][-1] < checkpoint.t_s == whole["t_s"][len(log)]  # as the next one began


# --- the resumed job -------------------------------------------------------------------------
def test_the_resumed_job_completes_every_patch_and_covers_the_target(killed: Killed) -> None:
    assert killed.resumed.exit_code == 0, killed.resumed.output
    metrics = metrics_of(killed.out_dir)
    assert metrics["status"] == "completed"
    job = metrics["job"]
    assert isinstance(job, dict) and job["patches_completed"] == job["patches"] == 2
    coverage = metrics["coverage"]
    assert isinstance(coverage, dict) and coverage["covered_fraction"] >= 0.995


def covered_cells(soil: SoilRecord) -> np.ndarray:
    return np.asarray(soil.remaining < CLEAN_BELOW)


def within_a_cell(mask: np.ndarray, other: np.ndarray) -> bool:
    """Whether every cell of ``mask`` is a cell of ``other`` or next to one (8-neighbours)."""
    padded = np.pad(other, 1)
    rows, cols = other.shape
    grown = np.zeros_like(other)
    for di in range(3):
        for dj in range(3):
            grown |= padded[di : di + rows, dj : dj + cols]
    return bool(np.all(grown[mask]))


def test_the_resumed_soil_map_is_the_uninterrupted_one_within_a_soil_cell(
    killed: Killed, uninterrupted: TrialResult
) -> None:
    """Where soil is left, and where it is gone, lie within a cell of where the uninterrupted
    run left it: the resumed arm starts its second patch at rest, its filter and integrators
    afresh, so its pad runs a little apart, but cleans the same cells."""
    resumed = load_soil(killed.out_dir / "soil.npz")
    whole = load_soil(uninterrupted.out_dir / "soil.npz")
    assert resumed.remaining.shape == whole.remaining.shape
    ours, theirs = covered_cells(resumed), covered_cells(whole)
    assert within_a_cell(ours, theirs) and within_a_cell(theirs, ours)
    assert within_a_cell(~ours, ~theirs) and within_a_cell(~theirs, ~ours)


def test_the_resumed_log_keeps_the_finished_patch_and_goes_on_at_the_checkpoint(
    killed: Killed, uninterrupted: TrialResult
) -> None:
    """The first patch's rows, and the transfer's, are the uninterrupted run's; the next patch
    starts at the checkpoint's time with its free move, the arm where the uninterrupted run's
    was then, and the rail too: no rail move follows."""
    checkpoint = read_checkpoint(killed.snapshot)
    assert checkpoint is not None
    finished_rows = len(read_run_log(killed.snapshot))
    log = read_log(killed.out_dir / "trial.parquet")
    whole = read_log(uninterrupted.out_dir / "trial.parquet")
    assert rows_equal(log, whole, finished_rows)
    assert log["t_s"][finished_rows] == checkpoint.t_s
    assert (log["patch_index"][finished_rows], log["phase"][finished_rows]) == (1, 0)
    joints = [f"q{i}_rad" for i in range(len(checkpoint.arm_q_rad))]
    assert np.array_equal(log.stack(*joints)[finished_rows], whole.stack(*joints)[finished_rows])
    later = log["phase"][finished_rows:]
    assert PHASES.index("rail") not in later and PHASES.index("abort") not in later


def test_metrics_json_says_the_job_was_resumed_and_at_which_patch(killed: Killed) -> None:
    assert metrics_of(killed.out_dir)["resumed"] == {"count": 1, "at_patch_index": [1]}


def test_a_resumed_job_ends_with_the_files_of_a_job_never_stopped(
    killed: Killed, uninterrupted: TrialResult
) -> None:
    def names(folder: Path) -> list[str]:
        return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))

    assert names(killed.out_dir) == names(uninterrupted.out_dir)
    assert "resumed" not in metrics_of(uninterrupted.out_dir)


def test_a_job_killed_again_while_resumed_resumes_again_and_counts_both(
    tmp_path: Path, uninterrupted: TrialResult
) -> None:
    overrides = [arg for key in SMALL_FRONT for arg in ("--set", key)]
    kill_when(tmp_path / "parts" / "checkpoint.json", "--out", tmp_path, *overrides)
    part = tmp_path / "parts" / "log-001.parquet.partial"  # opened again by the resumed run
    part.unlink(missing_ok=True)
    kill_when(part, "--resume", tmp_path)
    assert invoke("run", "--resume", tmp_path).exit_code == 0
    metrics = metrics_of(tmp_path)
    assert metrics["resumed"] == {"count": 2, "at_patch_index": [1, 1]}
    resumed, whole = load_soil(tmp_path / "soil.npz"), load_soil(uninterrupted.out_dir / "soil.npz")
    ours, theirs = covered_cells(resumed), covered_cells(whole)
    assert within_a_cell(ours, theirs) and within_a_cell(theirs, ours)


def test_a_completed_job_is_not_resumed(uninterrupted: TrialResult) -> None:
    result = invoke("run", "--resume", uninterrupted.out_dir)
    assert result.exit_code == 2
    assert "no checkpoint" in result.output and len(result.output.splitlines()) == 1


def test_a_job_run_again_into_its_folder_is_judged_on_its_own_log(
    uninterrupted: TrialResult, tmp_path: Path
) -> None:
    """A completed job's ``trial.parquet`` left in the folder was once joined in place of the
    new job's parts, so the new run reported the old one's figures."""
    out_dir = tmp_path / "again"
    shutil.copytree(uninterrupted.out_dir, out_dir)
    slower = load_config(None, [*SMALL_FRONT, "task.speed_m_s=0.1"])
    again = run_trial(slower, out_dir, progress=False)
    log = read_run_log(out_dir)
    assert log.meta["speed_m_s"] == 0.1
    earlier_s = read_run_log(uninterrupted.out_dir).columns["t_s"][-1]
    assert log.columns["t_s"][-1] > earlier_s + 1.0  # the slower passes take longer
    assert again.metrics["timing"]["sim_time_s"] == pytest.approx(log.columns["t_s"][-1])


# --- refusals, without a trial ---------------------------------------------------------------
def folder_with_config(tmp_path: Path, overrides: list[str]) -> Path:
    (tmp_path / "config.yaml").write_text(dump_config(load_config(None, overrides)))
    return tmp_path


def test_a_changed_configuration_is_refused_naming_the_keys(tmp_path: Path) -> None:
    folder = folder_with_config(tmp_path, SMALL_FRONT)
    result = invoke("run", "--resume", folder, "--set", "task.force_n=25", "--set", "sim.seed=3")
    assert result.exit_code == 2
    assert result.output.count("\n") == 1
    assert "differs" in result.output and "sim.seed, task.force_n" in result.output


def test_a_configuration_file_unlike_the_folders_is_refused(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    folder = folder_with_config(tmp_path / "run", SMALL_FRONT)
    other = tmp_path / "other.yaml"
    other.write_text("task: {scope: front, speed_m_s: 0.2}\n")
    result = invoke("run", other, "--resume", folder)
    assert result.exit_code == 2
    assert "prior.bottom_m" in result.output and "task.speed_m_s" not in result.output


def test_a_single_patch_run_is_refused(tmp_path: Path) -> None:
    folder = folder_with_config(tmp_path, ["task.scope=patch"])
    result = invoke("run", "--resume", folder)
    assert result.exit_code == 2
    assert "task.scope: patch" in result.output and "whole-front job" in result.output


def test_a_folder_without_a_checkpoint_is_refused(tmp_path: Path) -> None:
    result = invoke("run", "--resume", folder_with_config(tmp_path, SMALL_FRONT))
    assert result.exit_code == 2
    assert "no checkpoint" in result.output and len(result.output.splitlines()) == 1


def test_resume_refuses_an_output_folder_of_its_own(tmp_path: Path) -> None:
    result = invoke("run", "--resume", tmp_path, "--out", tmp_path / "elsewhere")
    assert result.exit_code == 2 and "--out" in result.output


# --- the checkpoint's files ------------------------------------------------------------------
def test_a_write_that_fails_half_way_leaves_the_file_as_it_was(tmp_path: Path) -> None:
    path = tmp_path / "checkpoint.json"
    path.write_text("old")

    def half_then_fail(stream: object) -> None:
        assert hasattr(stream, "write")
        stream.write(b"ne")
        raise OSError("killed")

    with pytest.raises(OSError, match="killed"):
        write_whole(path, half_then_fail)
    assert path.read_text() == "old"
    write_whole(path, lambda stream: stream.write(b"new"))
    assert path.read_text() == "new" and not partial_path(path).exists()


def test_the_maps_restored_hold_what_the_checkpoint_saved(tmp_path: Path) -> None:
    config = load_config(None, [])
    region = config.task.region
    soil, touch = SoilMap(region, config.soil), TouchMap(vertical_plane(), region)
    (tmp_path / "parts").mkdir()
    centre = np.array([[0.5 * (region.u_min_m + region.u_max_m), region.v_min_m + 0.05]])
    soil.apply_pad(centre, [5000.0], [0.01], 0.02)
    touch.add(vertical_plane().to_world(centre[0, 0], centre[0, 1], 0.002), np.eye(3)[0], 4.0)
    q_rad = (0.1, -1.2, 1.3, -0.4, 0.5, 1.6)
    recovered = ({"patch": 1, "pass": 3, "cause": "sideways force (a snag)", "action": "skip"},)
    skipped = ({"patch": 1, "pass": 3, "area_m2": 0.003, "outlines_uv_m": [[[0.1, 1.0]]]},)
    counts = PatchCounts(1, 0.2, 0.3)
    checkpoint = Checkpoint(3, 12.5, 4.0, 100, counts, (2,), q_rad, 0.75, recovered, skipped)
    write_checkpoint(tmp_path, checkpoint, maps_state(soil, touch))
    assert read_checkpoint(tmp_path) == checkpoint
    soil_again, touch_again = SoilMap(region, config.soil), TouchMap(vertical_plane(), region)
    restore_maps(tmp_path, checkpoint, soil_again, touch_again)
    assert np.array_equal(soil_again.remaining, soil.remaining) and soil.removed_fraction > 0
    assert np.array_equal(touch_again.count, touch.count) and touch.count.sum() == 1
    assert np.array_equal(touch_again.depth_m, touch.depth_m, equal_nan=True)
    assert np.array_equal(touch_again.last_seen_s, touch.last_seen_s, equal_nan=True)


def test_a_log_written_in_parts_and_joined_is_the_file_written_whole(tmp_path: Path) -> None:
    """The same rows, the same row groups, the same bytes; the parts read as one before."""
    columns = ("t_s", "phase", "x")
    rows = np.column_stack([np.arange(23.0), np.arange(23) % 3, np.sin(np.arange(23.0))])
    (tmp_path / "parts").mkdir()
    whole = LogWriter(tmp_path / "whole.parquet", columns, {"a": 1}, rows_per_group=5)
    parted = LogWriter(tmp_path / "parts" / "log-000.parquet", columns, {"a": 1}, 5)
    for index, row in enumerate(rows):
        whole.append(row)
        parted.append(row)
        if index in (6, 13):  # ends of patches: a part ends there
            parted.next_file(tmp_path / "parts" / f"log-{1 + (index > 6):03d}.parquet")
    whole.close()
    parted.close()
    assert np.array_equal(read_run_log(tmp_path).stack(*columns), rows)  # no trial.parquet
    parts = sorted((tmp_path / "parts").glob("*.parquet"))
    join_logs(parts, tmp_path / "joined.parquet", rows_per_group=5)
    joined = pq.ParquetFile(tmp_path / "joined.parquet").metadata
    assert [joined.row_group(i).num_rows for i in range(joined.num_row_groups)] == [5] * 4 + [3]
    assert (tmp_path / "joined.parquet").read_bytes() == (tmp_path / "whole.parquet").read_bytes()
