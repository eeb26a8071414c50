"""The command line: help, exit statuses, one-line errors, and the files each command writes."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
from click.testing import Result
from rich.console import Console
from typer.testing import CliRunner

from cabclean import runner
from cabclean.cli import app
from cabclean.cli.common import (
    criteria_table,
    exit_status,
    information_table,
    load_trial_config,
    verdict_line,
)
from cabclean.config import load_config
from cabclean.jit import compile_processes, loop_kernels
from cabclean.log import PHASES, read_log
from cabclean.metrics.verdict import CRITERION_LABELS, Criterion, verdict
from cabclean.planning.stations import plan_from_dict, plan_to_dict
from cabclean.stop_reasons import stop_kind

CONFIGS_DIR = Path(__file__).parents[1] / "configs"
ROBOTS_DIR = Path(__file__).parents[1] / "src" / "cabclean" / "arm" / "robots"
TINY = """\
surface: {kind: plane}
prior: {plan_radius_m: null, slope_deg: 0}
task:
  scope: patch
  region: {u_min_m: 0.56, u_max_m: 0.68, v_min_m: 1.05, v_max_m: 1.15}
output: {report: false, images: false}
"""


def invoke(*args: str | Path) -> Result:
    return CliRunner().invoke(app, [str(arg) for arg in args])


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with a tiny trial's configuration and a malformed one."""
    folder = tmp_path_factory.mktemp("files")
    (folder / "tiny.yaml").write_text(TINY)
    (folder / "malformed.yaml").write_text("task:\n  force_n: [20\n")
    (folder / "misspelt.yaml").write_text(TINY.replace("v_max_m", "v_mx_m"))
    np.save(folder / "depth.npy", np.zeros((3, 3)))  # a depth map, not a touch map
    arm7 = (ROBOTS_DIR / "arm7.xml").read_text()
    joint5 = '<joint name="joint5" class="arm7_roll_wrist" range="-2.9671 2.9671"/>'
    assert joint5 in arm7
    (folder / "zero_range.xml").write_text(
        arm7.replace(joint5, joint5.replace("-2.9671 2.9671", "0.3 0.3"))
    )
    return folder


@pytest.fixture(scope="module")
def completed_run(files: Path) -> tuple[Result, Path]:
    """``cabclean run tiny.yaml`` once: its result and its folder."""
    out = files / "run"
    return invoke("run", files / "tiny.yaml", "--out", out), out


