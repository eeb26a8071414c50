"""The trial log: what every control step recorded, written to Parquet as the trial runs.

The log is the one type the simulator (or a real robot's driver) and the judge (``metrics/``)
share. Columns are floats, one row per logged step; the metadata is JSON. Ground-truth columns
(``true_*``) come from the simulator; a real robot's log fills them with NaN and sets
``meta["ground_truth"] = False``.

``BASE_COLUMNS_EXPLAINED`` and ``JOINT_COLUMNS_EXPLAINED`` name every column with its unit,
frame (as in docs/design.md, section 3) and meaning; ``log_columns`` is derived from them and
``log_reference`` writes them out as docs/log.md.
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cabclean.run_files import LOG_FILE, PARTS_DIR, log_paths

PHASES: tuple[str, ...] = (
    "move", "approach", "contact", "sweep", "retract", "done", "abort", "rail",
)  # fmt: skip


class ColumnGroup(NamedTuple):
    """Columns alike (one, or the x, y, z of a vector), in the log's order, and what they hold."""

    names: tuple[str, ...]
    unit: str  # SI; "1" for a unit vector's component, "-" for an index
    frame: str  # the frame the values are expressed in ("-": none)
    meaning: str


_S = "S (tool axes)"
_WORLD = "0 (world)"
_PATCH_PLANE = "P of the row's patch"
_PHASE_NAMES = ", ".join(f"{i} {name}" for i, name in enumerate(PHASES))

BASE_COLUMNS_EXPLAINED: tuple[ColumnGroup, ...] = (
    ColumnGroup(("t_s",), "s", "-",
        "time stamp of the robot state the step acted on: the simulation time, or a real "
        "controller's clock"),
    ColumnGroup(("phase",), "-", "-",
        f"the supervisor's phase, an index into `PHASES`: {_PHASE_NAMES}"),
    ColumnGroup(("patch_index",), "-", "-",
        "the job's patch the step belongs to, 0 first (`meta.patches` describes each)"),
    ColumnGroup(("pass_index",), "-", "-",
        "the raster pass, counted over the whole job (a patch's first is its "
        "`meta.patches[i].first_pass_index`); -1 off the sweep"),
    ColumnGroup(("setpoint_n",), "N", "S (along tool z)",
        "the normal force set point commanded this step, ramped from the force felt at contact "
        "(and where contact is found again) to `task.force_n`; 0 when no force is commanded"),
    ColumnGroup(("sensor_fx_n", "sensor_fy_n", "sensor_fz_n"), "N", _S,
        "force of the filtered wrench the tool applies on the surface, from the F/T reading: "
        "tool weight and tare removed, low-passed at `control.filter_cutoff_hz`; "
        "`sensor_fz_n` > 0 pushes into the surface"),
    ColumnGroup(("sensor_mx_nm", "sensor_my_nm", "sensor_mz_nm"), "N m", _S,
        "moment of that wrench about S (the pad centre on the compressed face)"),
    ColumnGroup(("sensor_raw_fx_n", "sensor_raw_fy_n", "sensor_raw_fz_n"), "N", _S,
        "the same force before the low-pass filter, less the tool's inertial force across its "
        "axis (x and y): what the safety monitor's force limits act on"),
    ColumnGroup(("px_m", "py_m", "pz_m"), "m", _WORLD,
        "origin of S from the robot's kinematics (measured joint angles), placed by the last "
        "step's set point"),
    ColumnGroup(("zx", "zy", "zz"), "1", _WORLD, "the tool axis (S's z, into the surface)"),
    ColumnGroup(("xx", "xy", "xz"), "1", _WORLD,
        "the tool x axis (S's x; it orients the square pad)"),
    ColumnGroup(("pad_top_m",), "m", "0 (world z)",
        "height of the pad face's highest corner, from S's pose and `tool.pad_width_m`: what "
        "the safety monitor holds under the wash line"),
    ColumnGroup(("ref_u_m", "ref_v_m"), "m", _PATCH_PLANE,
        "the raster reference (u, v); the patch's start point outside the sweep, NaN on the "
        "transfer between stations (its move and rail phases)"),
    ColumnGroup(("pos_u_m", "pos_v_m", "pos_depth_m"), "m", _PATCH_PLANE,
        "origin of S in that plane's coordinates (u, v, depth along its normal)"),
    ColumnGroup(("true_force_n",), "N", "along `true_n*`",
        "ground truth: the net contact force (`true_f*`) along the true normal under the pad "
        "centre"),
    ColumnGroup(("true_nx", "true_ny", "true_nz"), "1", _WORLD,
        "ground truth: the surface's normal (into the surface) at S's (u, v) on the cab's plane"),
    ColumnGroup(("true_fx_n", "true_fy_n", "true_fz_n"), "N", _WORLD,
        "ground truth: the net contact force of the tool on the surface in the step's last "
        "physics step (MuJoCo's `tool_on_surface` contact sensor)"),
    ColumnGroup(("true_pad_nx", "true_pad_ny", "true_pad_nz"), "1", _WORLD,
        "ground truth: the normal of the plane fitted to the true surface under the pad's cells "
        "(in S's logged pose; over a panel gap, the panels'); NaN if those points are "
        "collinear"),
    ColumnGroup(("true_depth_m",), "m", "P of the cab (`meta.plane`)",
        "ground truth: the surface's depth along the cab plane's normal at S's (u, v)"),
    ColumnGroup(("true_pad_depth_m",), "m", "P of the cab (`meta.plane`)",
        "ground truth: the mean of that depth under the pad's cells (the fitted plane's at S)"),
    ColumnGroup(("true_contact_top_m",), "m", "0 (world z)",
        "ground truth: height of the highest face corner of a sponge cell whose touch sensor "
        "reads a force in the step's last physics step; NaN when none touches"),
    ColumnGroup(("true_link_force_n",), "N", "-",
        "ground truth: magnitude of the net contact force on the surface of the arm's links "
        "(every colliding arm body but the tool's, the `*_on_surface` contact sensors) in the "
        "step's last physics step: a link on the vehicle, which `true_f*` does not see"),
)  # fmt: skip

