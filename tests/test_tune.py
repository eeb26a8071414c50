"""``cabclean tune``: its input checks, a tiny real study, a resumed study, an infeasible one."""

from __future__ import annotations

import csv
import json
import re
import shutil
from functools import partial
from pathlib import Path
from typing import Any

import pytest
import yaml
from matplotlib.backends.backend_agg import FigureCanvasAgg
from rich.console import Console
from typer.testing import CliRunner, Result

optuna = pytest.importorskip("optuna")

from test_cli import TINY  # noqa: E402  (the tiny trial's configuration)

from cabclean.cli import app  # noqa: E402
from cabclean.cli.common import load_trial_config  # noqa: E402
from cabclean.cli.tune import trials_table  # noqa: E402
from cabclean.config import TrialConfig, load_config  # noqa: E402
from cabclean.sweep import SweepPoint  # noqa: E402
from cabclean.tune import (  # noqa: E402
    COMPLETED,
    STUDY_NAME,
    Constraint,
    TuneSpec,
    criterion_value,
    front_figure,
    history_figure,
    importance_figure,
    parameter_figure,
    parse_constraint,
    parse_spec,
    read_spec_file,
    tell,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

KP = "control.force_kp"
STUDY = ["--param", f"{KP}=0.1:0.6:log", "--objective", "min:force.std_n"]
STUDY += ["--constraint", "coverage.covered_fraction>=0.995", "--seed", "3"]


def invoke(*args: str | Path) -> Result:
    return CliRunner().invoke(app, [str(arg) for arg in args])


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as stream:
        return list(csv.DictReader(stream))


def storage_trials(out: Path) -> list[optuna.trial.FrozenTrial]:
    study = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{out / 'study.db'}")
    return study.get_trials()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("tune") / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def study(tiny: Path) -> tuple[Result, Path]:
    """A study of two trials of the tiny trial, tuning the force loop's gain."""
    out = tiny.parent / "study"
    return invoke("tune", tiny, *STUDY, "--trials", "2", "--out", out), out


# --- input -------------------------------------------------------------------------------------
BAD_INPUT = [
    (
        ["--param", "control.force_kq=0.1:1"],
        "force_kq: unknown key; did you mean control.force_kp?",
    ),
    (["--param", f"{KP}=0.6:0.1"], f"--param {KP}: LOW 0.6 must be below HIGH 0.1"),
    (["--param", f"{KP}=0:1:log"], f"--param {KP}: a log range needs LOW > 0"),
    (["--param", f"{KP}=0.1"], f"--param '{KP}=0.1': expected key.path=LOW:HIGH"),
    (["--param", f"{KP}=a:1"], f"--param {KP}: 'a' is not a number"),
    (["--param", f"{KP}=-1:1"], f"{KP}: Input should be greater than or equal to 0"),
    (["--param", "task.name=1:2"], "--param task.name: unknown key"),
    (["--param", "surface.kind=1:2"], "--param surface.kind: not a numeric configuration key"),
    (["--objective", "min:force.stdev_n"], "--objective force.stdev_n: unknown criterion"),
    (["--objective", "min:force.stdev_n"], "; did you mean force.std_n?"),
    (["--objective", "least:force.std_n"], "--objective 'least:force.std_n': expected min:"),
    (["--constraint", "coverage.covered_fraction=>0.9"], "--constraint 'coverage.covered_fr"),
    (["--constraint", "coverage.covred>=0.9"], "--constraint coverage.covred: unknown criterion"),
    (["--constraint", "force.std_n<=x"], "--constraint force.std_n: 'x' is not a number"),
]


@pytest.mark.parametrize(("extra", "expected"), BAD_INPUT, ids=[" ".join(e) for e, _ in BAD_INPUT])
def test_bad_input_exits_2_before_any_trial(
    tiny: Path, tmp_path: Path, extra: list[str], expected: str
) -> None:
    options = {"--param": [f"{KP}=0.1:0.6"], "--objective": ["min:force.std_n"]}
    options.update({extra[0]: [extra[1]]})
    args = [arg for option, values in options.items() for v in values for arg in (option, v)]
    result = invoke("tune", tiny, *args, "--trials", "1", "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ") and expected in lines[0]
    assert not (tmp_path / "out" / "trials").exists()


BAD_SPEC_FILES = [
    ("param: task.speed_m_s=0.1:0.2\n", "--spec {}: param must be a list of strings"),
    ("params: [task.speed_m_s=0.1:0.2]\n", "unknown key 'params' (expected param, objective"),
    ("- min:force.std_n\n", "--spec {}: expected a mapping of param, objective, constraint"),
    ("param: [task.speed_m_s=0.2:0.1]\nobjective: [min:force.std_n]\n", "LOW 0.2 must be below"),
]


@pytest.mark.parametrize(("text", "expected"), BAD_SPEC_FILES)
def test_a_bad_spec_file_exits_2_naming_it(
    tiny: Path, tmp_path: Path, text: str, expected: str
) -> None:
    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text(text)
    result = invoke("tune", tiny, "--spec", spec_file, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert expected.format(spec_file) in lines[0]
    assert not (tmp_path / "out" / "trials").exists()


def test_a_missing_spec_file_exits_2_naming_it(tiny: Path, tmp_path: Path) -> None:
    result = invoke("tune", tiny, "--spec", tmp_path / "none.yaml", "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"error: --spec {tmp_path / 'none.yaml'}: cannot read")


def test_the_wash_slot_spec_searches_ranges_holding_the_wash_slots_values() -> None:
    configure = partial(load_trial_config, CONFIGS / "wash_slot.yaml")
    lists = read_spec_file(CONFIGS / "tune" / "wash_slot.yaml")
    spec = parse_spec(lists["param"], lists["objective"], lists["constraint"], configure)
    tree = configure([]).model_dump(mode="json")
    for param in spec.params:
        section, key = param.key.split(".")
        assert param.low <= tree[section][key] <= param.high, param.key
    assert spec.objectives[0].path == "job.time.total_s"
    assert [c.path for c in spec.constraints] == ["verdict.failed"]


def test_a_constraint_reads_either_way() -> None:
    config = load_config()
    at_least = parse_constraint(" coverage.covered_fraction >= 0.995 ", config)
    assert at_least == Constraint(
        "coverage.covered_fraction >= 0.995", "coverage.covered_fraction", True, 0.995
    )
    assert at_least.violation(1.0) < 0 < at_least.violation(0.9)
    at_most = parse_constraint("alignment.max_pad_tilt_deg<=3", config)
    assert at_most.violation(2.0) < 0 < at_most.violation(4.0)
    assert at_most.violation(None) > 0  # a figure the trial lacks is a violation


# --- studies -----------------------------------------------------------------------------------
def best_of(out: Path) -> optuna.trial.FrozenTrial:
    """The study's best trial, read back from its storage (one objective, no infeasible)."""
    return min((t for t in storage_trials(out) if t.values), key=lambda t: t.values[0])


def test_best_yaml_holds_the_best_trials_value(study: tuple[Result, Path]) -> None:
    result, out = study
    assert result.exit_code == 0, result.output
    rows = read_csv(out / "trials.csv")
    assert [row["state"] for row in rows] == ["COMPLETE", "COMPLETE"]
    best = min(rows, key=lambda row: float(row["force.std_n (min)"]))
    config = load_config(out / "best.yaml")
    assert config.control.force_kp == pytest.approx(float(best[KP]), rel=1e-12)
    assert config.output.report is False and config.surface.kind == "plane"  # the base config
    assert (out / "best" / "report.html").is_file()
    assert (out / "best").resolve() == (out / "trials" / f"{int(best['number']):04d}").resolve()


def flat_keys(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat |= flat_keys(value, f"{prefix}{key}.")
        else:
            flat[prefix + key] = value
    return flat


def test_best_yaml_holds_only_the_keys_that_differ_from_the_defaults(
    study: tuple[Result, Path],
) -> None:
    _, out = study
    defaults = flat_keys(TrialConfig().model_dump(mode="json"))
    base = flat_keys(yaml.safe_load(TINY))
    expected = {key for key, value in base.items() if defaults[key] != value} | {KP}
    assert set(flat_keys(yaml.safe_load((out / "best.yaml").read_text()))) == expected


def test_best_yaml_gives_the_best_trials_configuration_to_cabclean_run(
    study: tuple[Result, Path], tiny: Path
) -> None:
    _, out = study
    best = best_of(out)
    expected = load_trial_config(tiny, [f"{KP}={best.params[KP]!r}"])
    assert load_trial_config(out / "best.yaml", []) == expected


def test_best_yaml_names_its_trial_and_its_base(study: tuple[Result, Path], tiny: Path) -> None:
    _, out = study
    comments = [line for line in (out / "best.yaml").read_text().splitlines() if line[:1] == "#"]
    number = best_of(out).number
    assert comments[0].startswith(f"# cabclean tune: the best trial, {number} (trials/000{number})")
    assert comments[1] == f"# base: {tiny.resolve()}"


def test_tune_ends_with_the_best_trials_values_and_objective(study: tuple[Result, Path]) -> None:
    result, out = study
    best = best_of(out)
    last = result.stdout.splitlines()[-1]
    shown = re.fullmatch(
        rf"best: trial {best.number} \({KP}=([\d.]+)\): force\.std_n ([\d.]+) N", last
    )
    assert shown is not None, last
    assert float(shown.group(1)) == pytest.approx(best.params[KP], rel=5e-4)  # 4 digits
    assert float(shown.group(2)) == pytest.approx(best.values[0], rel=5e-3)  # 3 digits


def test_tune_page_links_the_best_trials_report(study: tuple[Result, Path]) -> None:
    _, out = study
    page = (out / "tune.html").read_text()
    assert 'href="best/report.html"' in page
    assert (out / "best" / "report.html").is_file()


def test_one_parameter_gets_no_importance_chart_but_its_scatter(study: tuple[Result, Path]) -> None:
    _, out = study
    files = {path.name for path in out.iterdir()}
    assert {"history.png", "parameters.png", "front.png"} <= files
    assert "importance.png" not in files
    assert "importance" not in (out / "tune.html").read_text()


# --- the page's plots and the console's table, on studies made up in memory ------------------
GAINS = ["control.force_kp", "control.force_ki", "control.moment_kp", "control.moment_ki"]


def made_up_study(
    keys: list[str], values: list[list[float]], objectives: list[str]
) -> tuple[optuna.Study, TuneSpec]:
    """A study told the given objective values, every trial feasible, its spec alongside."""
    spec = parse_spec(
        [f"{key}=0.1:0.6" for key in keys], objectives, [], partial(load_config, None)
    )
    directions = ["maximize" if text.startswith("max") else "minimize" for text in objectives]
    made_up = optuna.create_study(directions=directions, sampler=optuna.samplers.RandomSampler(0))
    for told in values:
        trial = made_up.ask()
        for key in keys:
            trial.suggest_float(key, 0.1, 0.6)
        trial.set_constraint(COMPLETED, 0.0)
        made_up.tell(trial, told)
    return made_up, spec


def test_the_history_counts_trials_in_whole_numbers() -> None:
    made_up, spec = made_up_study([KP], [[0.3], [0.2], [0.25]], ["min:force.std_n"])
    fig = history_figure(made_up.trials, spec)
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    low, high = ax.get_xlim()
    ticks = [tick for tick in ax.get_xticks() if low <= tick <= high]
    assert len(ticks) >= 2 and all(float(tick).is_integer() for tick in ticks)


def test_each_objective_is_plotted_against_each_parameter() -> None:
    values = [[0.3, 1.0], [0.2, 2.0], [0.25, 1.5]]
    made_up, spec = made_up_study(GAINS[:2], values, ["min:force.std_n", "max:task.speed_m_s"])
    axes = parameter_figure(made_up.trials, spec).axes
    assert [(ax.get_xlabel(), ax.get_ylabel()) for ax in axes] == [
        (key, objective) for objective in ("force.std_n", "task.speed_m_s") for key in GAINS[:2]
    ]
    for ax in axes:
        index = 0 if ax.get_ylabel() == "force.std_n" else 1
        points = set(zip(*ax.lines[0].get_data(), strict=True))
        expected = {(t.params[ax.get_xlabel()], t.values[index]) for t in made_up.trials}
        assert points == expected


def test_two_parameters_get_an_importance_chart() -> None:
    made_up, spec = made_up_study(GAINS[:2], [[0.3], [0.2], [0.25]], ["min:force.std_n"])
    assert importance_figure(made_up, spec) is not None


def front_of(ax: Any) -> set[tuple[float, float]]:
    front = next(line for line in ax.lines if line.get_label() == "Pareto front")
    return set(zip(*front.get_data(), strict=True))


def test_two_objectives_get_their_pareto_front() -> None:
    values = [[0.3, 1.0], [0.2, 0.5], [0.25, 1.5], [0.4, 0.2]]  # 3 beats 1, 2 beats 4
    made_up, spec = made_up_study([KP], values, ["min:force.std_n", "max:task.speed_m_s"])
    ax = front_figure(made_up.trials, spec).axes[0]
    assert front_of(ax) == {(1.5, 0.25), (0.5, 0.2)}


def test_three_objectives_get_the_first_ones_front_against_each_other() -> None:
    values = [[330.0, 2.2, 2.9], [320.0, 2.5, 3.0], [340.0, 2.0, 2.95], [335.0, 2.6, 2.5]]
    objectives = ["min:job.time.total_s", "min:force.std_pct", "min:alignment.max_pad_tilt_deg"]
    made_up, spec = made_up_study([KP], values, objectives)
    spread, tilt = front_figure(made_up.trials, spec).axes
    assert (spread.get_xlabel(), tilt.get_xlabel()) == ("force.std_pct", objectives[2][4:])
    assert {spread.get_ylabel(), tilt.get_ylabel()} == {"job.time.total_s"}
    assert front_of(spread) == {(2.5, 320.0), (2.2, 330.0), (2.0, 340.0)}  # 335 s beaten by 330
    assert front_of(tilt) == {(3.0, 320.0), (2.9, 330.0), (2.5, 335.0)}  # 340 s beaten by 330


def test_an_infeasible_trial_is_left_off_the_front() -> None:
    values = [[0.3, 1.0], [0.2, 0.5]]
    made_up, spec = made_up_study([KP], values, ["min:force.std_n", "max:task.speed_m_s"])
    trial = made_up.ask()
    trial.suggest_float(KP, 0.1, 0.6)
    trial.set_constraint(COMPLETED, 0.0)
    trial.set_constraint("verdict.failed<=0", 1.0)
    made_up.tell(trial, [0.1, 2.0])  # would beat both, but misses a criterion
    assert front_of(front_figure(made_up.trials, spec).axes[0]) == {(1.0, 0.3), (0.5, 0.2)}


def test_the_trials_table_of_four_gains_fits_80_columns() -> None:
    values = [[0.0216], [0.0202], [0.0234]]
    made_up, spec = made_up_study(GAINS, values, ["min:force.std_n"])
    console = Console(width=80, record=True)
    console.print(trials_table(made_up.trials, spec, made_up.trials[1]))
    lines = console.export_text().splitlines()
    assert max(len(line) for line in lines) <= 80
    header = next(line for line in lines if line.startswith("trial"))
    names = ["force_kp", "force_ki", "moment_kp", "moment_ki"]
    assert re.split(r"\s{2,}", header.strip()) == ["trial", "feasible", *names, "min force.std_n"]
    best = next(line.split() for line in lines if line.startswith("1 "))
    assert (best[:2], best[-2:]) == (["1", "yes"], ["0.0202", "N"])


def test_resumed_study_keeps_every_finished_trial_once(
    study: tuple[Result, Path], tiny: Path, tmp_path: Path
) -> None:
    """A driver killed mid-trial (a trial asked, never told), then resumed to four trials."""
    out = tmp_path / "study"
    shutil.copytree(study[1], out, symlinks=True)
    killed = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{out / 'study.db'}")
    orphan = killed.ask({KP: optuna.distributions.FloatDistribution(0.1, 0.6, log=True)})
    before = {t.number: t.params for t in storage_trials(out) if t.state.is_finished()}
    result = invoke("tune", tiny, *STUDY, "--trials", "4", "--out", out, "--resume")
    assert result.exit_code == 0, result.output
    trials = storage_trials(out)
    finished = [t for t in trials if t.state in (optuna.trial.TrialState.COMPLETE,)]
    assert len(finished) == 4
    assert len({t.params[KP] for t in finished}) == 4  # none repeated
    assert {t.number: t.params for t in finished if t.number in before} == before  # kept
    assert trials[orphan.number].state == optuna.trial.TrialState.FAIL
    assert orphan.params[KP] in {t.params[KP] for t in finished}  # run again, under a new number
    rows = read_csv(out / "trials.csv")
    numbers = [row["number"] for row in rows if row["state"] == "COMPLETE"]
    assert sorted(numbers) == sorted(str(t.number) for t in finished)
    again = invoke("tune", tiny, *STUDY, "--trials", "4", "--out", out)
    assert again.exit_code == 2 and "--resume" in again.stderr


def test_aborted_trials_are_infeasible(tiny: Path, tmp_path: Path) -> None:
    limit = ["--param", "safety.force_limit_factor=1.001:1.02", "--objective", "min:force.std_n"]
    result = invoke("tune", tiny, *limit, "--trials", "2", "--out", tmp_path)
    assert result.exit_code == 1, result.output
    assert "no feasible trial" in result.stdout
    rows = read_csv(tmp_path / "trials.csv")
    assert [row["state"] for row in rows] == ["PRUNED", "PRUNED"]
    assert all(row["feasible"] == "False" and row["status"] == "aborted" for row in rows)
    assert all("above the limit" in row["abort_reason"] for row in rows)
    assert all(float(row["violation completed"]) > 0 for row in rows)
    assert not (tmp_path / "best.yaml").exists()


def metrics_trial(tmp_path: Path, metrics: dict[str, Any]) -> SweepPoint:
    """A finished trial's folder under ``tmp_path`` holding just ``metrics``."""
    (tmp_path / "0000").mkdir()
    (tmp_path / "0000" / "metrics.json").write_text(json.dumps(metrics))
    return SweepPoint("0000", {}, load_config())


def test_the_verdict_constraint_counts_the_criteria_missed(tmp_path: Path) -> None:
    metrics = {
        "alignment": {"max_pad_tilt_deg": 3.2, "mean_pad_tilt_deg": 0.5},  # over 3 deg; within 1
        "coverage": {"covered_fraction": 0.99, "widest_gap_m": 0.004},  # under 99.5 %; within
        "transition": {"overshoot_fraction": 0.06},
    }
    point = metrics_trial(tmp_path, metrics)
    assert criterion_value("verdict.failed", {}, point, tmp_path) == 2.0


def test_the_verdict_constraint_is_violated_without_metrics(tmp_path: Path) -> None:
    point = SweepPoint("0000", {}, load_config())
    (constraint,) = parse_spec([f"{KP}=0.1:0.6"], ["min:force.std_n"], ["verdict.failed<=0"],
                               partial(load_config, None)).constraints  # fmt: skip
    assert constraint.violation(criterion_value(constraint.path, {}, point, tmp_path)) > 0


def test_the_jobs_robot_time_is_read_from_its_metrics(tmp_path: Path) -> None:
    point = metrics_trial(tmp_path, {"job": {"time": {"total_s": 330.04}}})
    assert criterion_value("job.time.total_s", {}, point, tmp_path) == 330.04


def test_an_interrupted_whole_front_trial_is_left_to_run_again(tmp_path: Path) -> None:
    """Its reason names the patch it was at; Optuna is told nothing, so a resume runs it again."""
    configure = partial(load_config, None)
    spec = parse_spec([f"{KP}=0.1:0.6"], ["min:force.std_n"], [], configure)
    study = optuna.create_study()
    trial = study.ask()
    point = SweepPoint("0000", {}, configure([]))
    reason = "patch 2 (station S1, row 2, column 1): interrupted"
    row = {"folder": "0000", "status": "aborted", "abort_reason": reason}
    assert not tell(study, trial, point, row, spec, tmp_path)
    assert [t.state for t in study.get_trials()] == [optuna.trial.TrialState.RUNNING]


def test_a_dask_cluster_runs_the_study(tiny: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        result = invoke(
            "tune", tiny, *STUDY, "--trials", "2", "--out", tmp_path, "--scheduler", address
        )
    assert result.exit_code == 0, result.output
    assert [row["state"] for row in read_csv(tmp_path / "trials.csv")] == ["COMPLETE"] * 2
    assert load_config(tmp_path / "best.yaml").control.force_kp > 0


def test_help_lists_the_options() -> None:
    result = invoke("tune", "--help")
    assert result.exit_code == 0
    for option in ("--param", "--objective", "--constraint", "--trials", "--storage", "--resume"):
        assert option in result.stdout, option