@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Default output folders (runs/...) land in a temporary directory."""
    monkeypatch.chdir(tmp_path)


# --- help --------------------------------------------------------------------------------------
OPTIONS = {
    "run": ["CONFIG", "--set", "--out", "--scheduler"],
    "view": ["CONFIG", "--set", "--out"],
    "sweep": ["CONFIG", "--set", "--grid", "--out", "--workers", "--scheduler", "--best"],
    "plan": ["CONFIG", "--set", "--out"],
    "report": ["RUN_DIR"],
    "scene": ["CONFIG", "--set", "--out"],
    "scan": ["CONFIG", "--set", "--out"],
}


def test_help_lists_every_command() -> None:
    result = invoke("--help")
    assert result.exit_code == 0
    for command in OPTIONS:
        assert command in result.stdout


@pytest.mark.parametrize("command", sorted(OPTIONS))
def test_help_of_each_command_lists_its_options(command: str) -> None:
    result = invoke(command, "--help")
    assert result.exit_code == 0
    for option in OPTIONS[command]:
        assert option in result.stdout, option


def test_version_prints_the_projects_version() -> None:
    result = invoke("--version")
    assert result.exit_code == 0, result.output
    project = tomllib.loads((CONFIGS_DIR.parent / "pyproject.toml").read_text())["project"]
    assert result.stdout == f"cabclean {project['version']}\n"


def test_run_help_states_the_exit_statuses() -> None:
    text = " ".join(invoke("run", "--help").stdout.split())
    statuses = ("0 completed", "4 completed with skips", "1 aborted", "2 invalid input")
    for status in (*statuses, "130 interrupted"):
        assert status in text


# --- invalid input: exit status 2, one line, no traceback --------------------------------------
BAD_INPUT = [
    (["run", "--set", "task.forse_n=3"], "task.forse_n: unknown key; did you mean task.force_n?"),
    (
        ["run", "{files}/misspelt.yaml"],
        "task.region.v_mx_m: unknown key; did you mean task.region.v_max_m?",
    ),
    (["run", "--set", "task.force_n=strong"], "task.force_n: Input should be a valid number"),
    (["run", "--set", "task.force_n=-5"], "task.force_n: Input should be greater than 0"),
    (["run", "--set", "task.speed_m_s=0"], "task.speed_m_s: Input should be greater than 0"),
    (["run", "{files}/absent.yaml"], "{files}/absent.yaml: cannot read"),
    (["run", "{files}/malformed.yaml"], "{files}/malformed.yaml: malformed YAML at line"),
    (["run", "--set", "task.force_n"], "--set 'task.force_n': expected key.path=value"),
    (["run", "--set", "robot.mjcf=absent.xml"], "robot.mjcf: no such file"),
    (["run", "--set", "robot.mjcf=builtin:ur5"], "robot.mjcf: no built-in arm 'ur5'"),
    (["run", "{files}/tiny.yaml", "--set", "robot.flange=wrist"], "robot.flange: no site or body"),
    (["run", "{files}/tiny.yaml", "--set", "surface.kind=heightmap"], "surface.file: required"),
    (["run", "--set", "prior.touch_map={files}"], "prior.touch_map: no such file"),
    (
        ["run", "{files}/tiny.yaml", "--set", "prior.touch_map={files}/tiny.yaml"],
        "prior.touch_map: cannot read '{files}/tiny.yaml' as a touch map",
    ),
    (
        ["run", "{files}/tiny.yaml", "--set", "prior.touch_map={files}/depth.npy"],
        "prior.touch_map: cannot read '{files}/depth.npy' as a touch map",
    ),
    (["run", "--set", "prior.touch_map=" + "x" * 300], "prior.touch_map: unusable path"),
    (
        ["run", "{files}/tiny.yaml", "--set", "robot.base_pos_m=[-2.5, 0.62, 1.02]"],
        "robot.base_pos_m: no start pose puts the pad at (u, v) = (0.61, 1.10) m",
    ),
    (
        ["run", "{files}/tiny.yaml", "--set", "robot.mjcf={files}/zero_range.xml"],
        "robot.mjcf: hinge joint 'joint5' has the range [0.3, 0.3], empty or of zero width",
    ),
    (["view", "--set", "task.force_n=0"], "task.force_n: Input should be greater than 0"),
    (["run", "--set", "sim.station_processes=0"], "sim.station_processes: Value error, must be"),
    (
        ["run", "{files}/tiny.yaml", "--scheduler", "tcp://127.0.0.1:1"],
        "--scheduler runs a job's stations as Dask tasks: set sim.station_processes",
    ),
    (["sweep"], "--grid: the grid is empty"),
    (["sweep", "--grid", "task.force_n="], "--grid task.force_n: no values"),
    (["sweep", "--grid", "task.force_n"], "--grid 'task.force_n': expected key.path=value1"),
    (["sweep", "--grid", "task.force_n=10,[2"], "--grid task.force_n: the values are not"),
    (["sweep", "--grid", "task.force_n=10,-1"], "task.force_n: Input should be greater than 0"),
    (["sweep", "--grid", "task.force_n=10", "--best", "quickest"], "--best quickest: expected"),
    (["scene", "--out", "s.xml", "--set", "surface.kind=sphere"], "surface.kind: Input should be"),
    (["report", "{files}"], "{files}: not a run folder (no metrics.json)"),
    (
        ["plan", "--set", "robot.rail.end_m=[-0.8, 0.9, 1.02]"],
        "robot.rail.end_m: the rail spans u from -1.500",
    ),
    (["plan", "--set", "surface.wash_line_m=3.0"], "surface.wash_line_m: the patch in row 1"),
    (["plan", "--set", "prior.width_m=0.15"], "prior.width_m: the outline (0.15 m)"),
    (["plan", "--set", "prior.plan_radius_m=1.0"], "prior: Value error, plan_radius_m must"),
    (
        [
            "plan",
            "--set",
            "prior.width_m=0.7",
            "--set",
            "robot.base_pos_m=[-0.8, 0.0, 0.7]",
            "--set",
            "robot.rail.start_m=[-0.8, -1.5, 0.7]",
            "--set",
            "robot.rail.end_m=[-0.8, 1.5, 0.7]",
        ],
        "robot.rail.start_m: station S1 cannot clean the patch in row 1 of column 1: unreachable",
    ),
]


@pytest.mark.parametrize(("args", "expected"), BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_exits_2_with_one_line(files: Path, args: list[str], expected: str) -> None:
    result = invoke(*(arg.format(files=files) for arg in args))
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert expected.format(files=files) in lines[0]


def test_view_without_a_display_exits_2(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    result = invoke("view")
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [
        "error: view: no display (DISPLAY is not set); cabclean run needs none"
    ]


def test_console_script_gives_one_line_and_status_2() -> None:
    script = shutil.which("cabclean") or str(Path(sys.executable).parent / "cabclean")
    done = subprocess.run(
        [script, "run", "--set", "task.force_n=-1"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert done.stderr == "error: task.force_n: Input should be greater than 0\n"
    assert "Traceback" not in done.stdout + done.stderr


# --- real trials -------------------------------------------------------------------------------
def test_a_run_says_when_its_kernels_start_loading_and_how_long_they_took(
    completed_run: tuple[Result, Path],
) -> None:
    """Two lines a log file keeps (a spinner shows nothing there); the seconds are those of
    metrics.json's ``timing.jit_warmup_s``."""
    result, out = completed_run
    lines = result.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("loading the control"))
    ready = next(i for i, line in enumerate(lines) if line.startswith("kernels ready in "))
    assert start < ready
    printed_s = float(re.fullmatch(r"kernels ready in (\d+\.\d) s", lines[ready])[1])
    metrics = json.loads((out / "metrics.json").read_text())
    assert printed_s == round(metrics["timing"]["jit_warmup_s"], 1)