# Per joint, ``{i}`` its index in ``meta.joint_names``: all angles, then all torques.
JOINT_COLUMNS_EXPLAINED: tuple[ColumnGroup, ...] = (
    ColumnGroup(("q{i}_rad",), "rad", "joint i", "the measured joint angle the step acted on"),
    ColumnGroup(("tau{i}_nm",), "N m", "joint i",
        "the joint torque the stack commanded, within the joint's torque limit (a real arm's "
        "driver's clip when it clipped further)"),
)  # fmt: skip

BASE_COLUMNS: tuple[str, ...] = tuple(
    name for group in BASE_COLUMNS_EXPLAINED for name in group.names
)


# Columns of few distinct values: only these are dictionary-encoded. Parquet's default tries a
# dictionary on every column, and for the measured floats it only costs: a block took 1.9-2.9
# us a row to write, against 0.7-1.2 us now, and the file was larger (402 against 341 bytes a
# row; a patch's log, 2026-12-20). Nothing reads the columns' statistics; they are not written.
DISCRETE_COLUMNS: tuple[str, ...] = ("phase", "patch_index", "pass_index", "setpoint_n")
# Rows buffered before a block is completed (the ground truth) and written: 4 s of a run at
# 1 kHz. Each block costs a fixed part besides its rows; a sweep's log flushed 3.8-3.9 us a row
# in blocks of 2000, 3.2-3.4 in blocks of 4000 (2026-12-20).
ROWS_PER_GROUP = 4000
QUEUED_WORK = 8  # blocks and other work a background writer holds before the loop waits


def log_columns(n_joints: int) -> tuple[str, ...]:
    """All column names of a log for an arm with ``n_joints`` joints."""
    joints = tuple(
        pattern.format(i=i)
        for group in JOINT_COLUMNS_EXPLAINED
        for pattern in group.names
        for i in range(n_joints)
    )
    return BASE_COLUMNS + joints


