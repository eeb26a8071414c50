"""Tuning: an Optuna study over configuration keys, its trials run by the sweep engine.

A study searches ranges of configuration keys (``--param control.force_kp=0.03:0.3:log``) for
the best values of named criteria of ``metrics.json`` (``--objective min:force.std_n``) subject
to bounds on others (``--constraint "coverage.covered_fraction>=0.995"``; ``verdict.failed<=0``:
every criterion ``cabclean run`` judges met). A ``--spec`` file holds such lists. Everything is
validated before any trial runs.

The driver asks Optuna for a batch of trials (one per worker), turns each into a ``SweepPoint``
run in ``DIR/trials/NNNN`` by ``sweep.run_points`` (local processes or a Dask cluster), and tells
each result as its trial ends. Constraints are set with ``Trial.set_constraint`` (a violation
> 0 is infeasible), which the TPE sampler and ``Study.best_trial`` honour. A trial that did not
complete (a safety stop, a trial that raised) is infeasible: it is told PRUNED, with the
constraint ``completed`` violated, so the sampler learns to avoid its region and the study goes
on. The study lives in an Optuna storage (SQLite ``DIR/study.db`` by default): every told trial
is kept, and a resumed study first re-runs, under new numbers, the trials that were still
running when it stopped (Ctrl-C, a crash). One driver per study.

The outputs: ``best.yaml`` (for ``cabclean run``: the keys of the best configuration that differ
from the defaults, the base configuration's and the tuned ones, under comments that name the
trial and the base), ``trials.csv``, ``tune.html`` (the history, each objective against each
parameter, the importances of two or more parameters, the first objective's Pareto front against
each other objective or the objective against a constraint, a link to the best trial's report)
and ``best`` (a link to the best trial's folder, its report rebuilt).
"""

from __future__ import annotations

import csv
import html
import json
import math
import re
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import optuna
import yaml
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from optuna.study import StudyDirection
from optuna.trial import FrozenTrial, Trial, TrialState

from cabclean.config import ConfigError, TrialConfig, config_changes, did_you_mean
from cabclean.metrics.score import read_metrics
from cabclean.metrics.verdict import CRITERION_LABELS, figure, verdict
from cabclean.readable import readable
from cabclean.report.html import REPORT_FILE, Section, render_page
from cabclean.report.plots import png_bytes
from cabclean.stop_reasons import is_interrupted
from cabclean.sweep import COLUMNS, Row, SweepPoint, run_points, with_sweep_defaults

STUDY_NAME = "cabclean-tune"
STUDY_DB = "study.db"
TRIALS_DIR = "trials"
TRIALS_CSV = "trials.csv"
BEST_YAML = "best.yaml"
BEST_LINK = "best"
TUNE_HTML = "tune.html"
COMPLETED = "completed"  # the constraint every trial must meet: the trial ran to its end
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
VERDICT_FAILED = "verdict.failed"  # how many criteria of the trial's verdict (Sec. 4) it misses
METRICS_FIGURES = frozenset(CRITERION_LABELS) | {"job.time.total_s"}  # read from metrics.json
CRITERIA = frozenset({column.name for column in COLUMNS} | METRICS_FIGURES | {VERDICT_FAILED})
SPEC_KEYS = ("param", "objective", "constraint")  # the lists of a --spec file

Configure = Callable[[list[str]], TrialConfig]  # overrides -> validated configuration


class Param(NamedTuple):
    """A configuration key and the range the study searches."""

    key: str
    low: float
    high: float
    log: bool
    integer: bool


class Objective(NamedTuple):
    """A criterion (or a configuration key) to minimise or maximise."""

    path: str
    maximize: bool


class Constraint(NamedTuple):
    """A bound on a criterion: ``path <= bound`` or ``path >= bound``."""

    text: str
    path: str
    at_least: bool
    bound: float

    def violation(self, value: float | None) -> float:
        """How far the value is on the wrong side of the bound (<= 0 feasible; 1 if missing)."""
        if value is None:
            return 1.0
        return self.bound - value if self.at_least else value - self.bound


