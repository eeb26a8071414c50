"""What the commands share: the Typer app, configuration loading, options, exit statuses.

Paths in a configuration (``robot.mjcf``, ``surface.file``, ``prior.touch_map``,
``prior.scan``) are resolved before the trial: a
relative path written in a YAML file is relative to that file's folder; one given with ``--set``
or ``--grid`` is relative to the current directory; ``robot.mjcf: builtin:NAME`` names a model
shipped with cabclean (``builtin:ur10e``, ``builtin:arm7``). The resolved configuration (saved as
the run's ``config.yaml``) holds absolute paths, and every path given must name an existing file
(``prior.touch_map`` may name the run folder that holds ``touch_map.npz``).

One trial judged (``run``, ``view``) prints the judged criteria, then apart the figures shown
for information (no bound) and the criteria it has no figure for, a status line and a verdict
line, in the report's units (``cabclean.readable``), and exits with the status the outcome calls
for (``exit_status``). The tables fit an 80-column terminal (``compact_table``).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer
from rich import box
from rich.console import Console, JustifyMethod
from rich.markup import escape
from rich.table import Table

import cabclean
import cabclean.arm
from cabclean.config import ConfigError, TrialConfig, load_config, parse_override
from cabclean.readable import readable, readable_pair
from cabclean.run_files import CONFIG_FILE, TOUCH_MAP_FILE
from cabclean.signals import StopRequests

if TYPE_CHECKING:
    from cabclean.metrics.verdict import Criterion
    from cabclean.run_files import TrialResult as RunResult
    from cabclean.sim.trial import LiveView

WEB_INSTALL_HINT = "the web view needs viser: pip install 'cabclean[web]' (or pip install viser)"

PATH_KEYS = ("robot.mjcf", "surface.file", "prior.touch_map", "prior.scan")
BUILTIN_PREFIX = "builtin:"
ROBOTS_DIR = Path(cabclean.arm.__file__).parent / "robots"
EXIT_COMPLETED = 0  # every judged bound met
EXIT_ABORTED = 1
EXIT_INVALID = 2
EXIT_BOUNDS_NOT_MET = 3  # completed, some judged bound not met
EXIT_COMPLETED_WITH_SKIPS = 4  # every patch done, some strip skipped after a stop (issue 32)
EXIT_INTERRUPTED = 130  # Ctrl-C or SIGTERM, whenever it came

app = typer.Typer(
    name="cabclean",
    help="Simulate a force-controlled arm cleaning a train cab front, and judge each trial.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)
console = Console()


def _print_version(asked: bool) -> None:
    if asked:
        typer.echo(f"cabclean {cabclean.__version__}")
        raise typer.Exit(EXIT_COMPLETED)


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """The options of ``cabclean`` itself, before any command (the app's help is its own)."""


# --- configuration -----------------------------------------------------------------------------
def builtin_robots() -> list[str]:
    """Names of the arm models shipped with cabclean (``robot.mjcf: builtin:NAME``)."""
    return sorted(path.stem for path in ROBOTS_DIR.glob("*.xml"))


def resolve_path(key: str, value: Path, base_dir: Path) -> Path:
    """The absolute path of one path-valued key; ConfigError naming the key if it is no file."""
    text = str(value)
    if key == "robot.mjcf" and text.startswith(BUILTIN_PREFIX):
        name = text.removeprefix(BUILTIN_PREFIX)
        if name not in builtin_robots():
            known = ", ".join(BUILTIN_PREFIX + robot for robot in builtin_robots())
            raise ConfigError(f"{key}: no built-in arm '{name}' (built-in: {known})")
        return ROBOTS_DIR / f"{name}.xml"
    path = (base_dir / value.expanduser()).absolute()
    try:
        if key == "prior.touch_map" and path.is_dir():
            path = path / TOUCH_MAP_FILE  # a run folder names its map
        is_file = path.is_file()
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        raise ConfigError(f"{key}: unusable path ({exc})") from exc
    if not is_file:
        raise ConfigError(f"{key}: no such file {path}")
    return path


def _is_overridden(key: str, overrides: list[str]) -> bool:
    """Whether a ``--set`` sets ``key`` itself or a section that holds it."""
    given = [parse_override(text)[0] for text in overrides]
    return any(key == other or key.startswith(other + ".") for other in given)


def resolve_paths(config: TrialConfig, file_dir: Path | None, overrides: list[str]) -> TrialConfig:
    """Make the configuration's paths absolute (see the module docstring for the rule).

    ``file_dir`` is the folder of the YAML file the configuration came from (None: no file).
    """
    for key in PATH_KEYS:
        section_name, field = key.split(".")
        section = getattr(config, section_name)
        value = getattr(section, field)
        if value is None:
            continue
        base_dir = Path.cwd() if file_dir is None or _is_overridden(key, overrides) else file_dir
        section = section.model_copy(update={field: resolve_path(key, value, base_dir)})
        config = config.model_copy(update={section_name: section})
    return config


def load_trial_config(path: Path | None, overrides: list[str]) -> TrialConfig:
    """Read, override, validate and resolve a trial configuration; ConfigError for bad input."""
    config = load_config(path, overrides)
    return resolve_paths(config, None if path is None else Path(path).parent, overrides)


def resumed_config(run_dir: Path, path: Path | None, overrides: list[str]) -> TrialConfig:
    """The configuration ``--resume run_dir`` goes on with: the folder's own ``config.yaml``.
    ConfigError if the folder holds no whole-front job, if ``path`` (else that file) with
    ``overrides`` differs from it (naming the keys that differ), or if it has no checkpoint."""
    from cabclean.sim.checkpoint import resumable_checkpoint

    saved = Path(run_dir) / CONFIG_FILE
    if not saved.is_file():
        raise ConfigError(f"--resume {run_dir}: not a run folder (no {CONFIG_FILE})")
    config = load_trial_config(saved, [])
    if config.task.scope != "front":
        raise ConfigError(
            f"--resume {run_dir}: a single patch's run (task.scope: {config.task.scope}); only a "
            "whole-front job (task.scope: front) resumes"
        )
    given = _leaves(load_trial_config(path or saved, overrides).model_dump(mode="json"))
    own = _leaves(config.model_dump(mode="json"))
    changed = sorted(key for key in own.keys() | given.keys() if own.get(key) != given.get(key))
    if changed:
        raise ConfigError(
            f"--resume {run_dir}: the configuration differs from its {CONFIG_FILE} in "
            f"{', '.join(changed)} (a job resumes with its own)"
        )
    resumable_checkpoint(run_dir)
    return config


def _leaves(section: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A configuration's values by dotted key (``task.force_n``)."""
    leaves: dict[str, Any] = {}
    for name, value in section.items():
        if isinstance(value, dict):
            leaves.update(_leaves(value, f"{prefix}{name}."))
        else:
            leaves[prefix + name] = value
    return leaves


def with_overrides(path: Path | None, overrides: list[str], extra: list[str]) -> TrialConfig:
    """The configuration of one sweep combination: the file, then --set, then the grid values."""
    return load_trial_config(path, [*overrides, *extra])


# --- errors and exit statuses --------------------------------------------------------------------
def _input_errors() -> tuple[type[Exception], ...]:
    """The exceptions that mean invalid input: a bad configuration, arm, surface or placement."""
    from cabclean.arm.mjcf import ArmModelError
    from cabclean.arm.placement import PlacementError
    from cabclean.sim.surfaces import SurfaceError

    return (ConfigError, ArmModelError, SurfaceError, PlacementError)


def fail(message: str) -> NoReturn:
    """One line on stderr, exit status 2."""
    typer.echo(f"error: {' '.join(message.split())}", err=True)
    raise typer.Exit(EXIT_INVALID)


@contextmanager
def invalid_input_exits() -> Iterator[None]:
    """Turn invalid input into exit status 2 and one line on stderr, never a traceback."""
    try:
        yield
    except _input_errors() as exc:
        fail(str(exc))


def exit_interrupted(message: str) -> NoReturn:
    """One line on stderr, exit status 130."""
    typer.echo(f"interrupted: {message}", err=True)
    raise typer.Exit(EXIT_INTERRUPTED)


def where_interrupted(out: Path) -> str:
    """What a run stopped at once by a signal left (``runner.run_trial``)."""
    if out.is_dir():
        return f"partial results in {out}"
    return "nothing written (the run folder was not made yet)"


def default_out(prefix: str = "") -> Path:
    return Path("runs") / f"{prefix}{datetime.now():%Y%m%d-%H%M%S}"


# --- options shared by the commands --------------------------------------------------------------
ConfigArg = Annotated[
    Path | None,
    typer.Argument(
        metavar="CONFIG",
        help="YAML trial configuration (only the keys that differ from the defaults); "
        "omitted: the default trial, the built-in UR10e on the simulated cab front.",
        show_default=False,
    ),
]
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY.PATH=VALUE",
        help="Override one configuration key, e.g. --set task.force_n=25 (the value is read as "
        "YAML; a relative path is relative to the current directory). Repeatable.",
        show_default=False,
    ),
]
OutOption = Annotated[
    Path | None,
    typer.Option(
        "--out",
        help="Folder for the run's files (created if needed); default runs/<timestamp>.",
        show_default=False,
    ),
]
SchedulerOption = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="Run the trials on this Dask cluster (needs the 'cluster' extra of cabclean); its "
        "workers must see the output folder and model files at the same paths.",
        show_default=False,
    ),
]


