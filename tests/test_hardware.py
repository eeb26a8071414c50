"""The stack on a real arm's loop (``hardware.run_on_robot``), against the recorded stand-in.

The stand-in arm does not move (it plays back the start pose), so every run ends in a safety
stop; what is checked is the loop around the stack: the start-up checks, the watchdog, the log
and metrics of a real robot, and the CLI's refusal to move an arm unasked.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from test_ur_driver import Clock, StandIn
from typer.testing import CliRunner

from cabclean import hardware
from cabclean.arm.model import MujocoArmModel
from cabclean.cli import app
from cabclean.config import ConfigError, TrialConfig, load_config
from cabclean.drivers.ur import URArm, URConfig
from cabclean.hardware import DRIVER_STOP, run_on_robot
from cabclean.log import LogWriter, read_log
from cabclean.planning.job import plan_job
from cabclean.planning.supervisor import SATURATION_LIMIT_S
from cabclean.report import rebuild_report
from cabclean.robot import ArmDynamics
from cabclean.sim.scene import build_cell
from cabclean.stop_reasons import stop_kind

PATCH = [  # the small plane patch of tests/test_trial.py, at 500 Hz
    "task.scope=patch",
    "surface.kind=plane",
    "prior.plan_radius_m=null",  # the robot is told a flat plate
    "prior.slope_deg=0",
    'task.region={"u_min_m": 0.56, "u_max_m": 0.68, "v_min_m": 1.05, "v_max_m": 1.15}',
    "control.rate_hz=500",
    "output.images=false",
]


class Pacer:
    """Advances the stand-in's clock and timestamp one control period a cycle (``gap_at``: a
    cycle that comes late, once)."""

    def __init__(self, stand_in: StandIn, clock: Clock, gap_at: int | None = None) -> None:
        self.stand_in, self.clock, self.gap_at, self.cycles = stand_in, clock, gap_at, 0

    def start(self) -> object:
        return self.cycles

    def wait(self, token: object) -> None:
        self.cycles += 1
        step_s = 0.020 if self.cycles == self.gap_at else 0.002
        self.clock.now_s += step_s
        self.stand_in.t_s += step_s


@pytest.fixture(scope="module")
def config() -> TrialConfig:
    return load_config(None, PATCH)


@pytest.fixture(scope="module")
def start_q(config: TrialConfig) -> list[float]:
    """The start pose the placement finds: the stand-in arm stands there."""
    return build_cell(*plan_job(config)).start_q_rad.tolist()


@pytest.fixture(scope="module")
def model(config: TrialConfig) -> MujocoArmModel:
    return MujocoArmModel(config, np.array(config.robot.base_pos_m))


def arm_and_pacer(
    model: MujocoArmModel, stand_in: StandIn, gap_at: int | None = None
) -> tuple[URArm, Pacer]:
    clock = Clock()
    arm = URArm(stand_in, stand_in, model, URConfig(), lambda: np.zeros(6), clock)
    return arm, Pacer(stand_in, clock, gap_at)


def test_a_run_on_a_still_arm_stops_with_a_reason_and_keeps_its_log(
    config: TrialConfig, start_q: list[float], model: MujocoArmModel, tmp_path: Path
) -> None:
    stand_in = StandIn(q=start_q)
    arm, pacer = arm_and_pacer(model, stand_in)
    result = run_on_robot(config, arm, pacer, tmp_path)
    assert result.status == "aborted" and stop_kind(result.abort_reason or "") is not None
    names = stand_in.names()
    assert names.index("zeroFtSensor") < names.index("directTorque")  # zeroed before it moved
    assert names[-2:] == ["speedStop", "stopScript"]
    sent = [args for name, args in stand_in.sent if name == "directTorque"]
    assert len(sent) > 10 and all(np.all(np.isfinite(torque)) for torque, *_ in sent)
    assert np.allclose(np.diff(stand_in.sent_at_s), 0.002)  # one torque a cycle, at 500 Hz
    limits = np.array(URConfig().torque_limit_nm)
    assert all(np.all(np.abs(torque) <= limits) for torque, *_ in sent)
    log = read_log(tmp_path / "trial.parquet")
    assert log.meta["ground_truth"] is False and np.isnan(log["true_force_n"]).all()
    assert log.meta["control_period_s"] == 0.002 and len(log) == len(sent)
    missing = {entry["figure"] for entry in result.metrics["missing"]}
    assert {"alignment", "safety.total", "safety.normal"} <= missing


def test_the_arms_loop_leaves_its_log_to_the_logs_thread(
    config: TrialConfig, start_q: list[float], model: MujocoArmModel, tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    """No block is written by the loop that paces the arm: a write there delays its cycle."""
    writers: list[str] = []
    write_block = LogWriter._write_block

    def noted(writer: LogWriter, block: np.ndarray) -> None:
        writers.append(threading.current_thread().name)
        write_block(writer, block)

    monkeypatch.setattr(LogWriter, "_write_block", noted)
    arm, pacer = arm_and_pacer(model, StandIn(q=start_q))
    run_on_robot(config, arm, pacer, tmp_path)
    assert writers and threading.current_thread().name not in writers
    assert len(read_log(tmp_path / "trial.parquet")) > 10


def test_the_kernels_warm_up_before_the_watchdog_starts_counting(
    config: TrialConfig, start_q: list[float], model: MujocoArmModel, tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    arm, pacer = arm_and_pacer(model, StandIn(q=start_q))

    def slow_warm_up() -> float:  # a cold cache: a second of compiling on the driver's clock
        pacer.clock.now_s += 1.0
        return 1.0

    monkeypatch.setattr(hardware, "warm_up", slow_warm_up)
    result = run_on_robot(config, arm, pacer, tmp_path)
    assert DRIVER_STOP not in (result.abort_reason or "")  # no late cycle: it stopped on safety
    assert len(read_log(tmp_path / "trial.parquet")) > 10
    assert result.metrics["timing"]["jit_warmup_s"] == 1.0


def test_its_log_is_scored_by_the_report_like_a_simulated_one(
    config: TrialConfig, start_q: list[float], model: MujocoArmModel, tmp_path: Path
) -> None:
    arm, pacer = arm_and_pacer(model, StandIn(q=start_q))
    run_on_robot(config, arm, pacer, tmp_path)
    page = rebuild_report(tmp_path).read_text()
    assert "Missing figures" in page and "no ground-truth" in page


def test_a_late_cycle_stops_the_run_through_the_watchdog(
    config: TrialConfig, start_q: list[float], model: MujocoArmModel, tmp_path: Path
) -> None:
    stand_in = StandIn(q=start_q)
    arm, pacer = arm_and_pacer(model, stand_in, gap_at=300)  # 50 cycles into the job
    result = run_on_robot(config, arm, pacer, tmp_path)
    assert result.status == "aborted"
    assert (result.abort_reason or "").startswith(DRIVER_STOP + "a control cycle came 20.0 ms")
    assert stop_kind(result.abort_reason or "") == "driver stop: a late cycle"
    assert stand_in.names().count("stopScript") == 1


class WrongGravity:
    """An arm model whose gravity torque is 80 N m off on wrist 3, more than its 56 N m limit:
    every ``tau - g`` the driver sends is clipped there, and the arm gets 24 N m less."""

    def __init__(self, model: MujocoArmModel) -> None:
        self.model = model
        self.offset_nm = -80.0 * np.eye(6)[5]

    def dynamics(self, q_rad: np.ndarray, qdot_rad_s: np.ndarray) -> ArmDynamics:
        return self.model.dynamics(q_rad, qdot_rad_s)

    def flange_orientation(self, q_rad: np.ndarray) -> np.ndarray:
        return self.model.flange_orientation(q_rad)

    def gravity_nm(self, q_rad: np.ndarray) -> np.ndarray:
        return self.model.gravity_nm(q_rad) + self.offset_nm


def test_torques_the_driver_clips_stop_the_run_as_saturated_and_are_logged_clipped(
    config: TrialConfig, start_q: list[float], model: MujocoArmModel, tmp_path: Path
) -> None:
    stand_in = StandIn(q=start_q)
    clock = Clock()
    wrong = WrongGravity(model)
    arm = URArm(stand_in, stand_in, wrong, URConfig(), lambda: np.zeros(6), clock)
    result = run_on_robot(config, arm, Pacer(stand_in, clock), tmp_path)
    assert stop_kind(result.abort_reason or "") == "torques saturated"
    sent = np.array([args[0] for name, args in stand_in.sent if name == "directTorque"])
    pinned = round(SATURATION_LIMIT_S / 0.002)  # cycles of saturation the supervisor allows
    assert np.all(sent[:pinned, 5] == 56.0)  # wrist 3 at its limit from the first cycle on
    log = read_log(tmp_path / "trial.parquet")
    q_rad = np.column_stack([log[f"q{j}_rad"] for j in range(6)])[:pinned]
    gravity_nm = np.array([wrong.gravity_nm(q)[5] for q in q_rad])
    given_nm = sent[:pinned, 5] + gravity_nm  # what the arm got, in the stack's terms
    assert np.allclose(log["tau5_nm"][:pinned], given_nm)


def test_an_arm_that_moves_before_the_start_is_refused(
    config: TrialConfig, start_q: list[float], model: MujocoArmModel, tmp_path: Path
) -> None:
    stand_in = StandIn(q=start_q, qd=[0.0, 0.05, 0.0, 0.0, 0.0, 0.0])
    arm, pacer = arm_and_pacer(model, stand_in)
    with pytest.raises(ConfigError, match="at rest"):
        run_on_robot(config, arm, pacer, tmp_path)
    assert "directTorque" not in stand_in.names()


def test_an_arm_far_from_its_start_pose_is_refused(
    config: TrialConfig, model: MujocoArmModel, tmp_path: Path
) -> None:
    stand_in = StandIn(q=[0.0, -1.57, 0.0, -1.57, 0.0, 0.0])
    arm, pacer = arm_and_pacer(model, stand_in)
    with pytest.raises(ConfigError, match="from the patch's approach start"):
        run_on_robot(config, arm, pacer, tmp_path)
    assert "directTorque" not in stand_in.names()


def test_the_whole_front_without_a_rail_is_refused_naming_the_missing_driver(
    start_q: list[float], model: MujocoArmModel, tmp_path: Path
) -> None:
    stand_in = StandIn(q=start_q)
    arm, pacer = arm_and_pacer(model, stand_in)
    with pytest.raises(
        ConfigError, match=r"task\.scope: front.*no rail driver.*task\.scope: patch"
    ):
        run_on_robot(load_config(None, []), arm, pacer, tmp_path)
    assert stand_in.names() == []


def test_the_cli_moves_no_real_arm_unasked_and_names_the_limits(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["run", "--robot", "ur://192.0.2.1", "--set", "task.scope=patch", "--out",
              str(tmp_path / "out")],
    )  # fmt: skip
    assert result.exit_code == 2
    assert "--confirm-real-robot" in result.stderr and "force limit 30.0 N" in result.stderr
    assert not (tmp_path / "out").exists()


def test_the_cli_refuses_a_rate_the_controller_does_not_run_at(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["run", "--robot", "ur://192.0.2.1", "--confirm-real-robot", "--set",
              "task.scope=patch", "--out", str(tmp_path / "out")],
    )  # fmt: skip
    assert result.exit_code == 2
    assert "control.rate_hz: 1000 Hz" in result.stderr and "500 Hz" in result.stderr


REAL_RUN = [
    "run",
    "--robot",
    "ur://192.0.2.1",
    "--confirm-real-robot",
    "--set",
    "control.rate_hz=500",
]


def test_the_cli_refuses_every_rail_as_no_rail_driver_exists_before_connecting(
    tmp_path: Path,
) -> None:
    result = CliRunner().invoke(
        app, [*REAL_RUN, "--rail", "ethercat://rail", "--out", str(tmp_path / "out")]
    )
    assert result.exit_code == 2
    assert "--rail ethercat://rail: no rail driver is implemented" in result.stderr
    assert "ur-rtde" not in result.stderr and not (tmp_path / "out").exists()


def test_the_cli_refuses_the_whole_front_without_a_rail_before_connecting(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, [*REAL_RUN, "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "task.scope: front" in result.stderr and "no rail driver" in result.stderr
    assert "ur-rtde" not in result.stderr and not (tmp_path / "out").exists()


def test_the_cli_refuses_a_rail_for_the_simulator(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["run", "--rail", "ethercat://rail", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "needs --robot" in result.stderr


def test_the_cli_names_a_robot_address_it_cannot_read() -> None:
    result = CliRunner().invoke(app, ["run", "--robot", "http://arm"])
    assert result.exit_code == 2 and "expected ur://HOST" in result.stderr
