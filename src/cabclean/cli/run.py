"""``cabclean run``: one trial in the simulator, or on a real UR e-Series arm, judged."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape

from cabclean.cli.common import (
    WEB_INSTALL_HINT,
    ConfigArg,
    OutOption,
    SchedulerOption,
    SetOption,
    assumed_line,
    console,
    default_out,
    exit_interrupted,
    fail,
    invalid_input_exits,
    judge_and_exit,
    load_trial_config,
    simulated_trial,
    where_interrupted,
)
from cabclean.config import ConfigError, TrialConfig
from cabclean.signals import StopRequests, stop_requests

if TYPE_CHECKING:
    from cabclean.run_files import TrialResult as RunResult


def run(
    config: ConfigArg = None,
    overrides: SetOption = None,
    out: OutOption = None,
    robot: Annotated[
        str | None,
        typer.Option(
            "--robot",
            metavar="ur://HOST",
            help="Run on a real UR e-Series arm over RTDE instead of the simulator (the 'ur' "
            "extra; task.scope: patch, or front with --rail; not yet run on a real arm by this "
            "project).",
            show_default=False,
        ),
    ] = None,
    confirm: Annotated[
        bool,
        typer.Option("--confirm-real-robot", help="Required with --robot: this moves a real arm."),
    ] = False,
    rail: Annotated[
        str | None,
        typer.Option(
            "--rail",
            metavar="NAME_OR_URL",
            help="With --robot: the rail driver the base rides for task.scope: front. No rail "
            "driver is implemented yet: every value is refused.",
            show_default=False,
        ),
    ] = None,
    resume: Annotated[
        Path | None,
        typer.Option(
            "--resume",
            metavar="RUN_DIR",
            help="Go on with the whole-front job (task.scope: front) in RUN_DIR, stopped by "
            "anything (Ctrl-C, SIGKILL, a safety stop), from the first patch not finished, with "
            "RUN_DIR's own config.yaml: a CONFIG or --set that changes it is refused.",
            show_default=False,
        ),
    ] = None,
    web: Annotated[
        bool,
        typer.Option(
            "--web",
            help="Stream the running trial to a 3-D view in the browser (the 'web' extra): the "
            "arm, the path so far and the force, about 30 frames a second.",
        ),
    ] = False,
    host: Annotated[
        str,
        typer.Option("--host", help="With --web: the address to listen on (0.0.0.0: any)."),
    ] = "127.0.0.1",
    port: Annotated[
        int,
        typer.Option("--port", help="With --web: the port (the next free one if taken; 0: any)."),
    ] = 8080,
    scheduler: SchedulerOption = None,
) -> None:
    """Run one cleaning trial and judge it by the paper's criteria.

    Writes metrics.json, the resolved config.yaml, trial.parquet and (unless output.report is
    false) report.html into the output folder. The last line says the verdict, e.g.
    "completed: 16 of 16 criteria met". Exit status: 0 completed, every judged bound met; 3
    completed, some judged bound not met (the last line names them); 4 completed with skips,
    some strip left after a stop it recovered from (task.recovery; metrics.json's skipped lists
    them); 1 aborted by a safety stop (metrics.json gives the reason); 2 invalid input; 130
    interrupted by Ctrl-C or SIGTERM at any moment, loading included (the arm retracts and
    metrics.json is still written; a second stops at once). A whole-front job checkpoints as
    each patch begins; --resume RUN_DIR goes on from there and writes the files of a job that
    was never stopped. With sim.station_processes above 1 its stations run apart, in that many
    processes, or with --scheduler as tasks of a Dask cluster.
    """
    with stop_requests() as requests:  # first: a background run's Ctrl-C counts while loading
        if resume is not None:
            for given, name in ((out, "--out"), (robot, "--robot"), (rail, "--rail")):
                if given is not None:
                    raise typer.BadParameter(
                        f"--resume writes into RUN_DIR, in the simulator: no {name}",
                        param_hint=name,
                    )
            simulated_trial(config, overrides, resume, False, requests, resume=True)
            return
        if robot is not None:
            out = out or default_out("robot-")
            _real_trial(config, overrides, out, robot, confirm, requests, rail)
            return
        if rail is not None:
            raise typer.BadParameter(
                "--rail drives a real rail: it needs --robot", param_hint="--rail"
            )
        if not web:
            simulated_trial(
                config, overrides, out or default_out(), False, requests, scheduler=scheduler
            )
            return
        try:
            from cabclean.web.live import LiveServer
        except ImportError:
            fail(WEB_INSTALL_HINT)
        live = LiveServer(host, port)
        console.print(escape(f"web: the trial live at {live.url}"), soft_wrap=True)
        try:
            simulated_trial(
                config, overrides, out or default_out(), False, requests, live=live.view
            )
        finally:
            live.stop()


def _real_trial(
    config_path: Path | None,
    overrides: list[str] | None,
    out: Path,
    robot: str,
    confirm: bool,
    requests: StopRequests,
    rail: str | None,
) -> None:
    """The job on a real arm: refused without --confirm-real-robot, which the limits justify."""
    try:
        with invalid_input_exits():
            result = _checked_real_run(config_path, overrides, out, robot, confirm, rail)
        judge_and_exit(result, requests)
    except KeyboardInterrupt:
        exit_interrupted(where_interrupted(out))


def _checked_real_run(
    config_path: Path | None, overrides: list[str] | None, out: Path, robot: str, confirm: bool,
    rail: str | None,
) -> RunResult:  # fmt: skip
    """Check the configuration and the confirmation, print the limits, run on the arm."""
    config = load_trial_config(config_path, overrides or [])
    host = robot.removeprefix("ur://")
    if not robot.startswith("ur://") or not host:
        raise ConfigError(f"--robot {robot}: expected ur://HOST (a UR e-Series arm)")
    safety = config.safety
    limits = (
        f"force limit {safety.force_limit_factor * config.task.force_n:.1f} N, sideways "
        f"{safety.sideways_limit_factor * config.task.force_n:.1f} N, joint speed "
        f"{config.robot.max_joint_speed_rad_s} rad/s, torques at most "
        f"{safety.torque_limit_fraction:.0%} of the joints', control at "
        f"{config.control.rate_hz:g} Hz"
    )
    if not confirm:
        raise ConfigError(
            f"--robot: this moves a real arm; the limits in force: {limits}; run again with "
            "--confirm-real-robot"
        )
    console.print(f"limits in force: {limits}")
    console.print(assumed_line(config), soft_wrap=True)
    return _run_real(config, host, out, rail)


def _run_real(config: TrialConfig, host: str, out: Path, rail: str | None) -> RunResult:
    """Connect to the rail (``--rail``), if any, and the arm at ``host``, and run the job on
    them (``hardware.run_on_robot``); a job the rail cannot run is refused before either."""
    import time

    import numpy as np

    from cabclean.arm.model import MujocoArmModel
    from cabclean.control.tool import ToolModel
    from cabclean.drivers.rail import connect_rail
    from cabclean.drivers.ur import BuiltinFT, RTDEPacer, URArm, URConfig, URStopError, connect
    from cabclean.hardware import check_rail, run_on_robot

    if config.robot.base_pos_m == "auto":
        raise ConfigError("robot.base_pos_m: auto places a simulated base; give the real one's")
    rail_driver = None if rail is None else connect_rail(rail)
    check_rail(config, rail_driver)
    try:
        receive, control = connect(host, config.control.rate_hz)
    except URStopError as exc:
        raise ConfigError(str(exc)) from exc
    model = MujocoArmModel(config, np.array(config.robot.base_pos_m))
    reading = BuiltinFT(
        receive, model, ToolModel.from_config(config.tool), config.robot.base_yaw_deg
    )
    arm = URArm(receive, control, model, URConfig(), reading, time.perf_counter)
    return run_on_robot(config, arm, RTDEPacer(control), out, rail_driver)