class LogWriter:
    """Appends rows to a Parquet file in row groups, so a trial that stops early keeps its log.

    With ``background`` each full block is completed (``before_flush``) and written by a
    thread of the writer's own, in order, while the loop goes on (its kernels release the
    interpreter, so on two cores the two run at once); ``then`` runs other work in that order
    (a checkpoint's files, once the log part they name is written). ``close`` waits for all of
    it and raises what stopped the thread, if anything did.
    """

    def __init__(
        self,
        path: Path,
        columns: Sequence[str],
        meta: dict[str, Any],
        rows_per_group: int = ROWS_PER_GROUP,
        before_flush: Callable[[np.ndarray], None] | None = None,
        background: bool = False,
    ) -> None:
        """``before_flush`` may fill columns of a block in place (vectorised) before writing."""
        self.path = Path(path)
        self._before_flush = before_flush
        self.columns = tuple(columns)
        self.index = {name: i for i, name in enumerate(self.columns)}
        schema = pa.schema([(name, pa.float64()) for name in self.columns])
        self._schema = schema.with_metadata({"cabclean": json.dumps(meta)})
        self._writer: pq.ParquetWriter | None = _parquet_writer(self.path, self._schema)
        self._buffer = np.zeros((rows_per_group, len(self.columns)))
        self._filled = 0
        self._closed = False  # the loop's to read; the file itself may be the thread's
        self._in_order = _InOrder() if background else None

    def append(self, row: np.ndarray) -> None:
        """Copy one row (in ``columns`` order) into the buffer; flush when it is full."""
        self._buffer[self._filled] = row
        self._filled += 1
        if self._filled == len(self._buffer):
            self.flush()

    def last_row(self) -> np.ndarray | None:
        """The row appended last while its group is unflushed (a view), else None."""
        return self._buffer[self._filled - 1] if self._filled else None

    def free_rows(self) -> np.ndarray:
        """The buffer's rows not yet filled, to be filled in place and then ``commit``-ted."""
        return self._buffer[self._filled :]

    def commit(self, rows: int) -> None:
        """Count ``rows`` more rows of ``free_rows()`` as filled; flush when the buffer is full."""
        self._filled += rows
        if self._filled == len(self._buffer):
            self.flush()

    def then(self, work: Callable[[], object]) -> None:
        """Run ``work`` once the rows flushed so far are written (now, without ``background``)."""
        if self._in_order is None:
            work()
        else:
            self._in_order.put(work)

    def flush(self) -> None:
        if self._closed or self._filled == 0:
            return
        block = self._buffer[: self._filled]
        if self._in_order is not None:  # the block is the thread's: the rows go on in another
            self._buffer = np.empty_like(self._buffer)
        self._filled = 0
        self.then(lambda: self._write_block(block))

    def _write_block(self, block: np.ndarray) -> None:
        if self._before_flush is not None:
            self._before_flush(block)
        columns = np.ascontiguousarray(block.T)  # one contiguous array per column
        table = pa.Table.from_arrays([pa.array(column) for column in columns], schema=self._schema)
        assert self._writer is not None, "a block is written to an open file"
        self._writer.write_table(table)

    def close(self) -> None:
        """Write what is left and close the file (the thread's work all done first); a closed
        writer writes nothing more."""
        if self._closed:
            return
        self.flush()
        self._closed = True
        self.then(self._close_file)
        if self._in_order is not None:
            self._in_order.close()

    def _close_file(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def next_file(self, path: Path) -> None:
        """Write the rows so far and close the file; the next rows go to a new file at ``path``
        (a log kept in parts, ``join_logs``)."""
        self.flush()
        self.then(self._close_file)
        self.path = Path(path)
        self.then(lambda: self._open(Path(path)))

    def _open(self, path: Path) -> None:
        self._writer = _parquet_writer(path, self._schema)


class _InOrder:
    """A thread that runs the work it is given, in order. The first error stops it: the rest
    is taken and not done, and the next ``put`` or ``close`` raises that error, once. At most
    ``QUEUED_WORK`` wait; ``put`` then waits."""

    def __init__(self) -> None:
        self._queue: queue.Queue[Callable[[], object] | None] = queue.Queue(QUEUED_WORK)
        self._failed = False
        self._unraised: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="cabclean-log", daemon=True)
        self._thread.start()

    def put(self, work: Callable[[], object]) -> None:
        self._raise()
        self._queue.put(work)

    def close(self) -> None:
        """Wait for the work given; raise what stopped the thread, if not raised before."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._raise()

    def _raise(self) -> None:
        error, self._unraised = self._unraised, None
        if error is not None:
            raise RuntimeError(f"the log's writer stopped: {error}") from error

    def _run(self) -> None:
        while (work := self._queue.get()) is not None:
            if not self._failed:
                try:
                    work()
                except Exception as exc:
                    self._failed, self._unraised = True, exc


def _parquet_writer(path: Path, schema: pa.Schema) -> pq.ParquetWriter:
    """A log file's writer: the discrete columns dictionary-encoded, no statistics."""
    return pq.ParquetWriter(
        path, schema, use_dictionary=[c for c in DISCRETE_COLUMNS if c in schema.names],
        write_statistics=False,
    )  # fmt: skip


