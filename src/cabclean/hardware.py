"""A job on a real arm: the simulator's software stack, log and metrics, without the world.

``run_on_robot`` drives ``CleaningStack`` with a real robot's signals (``drivers/``) at the
robot's own rate and writes the run folder as ``cabclean run`` does: ``config.yaml``,
``trial.parquet`` (``meta.ground_truth`` false, the truth columns NaN) and ``metrics.json``,
whose figures that need ground truth are listed as missing. Before anything moves it checks,
with no torque sent, that the readings are finite and the arm at rest; it zeroes the F/T sensor;
and it refuses a start pose too far from the patch's approach start. Ctrl-C and SIGTERM stop it
with a retract, as in simulation; the driver's watchdog stops the arm on a late cycle, and the
controller's (armed by the first cycle, after the kernels' warm-up) on a hung or killed process.
A torque the driver clips further counts as saturated for the stack's next step, and the log
records the torque the arm was given.

A single patch runs from a fixed base. The whole front (``task.scope: front``) needs a rail
driver (``cabclean.rail.Rail``), sequenced as in simulation: each cycle the stack gets the
rail's measured coordinate, the arm's model has its base where the rail says (its dynamics are
in the world frame), and a new target the stack asks for is sent to the rail. The rail must be
at rest at the first station before the start; whatever ends the loop stops it after the arm.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from cabclean.config import ConfigError, TrialConfig, dump_config
from cabclean.control.hybrid import ControlOutput
from cabclean.control.tool import ToolModel
from cabclean.drivers.ur import URStopError
from cabclean.jit import warm_up
from cabclean.job import JobPlan
from cabclean.log import LogWriter, log_columns
from cabclean.metrics.recovery import add_recoveries
from cabclean.metrics.score import metrics_before_the_loop, score_run_dir, write_metrics
from cabclean.planning.job import plan_job
from cabclean.planning.supervisor import ArmLimits
from cabclean.rail import Rail, RailLine, base_position_m
from cabclean.robot import Robot
from cabclean.run_files import CONFIG_FILE, LOG_FILE, TrialResult
from cabclean.signals import StopRequests, stop_requests
from cabclean.stack import (
    RAIL_IN_POSITION_M,
    CleaningStack,
    LogRows,
    control_period_s,
    log_meta,
)
from cabclean.stop_reasons import INTERRUPTED

AT_REST_CYCLES = 250  # read this many cycles with no torque before anything moves (0.5 s)
AT_REST_RAD_S = 0.01  # the arm counts as at rest below this joint speed
MAX_START_DISTANCE_M = 0.30  # the first free move may be at most this long
DRIVER_STOP = "driver stop: "  # the abort reason's prefix when the driver stopped the arm


class CycledRobot(Robot, Protocol):
    """A real robot: the ``Robot`` protocol, a cycle to start, a sensor to zero, a way to stop."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    def start_cycle(self) -> None: ...

    def zero_sensor(self) -> None: ...

    def stop(self, reason: str) -> None: ...  # stops the arm and raises URStopError

    def move_base(self, base_pos_m: np.ndarray) -> None: ...  # the model's base, on a rail

    def end(self) -> None: ...  # the job is done: hand the arm back to the controller

    @property
    def saturated(self) -> bool: ...  # the driver clipped the last torque to its own limits

    @property
    def applied_torque_nm(self) -> np.ndarray: ...  # that torque as the arm got it


class Pacer(Protocol):
    """Keeps the loop at the control rate (``initPeriod`` / ``waitPeriod`` on a UR arm)."""

    def start(self) -> object: ...

    def wait(self, token: object) -> None: ...


def check_at_rest(robot: CycledRobot, pacer: Pacer, cycles: int = AT_REST_CYCLES) -> np.ndarray:
    """Read ``cycles`` cycles with no torque sent; the joint angles, or ConfigError if moving."""
    q_rad = np.zeros(robot.n_joints)
    for _ in range(cycles):
        token = pacer.start()
        robot.start_cycle()
        state = robot.state()  # the driver stops on a reading that is not finite
        speed = float(np.max(np.abs(state.qdot_rad_s)))
        if speed > AT_REST_RAD_S:
            raise ConfigError(
                f"--robot: the arm moves ({speed:.3f} rad/s) before the start; it must be at rest"
            )
        q_rad = state.q_rad
        pacer.wait(token)
    return q_rad