def test_a_first_run_says_its_kernels_compile_in_how_many_processes_and_for_how_long(
    files: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """On a cache the warm-up has not filled: a line before (how many kernels, in how many
    processes, the compiled sweep's after them) and one after (the seconds of each)."""
    warmed_up_in: list[int] = []

    def warm_up(processes: int) -> float:
        warmed_up_in.append(processes)
        return 12.3

    monkeypatch.setattr(runner, "cache_filled", lambda: False)
    monkeypatch.setattr(runner, "compile_processes", lambda: 3)
    monkeypatch.setattr(runner, "warm_up", warm_up)  # the kernels load as they are called
    result = invoke("run", files / "tiny.yaml", "--out", tmp_path / "run")
    assert result.exit_code == 0, result.output
    assert warmed_up_in == [3]
    lines = result.stdout.splitlines()
    n = loop_kernels()
    start = lines.index(
        f"compiling {n} kernels in 3 processes, then the compiled steps' two (once, on a first run)"
    )
    end = next(i for i, line in enumerate(lines) if line.startswith("compiled: "))
    assert start < end < next(i for i, line in enumerate(lines) if line.startswith("kernels ready"))
    assert re.fullmatch(
        rf"compiled: the {n} kernels in 12.3 s, the compiled steps' in \d+\.\d s", lines[end]
    )


def test_run_completes_and_writes_its_folder(
    completed_run: tuple[Result, Path], files: Path
) -> None:
    result, out = completed_run
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed"
    assert metrics["abort_reason"] is None
    assert {"metrics.json", "config.yaml", "trial.parquet"} <= {p.name for p in out.iterdir()}
    assert load_config(out / "config.yaml") == load_trial_config(files / "tiny.yaml", [])
    assert "contact force standard deviation" in result.stdout
    assert "status: completed" in result.stdout


def test_run_states_what_the_robot_assumes_and_records_it(
    completed_run: tuple[Result, Path],
) -> None:
    result, out = completed_run
    assumed = "a plane at depth 0.000 m (prior.*: flat, no lean)"  # tiny.yaml's flat prior
    assert f"the robot assumes {assumed}" in result.stdout
    assert json.loads((out / "metrics.json").read_text())["prior"]["assumed"] == assumed


def test_run_states_a_long_assumption_on_one_line_before_it_starts(tmp_path: Path) -> None:
    # The default patch's sentence is longer than the console is wide; the arm cannot reach
    # the patch from this base, so the run stops after building the cell, before any physics.
    far = ["--set", "task.scope=patch", "--set", "robot.base_pos_m=[-2.5, 0.62, 1.02]"]
    result = invoke("run", *far, "--out", tmp_path / "far")
    assert result.exit_code == 2, result.output
    first = result.stdout.splitlines()[0]
    assert first.startswith("the robot assumes the coarse front of prior.*: plan radius 3.5 m")
    assert first.endswith("over task.region")


def test_safety_stop_exits_1_with_the_reason(files: Path, tmp_path: Path) -> None:
    out = tmp_path / "stopped"
    result = invoke("run", files / "tiny.yaml", "--set", "safety.max_duration_s=0.3", "--out", out)
    assert result.exit_code == 1, result.output
    assert "safety.max_duration_s exceeded" in " ".join(result.stdout.split())
    assert '"status": "aborted"' in (out / "metrics.json").read_text()


def test_ctrl_c_exits_130_in_one_line(files: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def interrupted(config: object, out: Path, **kwargs: object) -> None:
        out.mkdir()
        raise KeyboardInterrupt

    monkeypatch.setattr("cabclean.runner.run_trial", interrupted)
    result = invoke("run", files / "tiny.yaml", "--out", "here")
    assert result.exit_code == 130
    assert result.stderr.splitlines() == [f"interrupted: partial results in {Path('here')}"]


def test_a_passing_run_exits_0_and_ends_with_every_judged_criterion_met(
    completed_run: tuple[Result, Path],
) -> None:
    result, _ = completed_run
    assert result.exit_code == 0, result.output
    passed = rows_judged(result.stdout, "yes")
    assert passed > 0 and rows_judged(result.stdout, "no") == 0
    assert result.stdout.splitlines()[-1] == f"completed: {passed} of {passed} criteria met"


def test_a_completed_run_that_fails_a_bound_exits_3_and_names_it_last(
    files: Path, tmp_path: Path
) -> None:
    """At 10 N the pad presses 1000 Pa, the soil's adhesion pressure: the run completes, and
    leaves soil (``soil.pressure_threshold_pa``)."""
    out = tmp_path / "soft"
    result = invoke("run", files / "tiny.yaml", "--set", "task.force_n=10", "--out", out)
    assert result.exit_code == 3, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed"
    removed = metrics["cleanliness"]["removed_fraction"]
    assert removed < 0.995  # the bound of the README
    passed, failed = rows_judged(result.stdout, "yes"), rows_judged(result.stdout, "no")
    last = result.stdout.splitlines()[-1]
    assert last.startswith(f"completed: {passed} of {passed + failed} criteria met; not met: ")
    shown = re.search(r"soil removed \(cleanliness\) ([\d.]+) % < 99\.5 %", last)
    assert shown is not None, last
    assert float(shown.group(1)) == pytest.approx(100 * removed, rel=5e-3)  # 3 digits


def table_rows(stdout: str, title: str) -> list[list[str]]:
    """The cells of each row of the printed table of that title (cells stand two spaces apart;
    the rows end where a line has another number of cells)."""
    lines = stdout.splitlines()
    start = next(index for index, line in enumerate(lines) if line.strip() == title)
    header = re.split(r"\s{2,}", lines[start + 1].strip())
    assert set(lines[start + 2].strip()) == {"─"}, lines[start + 2]  # the rule under the header
    rows = []
    for line in lines[start + 3 :]:
        cells = re.split(r"\s{2,}", line.strip())
        if len(cells) != len(header):
            break
        rows.append(cells)
    return rows


def rows_judged(stdout: str, verdict: str) -> int:
    """How many rows of the printed criteria table have ``verdict`` in their "met" column."""
    return sum(1 for row in table_rows(stdout, "criteria") if row[-1] == verdict)


def number_in(text: str, unit: str) -> float:
    """The number of a figure printed with its unit, e.g. ``number_in("0.192 mm", "mm")``."""
    assert text.endswith(unit), (text, unit)
    return float(text.removesuffix(unit))


def test_the_criteria_give_each_figure_and_bound_in_the_reports_units(
    completed_run: tuple[Result, Path],
) -> None:
    result, out = completed_run
    metrics = json.loads((out / "metrics.json").read_text())
    rows = {row[0]: row[1:] for row in table_rows(result.stdout, "criteria")}
    expected = [  # label, figure in its unit, unit, bound
        ("contact force standard deviation", metrics["force"]["std_n"], "N", "≤ 1 N"),
        (
            "mean projected trajectory error",
            1e3 * metrics["trajectory"]["mean_projected_error_m"],
            "mm",
            "≤ 1 mm",
        ),
        (
            "max tilt from the plane under the pad",
            metrics["alignment"]["max_pad_tilt_deg"],
            "°",
            "≤ 3°",
        ),
        ("area covered (soil map)", 100 * metrics["coverage"]["covered_fraction"], "%", "≥ 99.5 %"),
        (
            "force overshoot at contact",
            100 * metrics["transition"]["overshoot_fraction"],
            "%",
            "≤ 10 %",
        ),
    ]
    for label, value, unit, bound in expected:
        shown, shown_bound, _ = rows[label]
        assert number_in(shown, unit) == pytest.approx(value, rel=5e-3), label  # 3 digits
        assert shown_bound == bound


def test_figures_with_no_bound_are_shown_apart_for_information(
    completed_run: tuple[Result, Path],
) -> None:
    result, out = completed_run
    metrics = json.loads((out / "metrics.json").read_text())
    judged = [row[0] for row in table_rows(result.stdout, "criteria")]
    information = dict(table_rows(result.stdout, "for information (not judged)"))
    for key in ("mean_tilt_deg", "max_tilt_deg"):  # the tilt at the pad centre has no bound
        label = CRITERION_LABELS[f"alignment.{key}"]
        assert label not in judged
        assert number_in(information[label], "°") == pytest.approx(
            metrics["alignment"][key], rel=5e-3
        )
    assert "n/a" not in result.stdout


def test_the_wash_line_is_given_as_the_highest_contact_and_its_margin(
    completed_run: tuple[Result, Path],
) -> None:
    result, out = completed_run
    job = json.loads((out / "metrics.json").read_text())["job"]
    height, bound, met = dict((row[0], row[1:]) for row in table_rows(result.stdout, "criteria"))[
        "highest point of the pad in contact (the wash line)"
    ]
    assert number_in(height, "m") == pytest.approx(job["max_contact_height_m"], rel=5e-3)
    assert (bound, met) == (f"≤ {job['wash_line_m']:g} m", "yes")
    margin = dict(table_rows(result.stdout, "for information (not judged)"))[
        "highest contact's margin below the wash line"
    ]
    expected_mm = 1e3 * (job["wash_line_m"] - job["max_contact_height_m"])
    assert number_in(margin, "mm") == pytest.approx(expected_mm, rel=5e-3)


def test_a_criterion_with_no_figure_is_named_as_not_judged(
    completed_run: tuple[Result, Path],
) -> None:
    result, _ = completed_run  # tiny.yaml renders no images
    assert "not judged, no figure: area covered (images)" in result.stdout.splitlines()
    judged = [row[0] for row in table_rows(result.stdout, "criteria")]
    assert "area covered (images)" not in judged


def whole_front_metrics() -> dict[str, Any]:
    """A metrics.json of a whole-front job: every criterion, at widths a real job prints."""
    typical = {"_m": 2.65e-5, "_fraction": 0.99499, "_deg": 0.668, "_n": 0.0216}
    figures: dict[str, float] = {
        path: next(value for end, value in typical.items() if path.endswith(end))
        for path in CRITERION_LABELS
    }
    figures |= {
        "force.setpoint_n": 20.0, "force_sensor.setpoint_n": 20.0, "safety.limit_n": 30.0,
        "force.mean_n": 19.96, "force.max_n": 21.43, "job.patches": 20,
        "job.wash_line_m": 2.0, "job.max_contact_height_m": 1.9903,
    }  # fmt: skip
    tree: dict[str, Any] = {}
    for path, value in figures.items():
        *sections, key = path.split(".")
        node = tree
        for section in sections:
            node = node.setdefault(section, {})
        node[key] = value
    return tree


def test_the_verdict_of_a_whole_front_job_fits_80_columns() -> None:
    metrics = whole_front_metrics()
    criteria = verdict(metrics)
    console = Console(width=80, record=True)
    console.print(criteria_table(criteria))
    console.print(information_table(metrics, criteria))
    lines = console.export_text().splitlines()
    assert max(len(line) for line in lines) <= 80
    for criterion in criteria:  # each label whole on its line: no row wraps
        label = CRITERION_LABELS[criterion.criterion]
        assert any(line.startswith(label + "  ") for line in lines), label


MET = Criterion("force.std_n", 0.2, 1.0, True)
UNMET = Criterion("alignment.max_pad_tilt_deg", 3.4, 3.0, False)
NOT_JUDGED = Criterion("coverage.image_covered_fraction", None, 0.995, None)
EXIT_STATUSES = [  # (status, criteria, a signal came, exit status)
    ("completed", [MET, NOT_JUDGED], False, 0),
    ("completed", [MET, UNMET], False, 3),
    ("completed_with_skips", [MET], False, 4),
    ("completed_with_skips", [MET, UNMET], False, 4),  # a person finishes the strips either way
    ("aborted", [MET], False, 1),
    ("aborted", [MET, UNMET], True, 130),  # e.g. Ctrl-C during a safety stop's retract
    ("completed", [MET], True, 130),  # e.g. Ctrl-C while the report is written
]


@pytest.mark.parametrize(("status", "criteria", "signalled", "expected"), EXIT_STATUSES)
def test_the_exit_status_of_a_trial(
    status: str, criteria: list[Criterion], signalled: bool, expected: int
) -> None:
    assert exit_status(status, criteria, signalled) == expected


def test_the_verdict_line_counts_the_judged_criteria_and_names_the_unmet() -> None:
    line = verdict_line("completed", [MET, UNMET, NOT_JUDGED], interrupted=False)
    assert line == (
        "completed: 1 of 2 criteria met; not met: max tilt from the plane under the pad 3.4° > 3°"
    )


def test_the_verdict_line_tells_an_unmet_figure_from_its_bound() -> None:
    """A coverage of 99.499 % is not shown as 99.5 % against its bound of 99.5 %."""
    close = Criterion("coverage.covered_fraction", 0.99499, 0.995, False)
    line = verdict_line("completed", [close], interrupted=False)
    assert line.endswith("not met: area covered (soil map) 99.499 % < 99.5 %")


# --- signals to a run in its own process ---------------------------------------------------------
SMALL_FRONT = [  # the reduced front of tests/test_job.py: two stations, one patch each
    "prior.width_m=1.0",
    "prior.bottom_m=0.9",
    "surface.wash_line_m=1.3",
    "output.report=false",
    "output.images=false",
]


def start_run(out: Path, overrides: list[str], **popen: Any) -> subprocess.Popen[str]:
    """``cabclean run`` in its own process (``python -m cabclean.cli``), output piped."""
    command = [sys.executable, "-m", "cabclean.cli", "run", "--out", str(out)]
    command += [arg for key in overrides for arg in ("--set", key)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen
    )


def wait_for(ready: Callable[[], bool], process: subprocess.Popen[str], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_whole_front_job_interrupted_in_its_loop_exits_130(
    signum: signal.Signals, tmp_path: Path
) -> None:
    """The job's reason carries its patch ("patch 1 (station S1, ...): interrupted"): still 130."""
    log = tmp_path / "trial.parquet"  # the parts joined, once the job has ended
    part = tmp_path / "parts" / "log-000.parquet.partial"  # the first patch's, while it runs
    process = start_run(tmp_path, SMALL_FRONT)
    wait_for(part.exists, process, timeout_s=120)
    opened_bytes = part.stat().st_size
    wait_for(lambda: part.stat().st_size > opened_bytes, process, timeout_s=60)  # rows logged
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stdout + stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["status"] == "aborted"
    assert metrics["abort_reason"].startswith("patch ")
    assert stop_kind(metrics["abort_reason"]) == "interrupted"
    assert PHASES.index("abort") in set(read_log(log)["phase"].astype(int))  # it retracted
    assert stdout.splitlines()[-1].startswith("interrupted: ")


def ignore_sigint() -> None:
    """What a shell does to a job it starts in the background (``cabclean run ... &``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def processes_with(cache: str) -> list[int]:
    """The processes whose environment names ``cache`` as NUMBA_CACHE_DIR: a run and its
    compiling workers (Linux's /proc)."""
    found = []
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            variables = environ.read_bytes().split(b"\0")
        except OSError:  # another user's, or ended meanwhile
            continue
        if f"NUMBA_CACHE_DIR={cache}".encode() in variables:
            found.append(int(environ.parent.name))
    return found


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_background_run_signalled_while_its_kernels_compile_exits_130(
    signum: signal.Signals, files: Path, tmp_path: Path
) -> None:
    """An empty kernel cache (NUMBA_CACHE_DIR) keeps the run compiling for minutes: the signal
    lands before the loop, and the run stops as soon as the compiler hands back (a kernel's
    machine code is made in one call to LLVM, which took over a minute on a loaded machine),
    its folder saying so. With more than one core the signal lands once a worker compiles
    too (``jit.compile_processes``), and the run leaves none behind."""
    out = tmp_path / "run"
    cache = str(tmp_path / "cache")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONUNBUFFERED="1")
    command = [sys.executable, "-m", "cabclean.cli", "run", str(files / "tiny.yaml")]
    process = subprocess.Popen(
        [*command, "--out", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, preexec_fn=ignore_sigint,
    )  # fmt: skip
    wait_for((out / "config.yaml").exists, process, timeout_s=60)
    if compile_processes() > 1:
        wait_for(lambda: len(processes_with(cache)) > 1, process, timeout_s=60)
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=240)
    assert processes_with(cache) == []
    assert process.returncode == 130, stdout + stderr
    assert not (out / "trial.parquet").exists()  # stopped before the loop
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["status"], metrics["abort_reason"]) == ("aborted", "interrupted")
    assert stderr.splitlines()[-1] == f"interrupted: partial results in {out}"


def test_report_rebuilds_the_page_of_a_saved_run(completed_run: tuple[Result, Path]) -> None:
    _, out = completed_run
    result = invoke("report", out)
    assert result.exit_code == 0, result.output
    assert (out / "report.html").is_file()
    assert "report:" in result.stdout


def test_scene_writes_a_loadable_model(files: Path, tmp_path: Path) -> None:
    path = tmp_path / "scene.xml"
    result = invoke("scene", CONFIGS_DIR / "arm7_plane.yaml", "--out", path)
    assert result.exit_code == 0, result.output
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == 7  # the 7-DoF arm's motors


# --- plan ----------------------------------------------------------------------------------------
def test_plan_writes_its_files_and_the_table(tmp_path: Path) -> None:
    out = tmp_path / "plan"
    result = invoke("plan", "--set", "task.speed_m_s=0.2", "--skip-reach", "--out", out)
    assert result.exit_code == 0, result.output
    assert "plan at 0.2 m/s" in result.stdout
    assert "covered 100.00 %" in result.stdout
    tree = json.loads((out / "plan.json").read_text())
    assert len(tree["stations"]) == 5
    assert tree["covered_fraction"] == 1.0
    assert tree.pop("reach") == []  # not walked
    assert tree.pop("link_clearance") == []
    assert tree.pop("warnings") == []
    assert tree.pop("uncovered") == []  # the default front is covered whole
    assert plan_to_dict(plan_from_dict(tree)) == tree
    assert (out / "plan.png").read_bytes().startswith(b"\x89PNG")