class TuneSpec(NamedTuple):
    """What a study searches and judges."""

    params: tuple[Param, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]


def _is_config_key(config: TrialConfig, key: str) -> bool:
    return figure_or_none(config.model_dump(mode="json"), key) is not None


def figure_or_none(tree: Mapping[str, Any], path: str) -> float | None:
    """A number at a dotted path of a tree; None when absent or not a number."""
    try:
        return figure(tree, path)
    except (TypeError, ValueError):
        return None


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{what}: '{text}' is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{what}: '{text}' is not a finite number")
    return value


def parse_param(text: str, base: TrialConfig, configure: Configure) -> Param:
    """``key.path=LOW:HIGH`` or ``key.path=LOW:HIGH:log``; both bounds must validate."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    parts = raw.split(":")
    if not sep or not key or len(parts) not in (2, 3) or parts[2:] not in ([], ["log"]):
        raise ConfigError(f"--param '{text}': expected key.path=LOW:HIGH or key.path=LOW:HIGH:log")
    low, high = (_number(part, f"--param {key}") for part in parts[:2])
    log = parts[2:] == ["log"]
    if low >= high:
        raise ConfigError(f"--param {key}: LOW {low:g} must be below HIGH {high:g}")
    if log and low <= 0:
        raise ConfigError(f"--param {key}: a log range needs LOW > 0 (got {low:g})")
    current = _value_at(base.model_dump(mode="json"), key)
    if isinstance(current, bool) or not isinstance(current, int | float):
        raise ConfigError(f"--param {key}: not a numeric configuration key")
    integer = isinstance(current, int) and low.is_integer() and high.is_integer()
    for bound in (low, high):
        configure([f"{key}={int(bound) if integer else bound!r}"])
    return Param(key, low, high, log, integer)


def _value_at(tree: Mapping[str, Any], path: str) -> Any:
    node: Any = tree
    for key in path.split("."):
        if not isinstance(node, Mapping) or key not in node:
            raise ConfigError(f"--param {path}: unknown key{did_you_mean(path)}")
        node = node[key]
    return node


def _criterion(path: str, config: TrialConfig, option: str) -> str:
    if path in CRITERIA or _is_config_key(config, path):
        return path
    raise ConfigError(
        f"{option} {path}: unknown criterion (a figure of metrics.json such as force.std_n, "
        f"a column of the sweep summary such as force.std_pct, {VERDICT_FAILED} (the criteria "
        "not met) or a numeric configuration key)" + did_you_mean(path, sorted(CRITERIA))
    )


def parse_objective(text: str, config: TrialConfig) -> Objective:
    """``min:PATH`` or ``max:PATH``."""
    sense, sep, path = text.partition(":")
    if not sep or sense not in ("min", "max"):
        raise ConfigError(f"--objective '{text}': expected min:CRITERION or max:CRITERION")
    return Objective(_criterion(path.strip(), config, "--objective"), sense == "max")


CONSTRAINT = re.compile(r"^\s*([\w.]+)\s*(<=|>=)\s*(\S+)\s*$")


def parse_constraint(text: str, config: TrialConfig) -> Constraint:
    """``PATH<=BOUND`` or ``PATH>=BOUND``."""
    match = CONSTRAINT.match(text)
    if match is None:
        raise ConfigError(f"--constraint '{text}': expected CRITERION<=BOUND or CRITERION>=BOUND")
    path, sense, raw = match.groups()
    bound = _number(raw, f"--constraint {path}")
    return Constraint(text.strip(), _criterion(path, config, "--constraint"), sense == ">=", bound)


def read_spec_file(path: Path) -> dict[str, list[str]]:
    """A ``--spec`` file: YAML lists ``param``, ``objective`` and ``constraint`` of strings as
    the options of those names take them (any may be left out)."""
    try:
        tree = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"--spec {path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError:
        raise ConfigError(f"--spec {path}: not valid YAML") from None
    if not isinstance(tree, Mapping):
        raise ConfigError(f"--spec {path}: expected a mapping of {', '.join(SPEC_KEYS)}")
    for key, value in tree.items():
        if key not in SPEC_KEYS:
            raise ConfigError(
                f"--spec {path}: unknown key '{key}' (expected {', '.join(SPEC_KEYS)})"
                + did_you_mean(str(key), SPEC_KEYS)
            )
        if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
            raise ConfigError(f"--spec {path}: {key} must be a list of strings")
    return {key: list(tree.get(key) or []) for key in SPEC_KEYS}


def parse_spec(
    params: Sequence[str],
    objectives: Sequence[str],
    constraints: Sequence[str],
    configure: Configure,
) -> TuneSpec:
    """Validate the command line's ranges, objectives and constraints against the configuration."""
    if not params:
        raise ConfigError("--param: nothing to tune; give at least one --param key=LOW:HIGH")
    if not objectives:
        raise ConfigError("--objective: give at least one, e.g. --objective min:force.std_n")
    base = configure([])
    spec = TuneSpec(
        tuple(parse_param(text, base, configure) for text in params),
        tuple(parse_objective(text, base) for text in objectives),
        tuple(parse_constraint(text, base) for text in constraints),
    )
    keys = [param.key for param in spec.params]
    repeated = sorted({key for key in keys if keys.count(key) > 1})
    if repeated:
        raise ConfigError(f"--param {repeated[0]}: given more than once")
    return spec


