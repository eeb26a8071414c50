"""Parameter sweeps: one trial per combination of a grid, on local processes or a Dask cluster.

A grid is a list of axes, each a configuration key and its values (``--grid task.force_n=10,20``).
Every combination is validated before any trial runs, then runs in its own folder under the sweep
folder, named from the combination (``task.speed_m_s=0.1__task.force_n=20``). The same function,
``run_point``, runs on a local process pool or on Dask workers (they must see the sweep folder and
the model files at the same paths: a shared file system). Re-running a sweep into the same folder
resumes it: a combination whose folder holds the ``metrics.json`` of a finished trial of the same
configuration is not run again. The summary is ``summary.csv`` (one row per combination),
``best.json`` (the best combination by a stated rule) and plots of force spread, coverage and
duration over the grid.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import multiprocessing
import re
import signal
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np
import yaml
from matplotlib import patheffects
from matplotlib.figure import Figure  # its own Agg canvas: no pyplot, no global state

from cabclean.cluster import dask_client
from cabclean.config import ConfigError, TrialConfig, load_config
from cabclean.metrics.score import read_metrics
from cabclean.metrics.verdict import DEFAULT_TOLERANCES, figure
from cabclean.run_files import CONFIG_FILE
from cabclean.runner import run_trial
from cabclean.stop_reasons import is_interrupted

if TYPE_CHECKING:
    from matplotlib.axes import Axes

SUMMARY_FILE = "summary.csv"
BEST_FILE = "best.json"
ERROR = "error"  # the status of a trial that raised instead of finishing
TRIAL_ERROR_PREFIX = "error:"  # the trial's abort reason when its loop raised

Row = dict[str, Any]  # one line of summary.csv


class GridAxis(NamedTuple):
    """One configuration key and the values the sweep gives it."""

    key: str
    values: tuple[Any, ...]


class SweepPoint(NamedTuple):
    """One combination of the grid: its folder name, its grid values and its full configuration."""

    name: str
    values: dict[str, Any]
    config: TrialConfig


class Column(NamedTuple):
    """A figure of ``metrics.json`` in the summary."""

    name: str  # header in summary.csv
    path: str  # dotted path in metrics.json
    percent: bool = False  # as a percentage of the force set point


COLUMNS = (
    Column("force.mean_n", "force.mean_n"),
    Column("force.mean_pct", "force.mean_n", percent=True),
    Column("force.std_n", "force.std_n"),
    Column("force.std_pct", "force.std_n", percent=True),
    Column("force.rms_error_n", "force.rms_error_n"),
    Column("force.max_n", "force.max_n"),
    Column("trajectory.mean_projected_error_m", "trajectory.mean_projected_error_m"),
    # the tilt from the true normal under the pad centre, then from the plane fitted under the pad
    Column("alignment.mean_tilt_deg", "alignment.mean_tilt_deg"),
    Column("alignment.max_tilt_deg", "alignment.max_tilt_deg"),
    Column("alignment.mean_pad_tilt_deg", "alignment.mean_pad_tilt_deg"),
    Column("alignment.max_pad_tilt_deg", "alignment.max_pad_tilt_deg"),
    Column("coverage.covered_fraction", "coverage.covered_fraction"),
    Column("cleanliness.removed_fraction", "cleanliness.removed_fraction"),
    Column("coverage.widest_gap_m", "coverage.widest_gap_m"),
    Column("timing.sim_time_s", "timing.sim_time_s"),
    Column("timing.wall_time_s", "timing.wall_time_s"),
    # the job's: one patch for task.scope patch, every patch of the front for front
    Column("job.patches", "job.patches"),
    Column("job.patches_completed", "job.patches_completed"),
    Column("job.stations", "job.stations"),
    Column("job.time.sweep_s", "job.time.sweep_s"),
    Column("job.time.turn_s", "job.time.turn_s"),
    Column("job.time.transition_s", "job.time.transition_s"),
    Column("job.time.move_s", "job.time.move_s"),
    Column("job.time.rail_s", "job.time.rail_s"),
    Column("job.area_rate_m2_per_min", "job.area_rate_m2_per_min"),
)
WALL_TIME_COLUMNS = ("timing.wall_time_s",)  # the only figures that differ between identical runs


class BestRule(NamedTuple):
    """How the best combination is chosen among the completed trials."""

    text: str  # as given on the command line
    description: str  # stated next to the result
    column: str  # the figure to minimise or maximise
    maximize: bool
    within_spec: bool  # only trials whose force spread and coverage meet the tolerances


DEFAULT_RULE = "shortest-in-spec"


def parse_grid(text: str) -> GridAxis:
    """Read ``key.path=v1,v2,...``; the values are read as one YAML flow sequence.

    ``task.force_n=10,20`` gives two numbers, ``robot.base_pos_m=[0,0,1],[0,0,1.1]`` two lists.
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--grid '{text}': expected key.path=value1,value2,...")
    try:
        values = yaml.safe_load(f"[{raw}]")
    except yaml.YAMLError as exc:
        raise ConfigError(f"--grid {key}: the values are not a comma-separated list") from exc
    if not values:
        raise ConfigError(f"--grid {key}: no values")
    return GridAxis(key, tuple(values))