# --- one trial, judged ---------------------------------------------------------------------------
INFORMATION = {  # figures shown beside the verdict, not judged
    "force.mean_n": "mean contact force",
    "force.max_n": "max contact force",
}
WASH_LINE_MARGIN = "highest contact's margin below the wash line"


def compact_table(title: str, headers: Sequence[str], text: Sequence[str] = ()) -> Table:
    """A table narrow enough for an 80-column terminal: a rule under the header, no frame, two
    spaces between columns. The first column and the ``text`` ones read from the left and may
    wrap; figures read from the right and never wrap, so neither do their headers."""
    table = Table(
        title=title, box=box.SIMPLE_HEAD, show_edge=False, padding=(0, 1, 0, 0),
        caption_justify="left",
    )  # fmt: skip
    for index, header in enumerate(headers):
        is_text = index == 0 or header in text
        justify: JustifyMethod = "left" if is_text else "right"
        table.add_column(header, justify=justify, no_wrap=not is_text, overflow="fold")
    return table


def short_keys(keys: Sequence[str]) -> list[str]:
    """Column headers for configuration keys: the last part of each (``task.force_n``:
    ``force_n``) unless two keys share it, then the keys in full."""
    last = [key.rsplit(".", 1)[-1] for key in keys]
    return last if len(set(last)) == len(last) else list(keys)