class _RailedBase:
    """The rail under the arm's base: its driver, its line (``robot.rail``) and the last
    target sent."""

    def __init__(self, rail: Rail, line: RailLine, target_m: float) -> None:
        self.rail, self.line, self.target_m = rail, line, target_m

    def carry(self, robot: CycledRobot) -> float:
        """The rail's coordinate now, the arm's model carried there (``base_position_m``)."""
        s_m = self.rail.position_m()
        robot.move_base(base_position_m(self.line, s_m))
        return s_m

    def send(self, target_m: float | None) -> None:
        """Send a target the stack asks for, once (None: none asked)."""
        if target_m is not None and target_m != self.target_m:
            self.rail.move_to(target_m)
            self.target_m = target_m


def check_rail(config: TrialConfig, rail: Rail | None) -> None:
    """The whole front needs a rail and a single patch takes none (ConfigError saying so)."""
    if config.task.scope == "front" and rail is None:
        raise ConfigError(
            "task.scope: front: the whole front rides a rail between stations, and there is no "
            "rail driver; set task.scope: patch to clean one patch from a fixed base"
        )
    if config.task.scope == "patch" and rail is not None:
        raise ConfigError(
            "--rail: task.scope: patch runs from a fixed base; drop the rail, or set "
            "task.scope: front"
        )


def run_on_robot(
    config: TrialConfig,
    robot: CycledRobot,
    pacer: Pacer,
    out_dir: Path,
    rail: Rail | None = None,
) -> TrialResult:
    """Clean ``task.scope``'s job with ``robot``, the whole front's with its base on ``rail``
    (see the module docstring); the run folder's result.

    Ctrl-C or SIGTERM before the loop (no torque sent yet) stops at once with a ``metrics.json``
    of status ``aborted``, reason ``interrupted``; in the loop, the first retracts.
    """
    check_rail(config, rail)
    out_dir = Path(out_dir)
    with stop_requests() as requests:
        try:
            config, job = plan_job(config)
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / CONFIG_FILE).write_text(dump_config(config))
            base = None if rail is None else _rail_at_start(config, job, rail, robot)
            stack, jit_warmup_s, start_s = _start(config, job, robot, pacer)
            held = requests.hold()  # from here the loop answers the first signal
        except KeyboardInterrupt:
            if out_dir.is_dir():
                write_metrics(out_dir, metrics_before_the_loop(INTERRUPTED))
            raise
        try:
            error = _loop(config, job, stack, robot, pacer, requests, out_dir, base)
            reason = error or stack.abort_reason
            status = stack.status(reason)
            wall_s = time.perf_counter() - start_s
            metrics = _scored(out_dir, stack, status, reason, wall_s, jit_warmup_s)
            write_metrics(out_dir, metrics)
        finally:
            requests.held = held
    return TrialResult(status, reason, metrics, out_dir)


def _rail_at_start(
    config: TrialConfig, job: JobPlan, rail: Rail, robot: CycledRobot
) -> _RailedBase:
    """Check the rail at rest at the first station (within ``RAIL_IN_POSITION_M``, as the stack
    counts a station reached, or ConfigError) and carry the arm's model there."""
    line, station_m = config.robot.rail, job.patches[0].rail_position_m
    assert line is not None and station_m is not None, "a job on a rail has stations on it"
    if not rail.in_position():
        raise ConfigError("--rail: the rail is moving before the start; it must be at rest")
    s_m = rail.position_m()
    if not abs(s_m - station_m) <= RAIL_IN_POSITION_M:
        raise ConfigError(
            f"--rail: the rail is at {s_m:.4f} m, and the job starts at its first station, "
            f"{station_m:.4f} m: move the rail there first"
        )
    base = _RailedBase(rail, line, station_m)
    base.carry(robot)
    return base