def _label(value: Any) -> str:
    """A grid value as it appears in a folder name."""
    text = value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))
    return re.sub(r"[^A-Za-z0-9._,+=-]", "_", text)


def _override(key: str, value: Any) -> str:
    """A grid value as a ``--set`` override (JSON is YAML)."""
    return f"{key}={json.dumps(value, default=str)}"


def with_sweep_defaults(config: TrialConfig) -> TrialConfig:
    """Sweeps skip the HTML report unless the configuration asks for one explicitly."""
    if "report" in config.output.model_fields_set:
        return config
    output = config.output.model_copy(update={"report": False})
    return config.model_copy(update={"output": output})


def plan_sweep(
    axes: Sequence[GridAxis], configure: Callable[[list[str]], TrialConfig]
) -> list[SweepPoint]:
    """Every combination of the grid, in order (the last axis varies fastest), validated up front.

    ``configure`` turns a combination's overrides into its configuration and raises ConfigError
    for a bad value, so a bad grid fails before any trial runs.
    """
    if not axes:
        raise ConfigError("--grid: the grid is empty; give at least one --grid key=value1,value2")
    keys = [axis.key for axis in axes]
    repeated = sorted({key for key in keys if keys.count(key) > 1})
    if repeated:
        raise ConfigError(f"--grid {repeated[0]}: given more than once")
    points = []
    for combination in itertools.product(*(axis.values for axis in axes)):
        values = dict(zip(keys, combination, strict=True))
        config = configure([_override(key, value) for key, value in values.items()])
        name = "__".join(f"{key}={_label(value)}" for key, value in values.items())
        points.append(SweepPoint(name, values, with_sweep_defaults(config)))
    names = [point.name for point in points]
    if len(set(names)) < len(names):
        clash = next(name for name in names if names.count(name) > 1)
        raise ConfigError(f"--grid: two combinations share the folder name {clash}")
    return points


def _figure(metrics: Mapping[str, Any], column: Column) -> float | None:
    value = figure(metrics, column.path)
    if not column.percent or value is None:
        return value
    setpoint_n = figure(metrics, "force.setpoint_n")
    return 100.0 * value / setpoint_n if setpoint_n else None


def summary_row(point: SweepPoint, metrics: Mapping[str, Any]) -> Row:
    """The summary of one finished trial: grid values, outcome and the main figures."""
    row: Row = {"folder": point.name, **point.values}
    row["status"] = metrics.get("status")
    row["abort_reason"] = metrics.get("abort_reason")
    row.update({column.name: _figure(metrics, column) for column in COLUMNS})
    return row


def error_row(point: SweepPoint, error: Exception) -> Row:
    """The summary of a trial that raised: status ``error`` and the exception as the reason."""
    message = " ".join(str(error).split()) or "no message"
    row: Row = {"folder": point.name, **point.values, "status": ERROR}
    row["abort_reason"] = f"{type(error).__name__}: {message}"
    row.update(dict.fromkeys((column.name for column in COLUMNS), None))
    return row


def run_point(point: SweepPoint, sweep_dir: Path) -> Row:
    """Run one combination in its folder; never raises for a failing trial (status ``error``)."""
    try:
        result = run_trial(point.config, sweep_dir / point.name, progress=False)
    except Exception as exc:  # one broken combination must not stop the sweep
        return error_row(point, exc)
    return summary_row(point, result.metrics)


def finished_metrics(point: SweepPoint, sweep_dir: Path) -> dict[str, Any] | None:
    """The metrics of this combination's trial if it already ran to its end, else None.

    A trial that was interrupted or raised runs again; a folder holding a trial of another
    configuration is refused, so a resumed sweep never mixes two configurations.
    """
    folder = sweep_dir / point.name
    try:
        metrics = read_metrics(folder)
    except (OSError, ValueError):  # absent, or cut short while being written
        return None
    reason = metrics.get("abort_reason") or ""
    if is_interrupted(reason) or reason.startswith(TRIAL_ERROR_PREFIX):
        return None
    try:
        saved = load_config(folder / CONFIG_FILE)
    except ConfigError:
        saved = None
    if saved != point.config:
        raise ConfigError(
            f"{folder}: holds a trial of another configuration; sweep into a new --out folder"
        )
    return metrics