def _spec_record(spec: TuneSpec, base: TrialConfig) -> dict[str, Any]:
    """What a resumed study must share with the one it continues."""
    record = {
        "spec": [list(map(list, part)) for part in spec],
        "config": base.model_dump(mode="json"),
    }
    return json.loads(json.dumps(record, default=str))  # as the storage gives it back


def _sampler(seed: int | None, offset: int) -> optuna.samplers.TPESampler:
    """TPE with a constant liar (trials of a batch avoid each other); seeded per session."""
    return optuna.samplers.TPESampler(
        seed=None if seed is None else seed + offset, constant_liar=True
    )


def open_study(
    spec: TuneSpec, base: TrialConfig, storage: str, resume: bool, seed: int | None
) -> optuna.Study:
    """Create the study in ``storage``, or with ``resume`` load it (the same spec and config).

    Trials left running by a stopped driver are failed and queued again with their values.
    """
    import sqlalchemy.exc

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = _sampler(seed, 0)
    directions = [
        StudyDirection.MAXIMIZE if o.maximize else StudyDirection.MINIMIZE for o in spec.objectives
    ]
    record = _spec_record(spec, base)
    try:
        if not resume:
            study = optuna.create_study(
                storage=storage, sampler=sampler, study_name=STUDY_NAME, directions=directions
            )
            for name, value in record.items():
                study.set_user_attr(name, value)
            return study
        study = optuna.load_study(study_name=STUDY_NAME, storage=storage)
    except optuna.exceptions.DuplicatedStudyError:
        raise ConfigError(
            f"--storage {storage}: already holds a study; give --resume to continue it"
        ) from None
    except KeyError:
        raise ConfigError(f"--resume: no study in {storage} to resume") from None
    except (ValueError, ImportError, sqlalchemy.exc.SQLAlchemyError) as exc:
        raise ConfigError(f"--storage {storage}: cannot open ({exc})") from exc
    if {name: study.user_attrs.get(name) for name in record} != record:
        raise ConfigError(
            f"--resume: the study in {storage} was started with another configuration or other "
            "--param, --objective, --constraint; tune into a new --out"
        )
    study.sampler = _sampler(seed, len(study.trials))  # not the first session's proposals again
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(trial.number, state=TrialState.FAIL)
        study.enqueue_trial(trial.params)
    return study


def trial_name(number: int) -> str:
    """The folder of a trial under ``DIR/trials``."""
    return f"{number:04d}"


def _suggest(trial: Trial, param: Param) -> float | int:
    if param.integer:
        return trial.suggest_int(param.key, int(param.low), int(param.high), log=param.log)
    return trial.suggest_float(param.key, param.low, param.high, log=param.log)