def criteria_table(criteria: Sequence[Criterion]) -> Table:
    """The judged criteria of Sec. 4 (``verdict.verdict``): value, bound, met, in their units."""
    from cabclean.metrics.verdict import AT_LEAST, CRITERION_LABELS

    table = compact_table("criteria", ("criterion", "value", "bound", "met"))
    for criterion in criteria:
        if criterion.passed is None:
            continue
        value, bound = readable_pair(criterion.criterion, criterion.value, criterion.bound)
        sense = "≥" if criterion.criterion in AT_LEAST else "≤"
        met = "[green]yes" if criterion.passed else "[red]no"
        table.add_row(CRITERION_LABELS[criterion.criterion], value, f"{sense} {bound}", met)
    return table


def information_table(metrics: dict[str, Any], criteria: Sequence[Criterion]) -> Table:
    """Figures shown for information: those with no bound (the tilt at the pad centre), the
    contact force, and how far below the wash line the pad's highest contact stayed."""
    from cabclean.metrics.verdict import CRITERION_LABELS, figure

    table = compact_table("for information (not judged)", ("figure", "value"))
    for criterion in criteria:
        if criterion.bound is None and criterion.value is not None:
            label = CRITERION_LABELS[criterion.criterion]
            table.add_row(label, readable(criterion.criterion, criterion.value))
    for path, label in INFORMATION.items():
        table.add_row(label, readable(path, figure(metrics, path)))
    height_m = figure(metrics, "job.max_contact_height_m")
    wash_line_m = figure(metrics, "job.wash_line_m")
    if height_m is not None and wash_line_m is not None:
        table.add_row(WASH_LINE_MARGIN, readable("margin_m", wash_line_m - height_m))
    return table


