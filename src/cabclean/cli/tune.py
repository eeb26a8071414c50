"""``cabclean tune``: an Optuna study over configuration keys (``cabclean.tune``)."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from cabclean.cli.common import (
    EXIT_ABORTED,
    ConfigArg,
    SchedulerOption,
    SetOption,
    compact_table,
    console,
    default_out,
    exit_interrupted,
    fail,
    invalid_input_exits,
    short_keys,
    with_overrides,
)
from cabclean.readable import readable, significant

if TYPE_CHECKING:
    from optuna.trial import FrozenTrial

    from cabclean.tune import TuneSpec


def _repeatable(flag: str, metavar: str, text: str) -> Any:
    return typer.Option(flag, metavar=metavar, help=text, show_default=False)


def tune(
    config: ConfigArg = None,
    overrides: SetOption = None,
    param: Annotated[
        list[str] | None,
        _repeatable(
            "--param",
            "KEY.PATH=LOW:HIGH[:log]",
            "A configuration key and the range to search, e.g. "
            "--param control.force_kp=0.03:0.3:log (log: a log scale, LOW > 0). Repeatable.",
        ),
    ] = None,
    objective: Annotated[
        list[str] | None,
        _repeatable(
            "--objective",
            "min|max:CRITERION",
            "What to minimise or maximise: a figure of metrics.json (force.std_n), a column of "
            "the sweep summary (force.std_pct) or a numeric configuration key (task.speed_m_s). "
            "Repeat for a multi-objective study.",
        ),
    ] = None,
    constraint: Annotated[
        list[str] | None,
        _repeatable(
            "--constraint",
            "CRITERION<=BOUND|CRITERION>=BOUND",
            'A bound a trial must meet to count, e.g. "coverage.covered_fraction>=0.995". '
            "Repeatable.",
        ),
    ] = None,
    spec_file: Annotated[
        Path | None,
        typer.Option(
            "--spec",
            metavar="FILE",
            help="A YAML file of lists param, objective and constraint, each item as its option "
            "takes it (e.g. configs/tune/wash_slot.yaml); given before the options.",
            show_default=False,
        ),
    ] = None,
    trials: Annotated[
        int, typer.Option("--trials", min=1, help="Finished trials the study ends with.")
    ] = 20,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Study folder (trials/NNNN, study.db, best.yaml, trials.csv, tune.html); "
            "default runs/tune-<timestamp>.",
            show_default=False,
        ),
    ] = None,
    storage: Annotated[
        str | None,
        typer.Option(
            "--storage",
            metavar="URL",
            help="Optuna storage URL (e.g. postgresql://...); default sqlite:///OUT/study.db.",
            show_default=False,
        ),
    ] = None,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume", help="Continue the study in the storage (same configuration and options)."
        ),
    ] = False,
    workers: Annotated[
        int,
        typer.Option("--workers", min=1, help="Trials run at once: local processes or Dask tasks."),
    ] = 2,
    scheduler: SchedulerOption = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed of the TPE sampler.", show_default=False)
    ] = None,
) -> None:
    """Tune configuration keys with Optuna: minimise or maximise criteria under constraints.

    Asks Optuna for --workers trials at a time and runs each, as cabclean sweep does, in
    OUT/trials/NNNN (output.report off unless the configuration sets it). A trial that aborts or
    crashes is infeasible and the study goes on. The study is kept in the storage, so one stopped
    by Ctrl-C or a crash continues with --resume, keeping every finished trial (the trials it was
    running run again). Writes best.yaml (the configuration with the best values, for cabclean
    run), trials.csv, tune.html with plots, and OUT/best (the best trial's folder, with its
    report). Exit status: 0 a feasible best found, 1 no feasible trial, 2 invalid input, 130
    interrupted.
    """
    try:
        from cabclean import tune as tuning
    except ImportError:
        fail("tune: Optuna is not installed; pip install 'cabclean[tune]'")
    out_dir = out or default_out("tune-")
    configure = partial(with_overrides, config, overrides or [])
    with invalid_input_exits():
        given = {"param": param or [], "objective": objective or [], "constraint": constraint or []}
        if spec_file is not None:
            from_file = tuning.read_spec_file(spec_file)
            given = {key: from_file[key] + items for key, items in given.items()}
        spec = tuning.parse_spec(given["param"], given["objective"], given["constraint"], configure)
        out_dir.mkdir(parents=True, exist_ok=True)
        url = storage or f"sqlite:///{(out_dir / tuning.STUDY_DB).resolve()}"
        study = tuning.open_study(spec, configure([]), url, resume, seed)
        try:
            _tune_with_progress(study, spec, configure, out_dir, trials, workers, scheduler)
        except KeyboardInterrupt:
            exit_interrupted(f"run again with --resume --out {out_dir} to continue the study")
    summary = tuning.write_outputs(
        study, spec, configure, out_dir, _base_name(config, overrides or [])
    )
    console.print(trials_table(tuning.finished_trials(study), spec, summary.best))
    files = f"trials: {summary.trials_csv}; page: {summary.page}"
    if summary.best is None:
        console.print(escape(files))
        console.print("best: no feasible trial")
        raise typer.Exit(EXIT_ABORTED)
    console.print(escape(f"{files}; best configuration: {summary.best_yaml}"), soft_wrap=True)
    console.print(escape(best_line(summary.best, spec)), soft_wrap=True)


def _base_name(config: Path | None, overrides: list[str]) -> str:
    """The configuration a study starts from, as best.yaml names it."""
    sets = "".join(f" --set {text}" for text in overrides)
    return ("the defaults" if config is None else str(config.resolve())) + sets


def _param_text(value: float) -> str:
    return str(value) if isinstance(value, int) else significant(value, 4)


def trials_table(trials: list[FrozenTrial], spec: TuneSpec, best: FrozenTrial | None) -> Table:
    """The finished trials: feasible or not, the tuned values, the objectives in their units;
    the best in bold. A few parameters fit an 80-column terminal."""
    from cabclean.tune import is_feasible

    objectives = [f"{'max' if o.maximize else 'min'} {o.path}" for o in spec.objectives]
    names = short_keys([param.key for param in spec.params])
    table = compact_table("trials", ["trial", "feasible", *names, *objectives], text=["feasible"])
    for trial in trials:
        values = trial.values or [None] * len(spec.objectives)
        cells = [str(trial.number), "yes" if is_feasible(trial) else "no"]
        cells += [_param_text(trial.params[param.key]) for param in spec.params]
        cells += [readable(o.path, v) for o, v in zip(spec.objectives, values, strict=True)]
        bold = best is not None and trial.number == best.number
        table.add_row(*cells, style="bold" if bold else None)
    return table


def best_line(best: FrozenTrial, spec: TuneSpec) -> str:
    """The study's last line: the best trial, its tuned values and its objectives."""
    values = ", ".join(f"{key}={_param_text(value)}" for key, value in best.params.items())
    objectives = ", ".join(
        f"{o.path} {readable(o.path, value)}"
        for o, value in zip(spec.objectives, best.values, strict=True)
    )
    return f"best: trial {best.number} ({values}): {objectives}"


def _tune_with_progress(
    study: Any, spec: Any, configure: Any, out_dir: Path, trials: int, workers: int,
    scheduler: str | None,
) -> None:  # fmt: skip
    """``tune.optimise`` behind a progress bar (trials finished before a resume count at once)."""
    from cabclean.tune import finished_trials, optimise

    columns = (TextColumn("trials"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True) as progress:
        task = progress.add_task("trials", total=trials, completed=len(finished_trials(study)))
        optimise(
            study, spec, configure, out_dir, trials, workers, scheduler,
            on_trial=lambda trial: progress.advance(task),
        )  # fmt: skip