def ask_point(
    study: optuna.Study, spec: TuneSpec, configure: Configure
) -> tuple[Trial, SweepPoint]:
    """A new trial and its sweep point (the sweep's defaults: no HTML report)."""
    trial = study.ask()
    values = {param.key: _suggest(trial, param) for param in spec.params}
    config = configure([f"{key}={value!r}" for key, value in values.items()])
    return trial, SweepPoint(trial_name(trial.number), values, with_sweep_defaults(config))


def criteria_failed(metrics: Mapping[str, Any]) -> int:
    """How many judged criteria of the verdict (the default tolerances, as ``cabclean run``
    judges a trial) a trial's metrics miss."""
    return sum(criterion.passed is False for criterion in verdict(metrics))


def criterion_value(path: str, row: Row, point: SweepPoint, trials_dir: Path) -> float | None:
    """A criterion of a finished trial: its summary row, its configuration, its metrics or
    their verdict."""
    if path in row:
        value = row[path]
        return None if value is None else float(value)
    if path not in METRICS_FIGURES and path != VERDICT_FAILED:
        return figure_or_none(point.config.model_dump(mode="json"), path)
    try:
        metrics = read_metrics(trials_dir / point.name)
        return float(criteria_failed(metrics)) if path == VERDICT_FAILED else figure(metrics, path)
    except (OSError, ValueError):
        return None


def tell(
    study: optuna.Study, trial: Trial, point: SweepPoint, row: Row, spec: TuneSpec, trials_dir: Path
) -> bool:
    """Tell Optuna one trial's outcome; False (and the trial left running) if it was interrupted."""
    if is_interrupted(row["abort_reason"]):
        return False
    found = [criterion_value(o.path, row, point, trials_dir) for o in spec.objectives]
    values = [value for value in found if value is not None]
    completed = row["status"] == COMPLETED and len(values) == len(found)
    trial.set_constraint(COMPLETED, 0.0 if completed else 1.0)
    for constraint in spec.constraints:
        value = criterion_value(constraint.path, row, point, trials_dir)
        trial.set_constraint(constraint.text, constraint.violation(value))
    trial.set_user_attr("row", json.loads(json.dumps(row, default=str)))
    if completed:
        study.tell(trial, values)
    else:
        study.tell(trial, state=TrialState.PRUNED)
    return True


def finished_trials(study: optuna.Study) -> list[FrozenTrial]:
    """The trials told complete or infeasible (pruned), in order."""
    return study.get_trials(deepcopy=False, states=FINISHED)


def optimise(
    study: optuna.Study,
    spec: TuneSpec,
    configure: Configure,
    out_dir: Path,
    n_trials: int,
    workers: int = 2,
    scheduler: str | None = None,
    on_trial: Callable[[FrozenTrial], None] | None = None,
) -> None:
    """Run batches of ``workers`` trials until the study holds ``n_trials`` finished trials."""
    trials_dir = (Path(out_dir) / TRIALS_DIR).resolve()
    report = on_trial or (lambda trial: None)
    while (missing := n_trials - len(finished_trials(study))) > 0:
        batch = dict(ask_point(study, spec, configure) for _ in range(min(workers, missing)))
        by_name = {point.name: (trial, point) for trial, point in batch.items()}
        for row in run_points(list(batch.values()), trials_dir, workers, scheduler):
            trial, point = by_name[row["folder"]]
            if tell(study, trial, point, row, spec, trials_dir):
                report(study.trials[trial.number])


def is_feasible(trial: FrozenTrial) -> bool:
    """Completed and within every constraint."""
    return trial.state == TrialState.COMPLETE and all(v <= 0 for v in trial.constraints.values())


def best_trial(study: optuna.Study, spec: TuneSpec) -> FrozenTrial | None:
    """The best feasible trial; with several objectives, the Pareto trial best in the first."""
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    feasible = [trial for trial in trials if is_feasible(trial)]
    if feasible and len(spec.objectives) > 1:
        front = {trial.number for trial in study.best_trials}
        feasible = [trial for trial in feasible if trial.number in front]
    if not feasible:
        return None
    pick = max if spec.objectives[0].maximize else min
    return pick(feasible, key=lambda trial: trial.values[0])