TIME_PHASES = {  # the job's robot time by phase (``metrics.job.time_split_s``)
    "sweep_s": "passes",
    "turn_s": "turns between passes",
    "transition_s": "transitions",
    "move_s": "free moves",
    "rail_s": "rail moves",
    "total_s": "whole job",
}


def time_table(metrics: dict[str, Any]) -> Table | None:
    """The job's robot time by phase, measured against the planner's estimate (None: the log
    has no estimate)."""
    job = metrics.get("job") or {}
    estimate, over = job.get("time_estimate"), job.get("time_over_estimate_s")
    if not estimate or not over:
        return None
    times = job["time"]
    table = compact_table("robot time", ("phase", "measured", "planned", "over"))
    for key, label in TIME_PHASES.items():
        if key in estimate:
            table.add_row(
                label, *(readable("sim_time_s", value) for value in (times[key], estimate[key])),
                f"{over[key]:+.1f} s",
            )  # fmt: skip
    return table


def missing_line(criteria: Sequence[Criterion]) -> str | None:
    """The criteria not judged because the trial has no figure for them (e.g. images off)."""
    from cabclean.metrics.verdict import CRITERION_LABELS, SHOWN_NOT_JUDGED

    missing = [
        CRITERION_LABELS[c.criterion]
        for c in criteria
        if c.value is None and c.criterion not in SHOWN_NOT_JUDGED
    ]
    return f"not judged, no figure: {', '.join(missing)}" if missing else None


def _status_line(
    status: str, abort_reason: str | None, metrics: dict[str, Any], out_dir: Path
) -> str:
    reason = f" ({escape(abort_reason)})" if abort_reason else ""
    timing = metrics.get("timing", {})
    sim_s = readable("sim_time_s", timing.get("sim_time_s"))
    wall_s = readable("wall_time_s", timing.get("wall_time_s"))
    where = escape(str(out_dir))
    job = metrics.get("job") or {}
    planned_s = (job.get("time_estimate") or {}).get("total_s")
    if planned_s is not None:
        sim_s += f" (planned {readable('sim_time_s', planned_s)})"
    done = ""
    if (job.get("patches") or 1) > 1:
        rate = readable("area_rate_m2_per_min", job.get("area_rate_m2_per_min"))
        done = (
            f"; {job['patches_completed']} of {job['patches']} patches from {job['stations']} "
            f"stations, {rate}"
        )
    recoveries = (metrics.get("recoveries") or {}).get("count")
    if recoveries:
        skipped = metrics["skipped"]
        done += (
            f"; {recoveries} stops recovered from, {skipped['count']} stretches skipped "
            f"({skipped['area_m2'] * 1e4:.0f} cm², listed in metrics.json)"
        )
    return f"status: [bold]{status}[/bold]{reason}{done}; sim {sim_s}, wall {wall_s}; in {where}"


def assumed_line(config: TrialConfig) -> str:
    """The run's line saying what the robot assumes of the surface before it touches it."""
    from cabclean.prior import assumed_surface

    return escape(f"the robot assumes {assumed_surface(config)}")


def exit_status(status: str, criteria: Sequence[Criterion], interrupted: bool) -> int:
    """A trial's exit status: 130 after Ctrl-C or SIGTERM (whatever the trial's own outcome:
    a signal during a safety stop's retract, or after the loop ended, is still one), 1 aborted,
    4 completed with skips (whatever the bounds: a person must finish the strips), 3 completed
    with a judged bound not met, 0 completed with every one met."""
    if interrupted:
        return EXIT_INTERRUPTED
    if status == "completed_with_skips":
        return EXIT_COMPLETED_WITH_SKIPS
    if status != "completed":
        return EXIT_ABORTED
    if any(criterion.passed is False for criterion in criteria):
        return EXIT_BOUNDS_NOT_MET
    return EXIT_COMPLETED


