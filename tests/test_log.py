"""The log's columns and docs/log.md, which explains them; the writer, in the loop and in a
thread of its own."""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cabclean.log import LogWriter, log_columns, log_reference

DOC = Path(__file__).parents[1] / "docs" / "log.md"

# The columns as the log wrote them before they were explained beside their names, with
# ``true_link_force_n`` since (issue 30): a change here changes every log.
COLUMNS_OF_TWO_JOINTS = (
    "t_s", "phase", "patch_index", "pass_index", "setpoint_n",
    "sensor_fx_n", "sensor_fy_n", "sensor_fz_n", "sensor_mx_nm", "sensor_my_nm", "sensor_mz_nm",
    "sensor_raw_fx_n", "sensor_raw_fy_n", "sensor_raw_fz_n",
    "px_m", "py_m", "pz_m", "zx", "zy", "zz", "xx", "xy", "xz", "pad_top_m",
    "ref_u_m", "ref_v_m", "pos_u_m", "pos_v_m", "pos_depth_m",
    "true_force_n", "true_nx", "true_ny", "true_nz", "true_fx_n", "true_fy_n", "true_fz_n",
    "true_pad_nx", "true_pad_ny", "true_pad_nz", "true_depth_m", "true_pad_depth_m",
    "true_contact_top_m", "true_link_force_n", "q0_rad", "q1_rad", "tau0_nm", "tau1_nm",
)  # fmt: skip


def documented_columns(n_joints: int) -> list[str]:
    """The names in the first cell of each row of docs/log.md's table, ``{i}`` expanded."""
    names = []
    for line in DOC.read_text().splitlines():
        if not line.startswith("| `"):
            continue
        for name in re.findall(r"`([^`]+)`", line.split("|")[1]):
            names += [name.format(i=i) for i in range(n_joints)] if "{i}" in name else [name]
    return names


def test_the_columns_are_those_the_log_always_had() -> None:
    assert log_columns(2) == COLUMNS_OF_TWO_JOINTS


def test_the_log_reference_in_docs_is_current() -> None:
    regenerate = (
        "docs/log.md is stale: python -c 'from cabclean.log import "
        'log_reference as r; print(r(), end="")\' > docs/log.md'
    )
    assert DOC.read_text() == log_reference(), regenerate


@pytest.mark.parametrize("n_joints", [6, 7])
def test_every_column_is_documented_exactly_once(n_joints: int) -> None:
    counts = Counter(documented_columns(n_joints))
    assert {name: counts[name] for name in log_columns(n_joints)} == dict.fromkeys(
        log_columns(n_joints), 1
    )


@pytest.mark.parametrize("n_joints", [6, 7])
def test_no_documented_column_is_missing_from_the_log(n_joints: int) -> None:
    assert set(documented_columns(n_joints)) <= set(log_columns(n_joints))


def test_a_documented_row_gives_the_unit_and_frame() -> None:
    assert "| `sensor_fx_n`, `sensor_fy_n`, `sensor_fz_n` | N | S (tool axes) |" in DOC.read_text()


def _write_parts(
    folder: Path, background: bool, before_flush: Callable[[np.ndarray], None]
) -> list[Path]:
    """23 rows in blocks of 5, kept in three parts (``next_file``) as a job keeps its log."""
    columns = ("t_s", "phase", "x")
    rows = np.column_stack([np.arange(23.0), np.arange(23) % 3, np.sin(np.arange(23.0))])
    folder.mkdir()
    paths = [folder / f"log-{k:03d}.parquet" for k in range(3)]
    writer = LogWriter(paths[0], columns, {"a": 1}, 5, before_flush, background=background)
    for index, row in enumerate(rows):
        writer.append(row)
        if index in (6, 13):
            writer.next_file(paths[1 + (index > 6)])
    writer.close()
    return paths


def _doubled_x(block: np.ndarray) -> None:
    block[:, 2] *= 2.0


def test_a_log_written_in_its_own_thread_is_the_log_written_in_the_loop(tmp_path: Path) -> None:
    """The same bytes in every part, the blocks completed by ``before_flush`` alike."""
    in_loop = _write_parts(tmp_path / "loop", background=False, before_flush=_doubled_x)
    in_thread = _write_parts(tmp_path / "thread", background=True, before_flush=_doubled_x)
    for a, b in zip(in_loop, in_thread, strict=True):
        assert a.read_bytes() == b.read_bytes()


def test_work_given_then_runs_after_the_blocks_flushed_before_it(tmp_path: Path) -> None:
    done: list[str] = []

    def note_block(block: np.ndarray) -> None:
        done.append(f"block {block[0, 0]:g}")

    writer = LogWriter(tmp_path / "log.parquet", ("t_s",), {}, 2, note_block, background=True)
    for t_s in range(4):
        writer.append(np.array([float(t_s)]))
        if t_s == 1:
            writer.then(lambda: done.append("then"))
    writer.close()
    assert done == ["block 0", "then", "block 2"]


def test_an_error_in_the_logs_thread_is_raised_once_naming_it(tmp_path: Path) -> None:
    """The loop hears of it at its next call; the work given after it is not done, and
    ``close`` (which a stopped run still calls) does not raise it again."""

    def broken(block: np.ndarray) -> None:
        raise OSError("No space left on device")

    done: list[str] = []
    writer = LogWriter(tmp_path / "log.parquet", ("t_s",), {}, 1, broken, background=True)
    writer.append(np.array([0.0]))  # its block fails in the thread
    with pytest.raises(RuntimeError, match="the log's writer stopped: No space left on device"):
        for _ in range(100):  # until the thread has failed and the loop hears of it
            writer.then(lambda: done.append("then"))
    writer.close()
    assert done == []