def trials_table(study: optuna.Study, spec: TuneSpec) -> list[Row]:
    """One row per trial: number, state, feasibility, values, then its sweep row's figures."""
    rows = []
    for trial in study.get_trials(deepcopy=False):
        values = trial.values or [None] * len(spec.objectives)
        row: Row = {"number": trial.number, "state": trial.state.name}
        row["feasible"] = is_feasible(trial)
        row.update({f"{o.path} ({'max' if o.maximize else 'min'})": v
                    for o, v in zip(spec.objectives, values, strict=True)})  # fmt: skip
        row.update({f"violation {text}": value for text, value in trial.constraints.items()})
        row.update({key: trial.params.get(key) for key in (p.key for p in spec.params)})
        sweep_row = trial.user_attrs.get("row", {})
        row.update({k: v for k, v in sweep_row.items() if k not in row})
        rows.append(row)
    return rows


def write_trials_csv(rows: Sequence[Row], path: Path) -> Path:
    """``trials.csv``; the header is the union of the rows' keys, in first-seen order."""
    header = list(dict.fromkeys(key for row in rows for key in row))
    with Path(path).open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=header)
        writer.writeheader()
        writer.writerows(rows)
    return Path(path)


def best_config(trial: FrozenTrial, configure: Configure) -> TrialConfig:
    """The base configuration with the trial's values (no sweep defaults)."""
    return configure([f"{key}={value!r}" for key, value in trial.params.items()])


def best_yaml_text(trial: FrozenTrial, spec: TuneSpec, configure: Configure, base: str) -> str:
    """``best.yaml``: the keys of the best configuration that differ from the defaults (the
    base configuration's and the tuned ones), under comments naming the trial and the base."""
    objectives = ", ".join(
        f"{'max' if o.maximize else 'min'} {o.path} = {readable(o.path, value)}"
        for o, value in zip(spec.objectives, trial.values, strict=True)
    )
    changes = config_changes(best_config(trial, configure), keep=trial.params)
    header = (
        f"# cabclean tune: the best trial, {trial.number} ({TRIALS_DIR}/"
        f"{trial_name(trial.number)}): {objectives}\n# base: {base}\n"
        "# the keys that differ from the defaults (the base's and the tuned ones); run it with\n"
        "# cabclean run best.yaml\n"
    )
    return header + yaml.safe_dump(changes, sort_keys=False)


# --- plots and page -----------------------------------------------------------------------------
def _complete(trials: Sequence[FrozenTrial]) -> list[FrozenTrial]:
    return [trial for trial in trials if trial.state == TrialState.COMPLETE]


def _scatter(ax: Any, pairs: Sequence[tuple[FrozenTrial, float]], index: int) -> None:
    """Objective ``index`` of each trial against its x: a feasible trial as a dot, one that
    misses a constraint as a cross."""
    for feasible, style in ((True, "o"), (False, "x")):
        points = [(x, trial.values[index]) for trial, x in pairs if is_feasible(trial) is feasible]
        if points:
            label = "feasible" if feasible else "infeasible"
            ax.plot(*zip(*points, strict=True), style, label=label)


def history_figure(trials: Sequence[FrozenTrial], spec: TuneSpec) -> Figure:
    """Each objective over the trials, feasible or not, with the best feasible value so far."""
    fig = Figure(figsize=(6.5, 2.6 * len(spec.objectives)), layout="constrained")
    axes = fig.subplots(len(spec.objectives), squeeze=False)[:, 0]
    for index, (objective, ax) in enumerate(zip(spec.objectives, axes, strict=True)):
        _scatter(ax, [(trial, trial.number) for trial in _complete(trials)], index)
        _best_so_far(ax, trials, index, objective)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("trial")
        ax.set_ylabel(objective.path)
        _legend(ax)
    return fig