def verdict_line(status: str, criteria: Sequence[Criterion], interrupted: bool) -> str:
    """The run's last line: how it ended (``completed``, ``aborted`` or ``interrupted``), how many
    judged criteria it met, and which it did not, with their values and bounds."""
    from cabclean.metrics.verdict import AT_LEAST, CRITERION_LABELS

    judged = [criterion for criterion in criteria if criterion.passed is not None]
    unmet = [criterion for criterion in judged if not criterion.passed]
    outcome = "interrupted" if interrupted else status
    line = f"{outcome}: {len(judged) - len(unmet)} of {len(judged)} criteria met"
    if not unmet:
        return line
    named = []
    for criterion in unmet:
        sense = "<" if criterion.criterion in AT_LEAST else ">"
        value, bound = readable_pair(criterion.criterion, criterion.value, criterion.bound)
        named.append(f"{CRITERION_LABELS[criterion.criterion]} {value} {sense} {bound}")
    return f"{line}; not met: {', '.join(named)}"


def judge_and_exit(result: RunResult, requests: StopRequests) -> None:
    """Print the criteria table, the status line and the verdict line; exit with the status."""
    from cabclean.metrics.verdict import verdict

    criteria = verdict(result.metrics)
    interrupted = requests.count > 0
    console.print(criteria_table(criteria))
    console.print(information_table(result.metrics, criteria))
    times = time_table(result.metrics)
    if times is not None:
        console.print(times)
    missing = missing_line(criteria)
    if missing is not None:
        console.print(escape(missing))
    console.print(_status_line(result.status, result.abort_reason, result.metrics, result.out_dir))
    console.print(escape(verdict_line(result.status, criteria, interrupted)), soft_wrap=True)
    status = exit_status(result.status, criteria, interrupted)
    if status != EXIT_COMPLETED:
        raise typer.Exit(status)


def simulated_trial(
    config_path: Path | None,
    overrides: list[str] | None,
    out: Path,
    viewer: bool,
    requests: StopRequests,
    resume: bool = False,
    live: LiveView | None = None,
    scheduler: str | None = None,
) -> None:
    """Run one trial, print its verdict, and exit with the status the outcome calls for;
    with ``resume``, go on with the whole-front job stopped in ``out`` (``resumed_config``);
    ``live``: a view the loop writes snapshots into (``cabclean run --web``); ``scheduler``:
    the Dask cluster a job's stations run apart on (``sim.station_processes``)."""
    from cabclean.runner import run_trial

    try:
        with invalid_input_exits():
            if resume:
                config = resumed_config(out, config_path, overrides or [])
            else:
                config = load_trial_config(config_path, overrides or [])
            if viewer:
                _check_display()
            console.print(assumed_line(config), soft_wrap=True)
            if not resume and config.safety.link_clearance_m is not None:
                print_warnings(link_clearance_warnings(config))
            result = run_trial(
                config, out, progress=True, viewer=viewer, resume=resume, live=live,
                scheduler=scheduler,
            )  # fmt: skip
        judge_and_exit(result, requests)
    except KeyboardInterrupt:
        exit_interrupted(where_interrupted(out))


def link_clearance_warnings(config: TrialConfig) -> list[str]:
    """The whole front's plan walked on the arm, each patch on the branch the run takes
    (``arm.branches``), and a line for each station and row where a link still comes within
    ``safety.link_clearance_m`` (3 cm if null) of the prior's shape; none for a single patch."""
    from cabclean.arm.branches import plan_branches
    from cabclean.arm.clearance import LINK_CLEARANCE_M, clearance_warning
    from cabclean.planning.felt_prior import planned_front
    from cabclean.planning.job import front_plan

    if config.task.scope != "front":
        return []
    within_m = config.safety.link_clearance_m
    within_m = LINK_CLEARANCE_M if within_m is None else within_m
    front = planned_front(config)
    plan = front_plan(config, front)
    with console.status(f"walking the rasters of {len(plan.patches)} patches for link clearance"):
        links = plan_branches(config, plan, front, within_m).links
    return [line for link in links if (line := clearance_warning(link, within_m)) is not None]


def print_warnings(lines: Sequence[str]) -> None:
    """Each line as a warning."""
    for line in lines:
        console.print(f"[yellow]warning:[/yellow] {escape(line)}", soft_wrap=True)


def _check_display() -> None:
    """On Linux the viewer needs X11 or Wayland; without one MuJoCo would end the process."""
    has_display = any(os.environ.get(name) for name in ("DISPLAY", "WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and not has_display:
        raise ConfigError("view: no display (DISPLAY is not set); cabclean run needs none")