def join_logs(
    paths: Sequence[Path], path: Path, rows_per_group: int = ROWS_PER_GROUP,
    shifts_s: Sequence[float] | None = None,
) -> None:  # fmt: skip
    """Write the parts of one log (``LogWriter.next_file``), in order, as the single file
    ``LogWriter`` would have written: the same rows in row groups of ``rows_per_group``. One
    part and a row group's worth are held in memory at a time. ``shifts_s``: a time for each
    part, added to its ``t_s`` (stations run apart, each from time 0: ``parallel_job``)."""
    writer: pq.ParquetWriter | None = None
    pending: pa.Table | None = None
    for index, part in enumerate(paths):
        table = pq.read_table(part)
        if shifts_s is not None:
            t_s = table.column("t_s").to_numpy() + shifts_s[index]
            table = table.set_column(table.schema.get_field_index("t_s"), "t_s", pa.array(t_s))
        writer = writer or _parquet_writer(Path(path), table.schema)
        pending = table if pending is None else pa.concat_tables([pending, table])
        whole = len(pending) - len(pending) % rows_per_group
        for start in range(0, whole, rows_per_group):
            writer.write_table(pending.slice(start, rows_per_group))
        pending = pending.slice(whole)
    if writer is None:
        raise FileNotFoundError(f"no log part to join into {path}")
    if pending is not None and len(pending):
        writer.write_table(pending)
    writer.close()


@dataclass(frozen=True)
class TrialLog:
    """A finished (or interrupted) trial's time series and metadata."""

    columns: dict[str, np.ndarray]
    meta: dict[str, Any]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["t_s"])

    def phase_mask(self, phase: str) -> np.ndarray:
        return self.columns["phase"] == PHASES.index(phase)

    def stack(self, *names: str) -> np.ndarray:
        """Columns side by side, shape (rows, len(names))."""
        return np.column_stack([self.columns[name] for name in names])

    @property
    def n_joints(self) -> int:
        return sum(1 for name in self.columns if name.startswith("q") and name.endswith("_rad"))


def read_log(path: Path) -> TrialLog:
    """Read a log written by ``LogWriter``."""
    return _as_log(pq.read_table(Path(path)))


def read_run_log(run_dir: Path) -> TrialLog:
    """A run folder's log: its ``trial.parquet``, else its parts read as one
    (``run_files.log_paths``); FileNotFoundError when it has neither."""
    paths = log_paths(Path(run_dir))
    if not paths:
        raise FileNotFoundError(f"{run_dir}: no {LOG_FILE} and no log part in {PARTS_DIR}/")
    return _as_log(pa.concat_tables([pq.read_table(path) for path in paths]))


def _as_log(table: pa.Table) -> TrialLog:
    raw = (table.schema.metadata or {}).get(b"cabclean", b"{}")
    meta = json.loads(raw)
    columns = {name: table.column(name).to_numpy() for name in table.column_names}
    return TrialLog(columns=columns, meta=meta)


_REFERENCE_HEADER = """# The trial log

Every column of a run's `trial.parquet`, its unit, its frame and what it holds (from
`cabclean.log`). Regenerate this file with
`python -c 'from cabclean.log import log_reference as r; print(r(), end="")' > docs/log.md`.

Every value is a float64. A row is a control step: in the simulator every `sim.log_every`-th
step and the first of each phase, on a real arm every step. The Parquet schema's metadata
`cabclean` holds the JSON meta (`stack.log_meta`): the cab's plane and region, each patch's
plane, region and raster, the set point and limits, the joint names, `ground_truth`.

Frames are those of [docs/design.md, section 3](design.md#3-frames-signs-and-units): 0 the
world (z up); S the contact frame, the pad centre on the compressed face, with the tool's axes
(z out through the pad, into the surface); P a reference plane, coordinates u, v on it and
depth along its normal (`meta.plane` the cab's, `meta.patches[i].plane` a patch's). A wrench
is what the tool applies on the surface.

The `true_*` columns are ground truth, taken by the simulator from the world
([docs/design.md, section 6](design.md#6-ground-truth)): `true_f*` and `true_contact_top_m`
at each step, the others when a block of rows is written, from the logged pose of S. A real
robot's log has them NaN and `meta.ground_truth` false.

| column | unit | frame | what it is |
|---|---|---|---|
"""


def _reference_row(group: ColumnGroup, suffix: str = "") -> str:
    names = ", ".join(f"`{name}`" for name in group.names)
    return f"| {names}{suffix} | {group.unit} | {group.frame} | {group.meaning} |"


def log_reference() -> str:
    """``docs/log.md``: every column with its unit, frame and meaning, as Markdown."""
    rows = [_reference_row(group) for group in BASE_COLUMNS_EXPLAINED]
    rows += [_reference_row(group, " (i = 0 .. n - 1)") for group in JOINT_COLUMNS_EXPLAINED]
    return _REFERENCE_HEADER + "\n".join(rows) + "\n"