def parameter_figure(trials: Sequence[FrozenTrial], spec: TuneSpec) -> Figure:
    """Each objective against each tuned parameter: one scatter per pair, a row per objective."""
    rows, columns = len(spec.objectives), len(spec.params)
    fig = Figure(figsize=(max(6.5, 3.2 * columns), 2.8 * rows), layout="constrained")
    axes = fig.subplots(rows, columns, squeeze=False)
    for index, objective in enumerate(spec.objectives):
        for param, ax in zip(spec.params, axes[index], strict=True):
            _scatter(ax, [(trial, trial.params[param.key]) for trial in _complete(trials)], index)
            if param.log:
                ax.set_xscale("log")
            if param.integer:
                ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_xlabel(param.key)
            ax.set_ylabel(objective.path)
    _legend(axes[0, 0])
    return fig


def _legend(ax: Any) -> None:
    if ax.get_legend_handles_labels()[0]:  # a study with no feasible trial has none
        ax.legend(loc="best", fontsize=8)


def _best_so_far(ax: Any, trials: Sequence[FrozenTrial], index: int, objective: Objective) -> None:
    pick = max if objective.maximize else min
    numbers: list[int] = []
    best: list[float] = []
    for trial in trials:
        if is_feasible(trial):
            value = trial.values[index]
            best.append(value if not best else pick(best[-1], value))
            numbers.append(trial.number)
    if numbers:
        ax.step(numbers, best, where="post", label="best feasible so far")


def importance_figure(study: optuna.Study, spec: TuneSpec) -> Figure | None:
    """Parameter importances for the first objective (needs two parameters, whose importances
    are not 1 by definition, and two completed trials)."""
    if len(spec.params) < 2 or len(_complete(study.get_trials(deepcopy=False))) < 2:
        return None
    sign = -1.0 if spec.objectives[0].maximize else 1.0  # the evaluator ranks low as better
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # its reminder of just that
        importances = optuna.importance.get_param_importances(
            study, target=lambda trial: sign * trial.values[0]
        )
    fig = Figure(figsize=(6.5, 0.5 + 0.4 * len(importances)), layout="constrained")
    ax = fig.add_subplot()
    ax.barh(list(importances), list(importances.values()))
    ax.invert_yaxis()
    ax.set_xlabel(f"importance for {spec.objectives[0].path}")
    return fig


def pareto_front(
    points: Iterable[tuple[float, float]], maximize: tuple[bool, bool]
) -> list[tuple[float, float]]:
    """The points no other point beats in both coordinates (each minimised, or maximised where
    ``maximize`` says so), sorted."""
    signs = tuple(-1.0 if flag else 1.0 for flag in maximize)
    signed = {(signs[0] * x, signs[1] * y) for x, y in points}
    kept = [p for p in signed if not any(q != p and q[0] <= p[0] and q[1] <= p[1] for q in signed)]
    return sorted((signs[0] * x, signs[1] * y) for x, y in kept)


def front_figure(trials: Sequence[FrozenTrial], spec: TuneSpec) -> Figure | None:
    """The first objective against each other one, a panel each, with the Pareto front of the
    two over the feasible trials; or against the first constraint's figure and its bound."""
    if len(spec.objectives) < 2 and not spec.constraints:
        return None
    complete = _complete(trials)
    first, others = spec.objectives[0], spec.objectives[1:]
    fig = Figure(figsize=(max(6.5, 5.0 * len(others)), 4.5), layout="constrained")
    axes = fig.subplots(1, max(1, len(others)), squeeze=False)[0]
    for index, (objective, ax) in enumerate(zip(others, axes, strict=False), start=1):
        _scatter(ax, [(trial, trial.values[index]) for trial in complete], 0)
        feasible = [(t.values[index], t.values[0]) for t in complete if is_feasible(t)]
        front = pareto_front(feasible, (objective.maximize, first.maximize))
        if front:
            ax.plot(*zip(*front, strict=True), "-", color="grey", zorder=0, label="Pareto front")
        ax.set_xlabel(objective.path)
    if not others:
        constraint = spec.constraints[0]
        _scatter(axes[0], [(trial, _constraint_figure(trial, constraint)) for trial in complete], 0)
        axes[0].axvline(constraint.bound, color="grey", linestyle="--", label="bound")
        axes[0].set_xlabel(constraint.path)
    for ax in axes:
        ax.set_ylabel(first.path)
        _legend(ax)
    return fig