def split_finished(
    points: Sequence[SweepPoint], sweep_dir: Path
) -> tuple[dict[str, Row], list[SweepPoint]]:
    """The rows of combinations already run (by folder name) and the combinations still to run."""
    done: dict[str, Row] = {}
    todo: list[SweepPoint] = []
    for point in points:
        metrics = finished_metrics(point, sweep_dir)
        if metrics is None:
            todo.append(point)
        else:
            done[point.name] = summary_row(point, metrics)
    return done, todo


class _Result(Protocol):
    def result(self) -> Row: ...


def _collect(point: SweepPoint, future: _Result) -> Row:
    """A future's row; a worker that died (or a lost task) is recorded as status ``error``."""
    try:
        return future.result()
    except Exception as exc:
        return error_row(point, exc)


def _run_local(points: Sequence[SweepPoint], sweep_dir: Path, workers: int) -> Iterator[Row]:
    # spawn: MuJoCo and the driver's progress thread do not survive a fork reliably
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    try:
        futures: dict[Future[Row], SweepPoint] = {
            pool.submit(run_point, point, sweep_dir): point for point in points
        }
        for future in as_completed(futures):
            yield _collect(futures[future], future)
    except BaseException:
        # Ctrl-C or SIGTERM in the sweep: no new trial starts, and each running one gets
        # SIGTERM, answers it with its retract and writes its log and metrics (reason
        # "interrupted", so a rerun runs it again).
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in multiprocessing.active_children():
            worker.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def unfinished(points: Sequence[SweepPoint], sweep_dir: Path) -> list[str]:
    """The folder names of the combinations that have not run to their end."""
    return [point.name for point in split_finished(points, sweep_dir)[1]]


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt, as Ctrl-C does, while the block runs (main thread)."""

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_dask(points: Sequence[SweepPoint], sweep_dir: Path, scheduler: str) -> Iterator[Row]:
    client = dask_client(scheduler)
    from dask.distributed import as_completed as dask_completed

    with client:
        futures = client.map(run_point, points, sweep_dir=sweep_dir, pure=False)
        by_key = {future.key: point for future, point in zip(futures, points, strict=True)}
        try:
            for future in dask_completed(futures):
                yield _collect(by_key[future.key], future)
        finally:
            client.cancel(futures)


def run_points(
    points: Sequence[SweepPoint], sweep_dir: Path, workers: int = 2, scheduler: str | None = None
) -> Iterator[Row]:
    """Run the combinations, yielding each row as its trial ends (in no particular order).

    Locally on ``workers`` processes, or on the Dask cluster at ``scheduler`` (tcp://host:port).
    """
    if not points:
        return iter(())
    sweep_dir = Path(sweep_dir).resolve()
    sweep_dir.mkdir(parents=True, exist_ok=True)
    if scheduler is None:
        return _run_local(points, sweep_dir, workers)
    return _run_dask(points, sweep_dir, scheduler)


def run_sweep(
    points: Sequence[SweepPoint],
    sweep_dir: Path,
    workers: int = 2,
    scheduler: str | None = None,
    on_row: Callable[[Row], None] | None = None,
) -> list[Row]:
    """Resume or run a sweep: every combination's row, in grid order.

    Combinations already finished in ``sweep_dir`` are read back, the rest run. ``on_row`` is
    called with each row as it becomes known: first the finished ones, then each trial as it ends.
    """
    done, todo = split_finished(points, sweep_dir)
    report = on_row or (lambda row: None)
    for row in done.values():
        report(row)
    for row in run_points(todo, sweep_dir, workers, scheduler):
        done[row["folder"]] = row
        report(row)
    return [done[point.name] for point in points]


def parse_best_rule(text: str) -> BestRule:
    """``shortest-in-spec`` (the default), ``min:COLUMN`` or ``max:COLUMN``."""
    if text == DEFAULT_RULE:
        tol = DEFAULT_TOLERANCES
        return BestRule(
            text,
            f"shortest duration (sim time) among completed trials with force std <= "
            f"{100 * tol.force_std_fraction:g} % of the set point and coverage >= "
            f"{100 * tol.covered_fraction:g} %",
            "timing.sim_time_s",
            maximize=False,
            within_spec=True,
        )
    sense, sep, column = text.partition(":")
    names = [c.name for c in COLUMNS]
    if not sep or sense not in ("min", "max") or column not in names:
        raise ConfigError(
            f"--best {text}: expected {DEFAULT_RULE}, min:COLUMN or max:COLUMN "
            f"with COLUMN one of {', '.join(names)}"
        )
    word = "largest" if sense == "max" else "smallest"
    return BestRule(text, f"{word} {column} among completed trials", column, sense == "max", False)


def in_spec(row: Row) -> bool:
    """Force spread within the tolerance of the set point and coverage at least the tolerance."""
    std_pct = row["force.std_pct"]
    covered = row["coverage.covered_fraction"]
    tol = DEFAULT_TOLERANCES
    return (
        std_pct is not None
        and covered is not None
        and std_pct <= 100.0 * tol.force_std_fraction
        and covered >= tol.covered_fraction
    )


def choose_best(rows: Iterable[Row], rule: BestRule) -> Row | None:
    """The best row by ``rule`` (the first in grid order on a tie); None when no row qualifies."""
    candidates = [
        row
        for row in rows
        if row["status"] == "completed"
        and row[rule.column] is not None
        and (in_spec(row) or not rule.within_spec)
    ]
    if not candidates:
        return None
    pick = max if rule.maximize else min
    return pick(candidates, key=lambda row: row[rule.column])


def write_summary_csv(rows: Sequence[Row], path: Path) -> Path:
    """One line per combination; empty cells for missing figures (and an error's figures)."""
    fieldnames = list(dict.fromkeys(key for row in rows for key in row))
    with Path(path).open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=fieldnames, restval="")
        writer.writeheader()
        writer.writerows(rows)
    return Path(path)


def write_best(best: Row | None, rule: BestRule, path: Path) -> Path:
    """``best.json``: the rule in words and the chosen row (null when none qualifies)."""
    record = {"rule": rule.text, "description": rule.description, "best": best}
    Path(path).write_text(json.dumps(record, indent=2, default=str) + "\n")
    return Path(path)


OUTLINE = [patheffects.withStroke(linewidth=2, foreground="black")]  # cell labels on any colour
PLOTS = (
    ("force.std_pct", "force spread (% of set point)", "force_std.png"),
    ("coverage.covered_fraction", "coverage (fraction of the region)", "coverage.png"),
    ("timing.sim_time_s", "duration (s, simulated)", "duration.png"),
)


def _grid_values(rows: Sequence[Row], axes: Sequence[GridAxis], column: str) -> np.ndarray:
    """The column as an array over the grid, axis by axis (NaN where missing)."""
    values = [math.nan if row[column] is None else float(row[column]) for row in rows]
    return np.array(values).reshape([len(axis.values) for axis in axes])


def plot_summary(rows: Sequence[Row], axes: Sequence[GridAxis], sweep_dir: Path) -> list[Path]:
    """Heat maps over a 2-D grid (line plots over a 1-D grid) of force spread, coverage, duration.

    ``rows`` are in grid order, as ``run_sweep`` returns them. A grid of more than two axes is
    not plotted. Returns the PNG files written.
    """
    if len(axes) not in (1, 2):
        return []
    paths = []
    for column, title, file_name in PLOTS:
        fig = Figure(figsize=(6.0, 4.5), layout="constrained")
        ax = fig.add_subplot()
        values = _grid_values(rows, axes, column)
        x_axis = axes[0]
        ax.set_xticks(range(len(x_axis.values)), [_label(v) for v in x_axis.values])
        ax.set_xlabel(x_axis.key)
        if len(axes) == 1:
            ax.plot(range(len(values)), values, marker="o")
            ax.set_ylabel(title)
        else:
            _heat_map(ax, values, axes[1], fig, title)
        ax.set_title(title)
        path = Path(sweep_dir) / file_name
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


def _heat_map(ax: Axes, values: np.ndarray, y_axis: GridAxis, fig: Figure, title: str) -> None:
    """``values[i, j]``: x index i (first axis), y index j (second axis); cells annotated."""
    image = ax.imshow(values.T, origin="lower", aspect="auto", cmap="viridis")
    fig.colorbar(image, ax=ax, label=title)
    ax.set_yticks(range(len(y_axis.values)), [_label(v) for v in y_axis.values])
    ax.set_ylabel(y_axis.key)
    for (i, j), value in np.ndenumerate(values):
        text = "n/a" if math.isnan(value) else f"{value:.3g}"
        ax.text(
            i, j, text, ha="center", va="center", color="white", fontsize=8, path_effects=OUTLINE
        )


class SweepSummary(NamedTuple):
    """What a finished sweep leaves in its folder."""

    best: Row | None
    summary_csv: Path
    best_json: Path
    plots: list[Path]


def write_summary(
    rows: Sequence[Row], axes: Sequence[GridAxis], sweep_dir: Path, rule: BestRule
) -> SweepSummary:
    """Write ``summary.csv``, ``best.json`` and the plots into the sweep folder."""
    sweep_dir = Path(sweep_dir)
    best = choose_best(rows, rule)
    return SweepSummary(
        best,
        write_summary_csv(rows, sweep_dir / SUMMARY_FILE),
        write_best(best, rule, sweep_dir / BEST_FILE),
        plot_summary(rows, axes, sweep_dir),
    )