def _start(
    config: TrialConfig, job: JobPlan, robot: CycledRobot, pacer: Pacer
) -> tuple[CleaningStack, float, float]:
    """Load the kernels, check the arm at rest, zero the sensor and build the stack: the stack,
    the kernels' warm-up and the moment the run started (``time.perf_counter``)."""
    # The kernels first: from the at-rest check on, the driver's watchdog wants a cycle every
    # control period, and a cold cache takes about 17 s to compile.
    jit_warmup_s = warm_up()
    start_s = time.perf_counter()
    start_q_rad = check_at_rest(robot, pacer)
    robot.zero_sensor()
    stack = CleaningStack(
        job, task=config.task, control=config.control, safety=config.safety,
        tool=ToolModel.from_config(config.tool),
        arm=ArmLimits(robot.joint_names, config.robot.max_joint_speed_rad_s),
        torque_limit_nm=robot.torque_limit_nm, joint_range_rad=robot.joint_range_rad,
        start_q_rad=start_q_rad, dt_s=control_period_s(config),
    )  # fmt: skip
    state = robot.state()
    p_0S = stack.controller.contact_kinematics(state, robot.dynamics(), 0.0).p_0
    distance_m = float(np.linalg.norm(stack.supervisor.p_start_0 - p_0S))
    if distance_m > MAX_START_DISTANCE_M:
        raise ConfigError(
            f"--robot: the pad is {distance_m:.2f} m from the patch's approach start (at most "
            f"{MAX_START_DISTANCE_M} m): move the arm near its start pose first"
        )
    return stack, jit_warmup_s, start_s


def _loop(
    config: TrialConfig,
    job: JobPlan,
    stack: CleaningStack,
    robot: CycledRobot,
    pacer: Pacer,
    requests: StopRequests,
    out_dir: Path,
    base: _RailedBase | None,
) -> str | None:
    """Run the stack on the arm until it finishes, logging every cycle; the driver's stop, if
    it stopped the arm. Anything else that ends the loop stops the arm, leaves ``metrics.json``
    (status ``aborted``) and propagates. With the base on a rail, the stack gets the rail's
    coordinate and the rail its targets; whatever ends the loop stops the rail after the arm."""
    meta = log_meta(config, job, robot.joint_names, ground_truth=False)
    # Written in the log's thread: a block written in the loop (3-5 ms, the first 26 ms) makes
    # its cycle late, the first past the driver's 10 ms watchdog (BENCHMARKS.md, issue 34).
    writer = LogWriter(out_dir / LOG_FILE, log_columns(robot.n_joints), meta, background=True)
    rows = LogRows(job, robot.n_joints)
    error: str | None = None
    try:
        while not stack.finished:
            token = pacer.start()
            robot.start_cycle()
            state = robot.state()
            rail_m = None if base is None else base.carry(robot)
            interrupt = INTERRUPTED if requests.count else None
            out = stack.step(state, robot.dynamics(), interrupt, rail_m)
            robot.apply_torque(out.control.tau_nm)
            if base is not None:
                base.send(out.rail_target_m)
            if robot.saturated:  # the stack's next step and the log see the driver's clip
                stack.controller.note_saturated(robot.applied_torque_nm)
                out = out._replace(control=ControlOutput(robot.applied_torque_nm, True))
            writer.append(rows.fill(out, state, stack.force_n))
            pacer.wait(token)
    except URStopError as exc:  # the driver stopped the arm, with the reason
        error = f"{DRIVER_STOP}{exc}"
    except BaseException as exc:  # anything else: stop the arm first, then let it propagate
        error = f"error: {type(exc).__name__}: {exc}"
        with contextlib.suppress(URStopError):
            robot.stop(error)
        raise
    else:
        robot.end()
    finally:
        try:
            if base is not None:
                base.rail.stop()
        finally:
            writer.close()
            if error is not None and not error.startswith(DRIVER_STOP):  # it propagates
                write_metrics(out_dir, _scored(out_dir, stack, "aborted", error, None))
    return error


def _scored(
    out_dir: Path, stack: CleaningStack, status: str, reason: str | None, wall_s: float | None,
    jit_warmup_s: float = 0.0,
) -> dict[str, Any]:  # fmt: skip
    """The run folder's metrics, with the stack's counts the log does not show, as the
    simulator's (every control step ran in Python: no compiled sweep)."""
    metrics = score_run_dir(out_dir, status, reason, wall_s, jit_warmup_s)
    metrics.update(stack.patch_counts.metrics())
    metrics.update(stack.force_check_metrics())
    add_recoveries(metrics, stack.recovery_metrics())
    metrics["timing"]["compiled_steps"] = 0
    if stack.identified is not None:  # the start-up poses' finds (no truth on a real arm)
        metrics["identification"] = stack.identified.metrics()
    return metrics