def _constraint_figure(trial: FrozenTrial, constraint: Constraint) -> float:
    """The constraint's figure back from its violation."""
    violation = trial.constraints[constraint.text]
    return constraint.bound - violation if constraint.at_least else constraint.bound + violation


def _rows_html(rows: Iterable[tuple[str, str]]) -> str:
    cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)
    return f"<table>{cells}</table>"


def write_page(
    study: optuna.Study, spec: TuneSpec, best: FrozenTrial | None, out_dir: Path
) -> Path:
    """``tune.html`` and its plots (PNG files next to it), with a link to the best trial's
    report when it has one."""
    trials = study.get_trials(deepcopy=False)
    states = [trial.state for trial in trials]
    summary = [
        ("trials", f"{len(trials)}: " + ", ".join(f"{states.count(s)} {s.name.lower()}"
                                                   for s in TrialState if states.count(s))),
        ("feasible", str(sum(map(is_feasible, trials)))),
        *((f"{'max' if o.maximize else 'min'}imise", o.path) for o in spec.objectives),
        *(("constraint", c.text) for c in spec.constraints),
        *(("range", f"{p.key} in [{p.low:g}, {p.high:g}]{' log' if p.log else ''}")
          for p in spec.params),
    ]  # fmt: skip
    link = ""
    if best is None:
        summary.append(("best", "no feasible trial"))
    else:
        summary.append(("best", f"trial {best.number} ({TRIALS_DIR}/{trial_name(best.number)})"))
        summary += [(key, f"{value:.6g}") for key, value in best.params.items()]
        summary += [(o.path, readable(o.path, v))
                    for o, v in zip(spec.objectives, best.values, strict=True)]  # fmt: skip
        report = f"{BEST_LINK}/{REPORT_FILE}"
        if (Path(out_dir) / report).is_file():
            link = f'<p><a href="{report}">The best trial\'s report</a></p>'
    sections = [Section("summary", "Summary", _rows_html(summary) + link)]
    two = len(spec.objectives) >= 2
    plots = (
        ("history", "Optimisation history", history_figure(trials, spec)),
        ("parameters", "Objectives against the parameters", parameter_figure(trials, spec)),
        ("importance", "Parameter importances", importance_figure(study, spec)),
        (
            "front",
            "Pareto front" if two else "Objective and constraint",
            front_figure(trials, spec),
        ),
    )
    for name, title, fig in plots:
        if fig is not None:
            (Path(out_dir) / f"{name}.png").write_bytes(png_bytes(fig))
            sections.append(
                Section(name, title, f'<img class="plot" alt="{title}" src="{name}.png">')
            )
    path = Path(out_dir) / TUNE_HTML
    path.write_text(render_page("cabclean tune", sections))
    return path


class TuneSummary(NamedTuple):
    """What a finished study leaves in its folder."""

    best: FrozenTrial | None
    best_yaml: Path | None
    trials_csv: Path
    page: Path


def write_outputs(
    study: optuna.Study, spec: TuneSpec, configure: Configure, out_dir: Path,
    base: str = "the defaults",
) -> TuneSummary:  # fmt: skip
    """``best.yaml``, ``trials.csv``, ``tune.html`` and the ``best`` link with its report;
    ``base`` names the configuration the study started from (a file, its ``--set``)."""
    from cabclean.report import rebuild_report

    out_dir = Path(out_dir)
    best = best_trial(study, spec)
    best_path = None
    if best is not None:
        best_path = out_dir / BEST_YAML
        best_path.write_text(best_yaml_text(best, spec, configure, base))
        link = out_dir / BEST_LINK
        link.unlink(missing_ok=True)
        link.symlink_to(Path(TRIALS_DIR) / trial_name(best.number), target_is_directory=True)
        rebuild_report(link)
    csv_path = write_trials_csv(trials_table(study, spec), out_dir / TRIALS_CSV)
    return TuneSummary(best, best_path, csv_path, write_page(study, spec, best, out_dir))
