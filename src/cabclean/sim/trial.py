"""The simulated trial at 1 kHz: the world around the robot's software stack (Sec. 3).

Each step: ``mj_step1`` (positions and velocities) -> the (faulted, delayed) F/T reading and the
arm's dynamics -> the stack's torques (``cabclean.stack``), delayed -> ``mj_step2`` (forces,
contact, sensors) -> soil, ground truth and the log row. The log is written as the trial runs
(a whole-front job's in parts, with a checkpoint as each patch begins: ``sim.checkpoint``); the
soil map and the images are saved whatever ends it: completion, a safety stop, Ctrl-C/SIGTERM or
an error. Scoring and the report are the runner's (``cabclean.runner``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

from cabclean.arm.mjcf import ARM_PREFIX
from cabclean.config import TrialConfig
from cabclean.jit import compile_for, compile_processes
from cabclean.job import JobPlan
from cabclean.log import LogWriter, join_logs, log_columns
from cabclean.planning.supervisor import ArmLimits, Phase
from cabclean.planning.touch_map import TouchMap
from cabclean.rail import rail_axis_0, rail_coordinate_m
from cabclean.robot import RobotState
from cabclean.run_files import (
    LOG_FILE,
    SOIL_FILE,
    TOUCH_MAP_FILE,
    TOUCH_TRUTH_FILE,
    log_part_name,
    log_paths,
)
from cabclean.signals import StopRequests, signals_as_stop_requests
from cabclean.sim.arm import MujocoArm, mujoco_reading
from cabclean.sim.checkpoint import (
    Checkpoint,
    maps_state,
    partial_path,
    parts_dir,
    replace_whole,
    restore_maps,
    write_checkpoint,
)
from cabclean.sim.contact import contact_top_m, links_force_n
from cabclean.sim.fast_moves import FastMoves
from cabclean.sim.fast_sweep import CHUNK_STEPS, FastSweep, LoopState
from cabclean.sim.faults import Delay, RtdeLink, SensorFaults
from cabclean.sim.ft_sensor import SENSORS
from cabclean.sim.own_model import believed_tool, controller_model, uses_own_model
from cabclean.sim.rail import RailServo, rail_position_m
from cabclean.sim.render import ImageRecorder, follow_view, set_free_camera
from cabclean.sim.scene import Cell, build_cell
from cabclean.sim.soil import SOIL_EVERY, SoilMap, distances_m, sites_on_plane_uv
from cabclean.sim.surfaces import Surface
from cabclean.sim.tool import PAD_CELL_PREFIX, carried_load, identification_metrics
from cabclean.sim.video import FrameSink, VideoThread
from cabclean.stack import CleaningStack, LogRows, StackStep, control_period_s, log_meta
from cabclean.stop_reasons import INTERRUPTED

_TRUTH_STEPS = 3  # steps onto the true surface along the map plane's normal
_RELIEF_SAMPLES = 9  # per side of the pad's square, where the relief under it is sampled

_BAD_STATE = {  # MuJoCo's warnings of a state that is not a number or huge, which it resets
    "qpos": mujoco.mjtWarning.mjWARN_BADQPOS,
    "qvel": mujoco.mjtWarning.mjWARN_BADQVEL,
    "qacc": mujoco.mjtWarning.mjWARN_BADQACC,
}


class TrialLoop:
    """One trial's state: the cell, its data, the faults and the robot's software stack."""

    def __init__(self, config: TrialConfig, cell: Cell, start: Checkpoint | None = None) -> None:
        """``start``: a resumed job's checkpoint, whose time, joint angles and rail coordinate
        the world starts from (at rest)."""
        self.config = config
        self.cell = cell
        self.model = cell.model
        self.data = mujoco.MjData(cell.model)
        self.data.qpos[cell.arm.qpos_adr] = cell.start_q_rad
        if start is not None:
            self.data.time = start.t_s
            self.data.qpos[cell.arm.qpos_adr] = start.arm_q_rad
            if cell.rail is not None and start.rail_m is not None:
                self.data.qpos[cell.rail.qpos_adr] = start.rail_m
        mujoco.mj_forward(self.model, self.data)
        cell.place_cell_planes(self.data)
        # The rail holds the base where it is until the job asks for a move (its servo's
        # control is set here, before the reading below: a zero control would fling the base).
        rail = cell.config.robot.rail
        self.rail = (
            RailServo(self.model, self.data, cell.rail, rail)
            if cell.rail is not None and rail is not None
            else None
        )
        # The first F/T reading must be that of an arm holding itself up, not of one in free
        # fall with zero torques: it primes the estimator's low-pass filter.
        self.data.ctrl[cell.arm.actuator_ids] = self.data.qfrc_bias[cell.arm.dof_adr]
        mujoco.mj_forward(self.model, self.data)
        dt = control_period_s(config)
        self.physics_per_control = round(dt / config.sim.timestep_s)
        own = controller_model(cell.config) if uses_own_model(cell.config) else None
        self.robot = MujocoArm(self.model, self.data, cell.arm, own)
        names = tuple(name.removeprefix(ARM_PREFIX) for name in cell.arm.joint_names)
        self.stack = CleaningStack(
            cell.job, task=config.task, control=config.control,
            safety=config.safety, tool=cell.tool if own is None else believed_tool(cell.tool, own),
            arm=ArmLimits(names, config.robot.max_joint_speed_rad_s),
            torque_limit_nm=self.robot.torque_limit_nm,
            joint_range_rad=self.robot.joint_range_rad, start_q_rad=cell.start_q_rad, dt_s=dt,
            walk_posture=cell.walk_posture,
        )  # fmt: skip
        self.soil = SoilMap(cell.soil_region, config.soil)
        faults = config.faults
        self.sensor_faults = SensorFaults(faults, SENSORS[config.sensor.kind], config.sim.seed)
        delay_steps = round(faults.delay_s / dt)
        self.sensor_delay = Delay(delay_steps)
        self.torque_delay = Delay(delay_steps)
        timed = faults.delay_jitter_s or faults.late_packet_rate or faults.missed_cycle_rate
        self.link = RtdeLink(faults, config.sim.timestep_s, config.sim.seed) if timed else None
        if self.link is not None:  # it delays in physics steps, in the fixed delay's stead
            self.link.record(self.data.time, self._raw_reading())
        self.phase = Phase.MOVE
        self.steps = 0  # control steps
        self.physics_steps = 0
        self._touch_sites = np.ascontiguousarray(cell.touch_site_ids, dtype=np.int64)
        self._touch_adr = np.ascontiguousarray(cell.touch_adr, dtype=np.int64)
        self._cells_uv_prev = self._cells_uv()
        self._rows = LogRows(cell.job, cell.arm.qpos_adr.size)
        self._col = self._rows.col
        self._cell_area_m2 = cell.pad.cell_side_m**2
        self._warning_counts = self.data.warning.number  # a view: MuJoCo counts as it warns
        self.fast = FastSweep(self, tuple(int(w) for w in _BAD_STATE.values()))
        self.moves = FastMoves(self.fast)
        self.true_load = carried_load(self.model, self.data, ARM_PREFIX)  # at rest, unloaded

    def warm_up(self) -> float:
        """Compile (or load from the disk cache) the compiled steps' kernels, the sweep's and
        the line moves', for this loop's arguments, in as many processes as cores the first
        time (``jit.compile_for``); the seconds it took."""
        kernels = [self.fast.kernel_arguments(), self.moves.kernel_arguments()]
        return compile_for(kernels, compile_processes())

    def _cells_uv(self) -> np.ndarray:
        """The pad cells' centres on the cab's reference plane, where the soil lies."""
        plane = self.cell.surface.plane
        return sites_on_plane_uv(self.data.site_xpos, self._touch_sites, plane.origin_m, plane.R_0P)

    def steady_step(self, rail_moving: bool = False) -> LoopState | None:
        """The loop's part of its next step if that can be a compiled steady sweep's
        (``FastSweep``): on the cells' planes or penalty contact (``physics_per_control``
        physics steps a control step, the torques held after the first), no sensor fault or
        delay, the rail at rest; else None. ``rail_moving``: the
        rail may move (the line moves' kernel sets its servo's control, ``rail_controls``),
        unless the controller's own model rides with it (``_carry_own_model``)."""
        if not self.cell.compiled_contact:
            return None
        if not self.sensor_faults.clean or self.sensor_delay.steps or self.torque_delay.steps:
            return None
        if self.link is not None:
            return None
        moving = self.rail is not None and self.data.time < self.rail.arrival_s()
        if moving and (not rail_moving or self.robot.own is not None):
            return None
        return self.sweep_state()

    def rail_controls(self, times_s: np.ndarray) -> np.ndarray:
        """The rail servo's control at each of ``times_s`` (``RailServo.update``, which the
        Python step calls before MuJoCo's second half step); none without a rail."""
        if self.rail is None:
            return np.zeros(0)
        return np.array([self.rail.control_at(t_s) for t_s in times_s.tolist()])

    def sweep_state(self) -> LoopState:
        """The state of ``steady_step`` whatever the next step, for compiling the kernel that
        runs on it ahead of a run."""
        plane, first_pass = self._rows.patch_frame(self.stack.patch_index)
        c = self._col
        return LoopState(
            self._cells_uv_prev, self._touch_sites, self._cell_area_m2, plane, first_pass,
            c["true_fx_n"], c["true_contact_top_m"], c["true_link_force_n"], len(self._rows.row),
            self.physics_per_control,
        )  # fmt: skip

    def step(self, interrupt: bool, begun: bool = False) -> np.ndarray:
        """Advance one control step; returns the log row (valid until the next call).

        The stack runs once, then the physics steps ``physics_per_control`` times with its
        torque held (a zero-order hold, as a robot's controller holds a command between cycles).
        ``begun``: the cells' planes are placed, MuJoCo's first half step is taken and the
        cells' penalty forces are applied (by ``FastSweep``, which handed the step back).
        """
        m, d, cell = self.model, self.data, self.cell
        if not begun:
            cell.place_cell_planes(d)
            mujoco.mj_step1(m, d)
            cell.press_cells(d)
        reading, reading_t_s = self._sensed()
        self.robot.set_reading(reading, reading_t_s)
        state = self.robot.state()
        rail_m = None if cell.rail is None else rail_position_m(d, cell.rail)
        if rail_m is not None and self.robot.own is not None:
            self._carry_own_model(rail_m)
        out = self.stack.step(state, self.robot.dynamics(), self._abort_reason(interrupt), rail_m)
        self._on_phase(out.command.phase, d.time)
        if self.link is not None:
            if not self.sensor_faults.stalled(d.time):
                self.link.send(d.time, out.control.tau_nm)
        elif not self.sensor_faults.stalled(d.time):
            self.robot.apply_torque(self.torque_delay(out.control.tau_nm))
        if self.rail is not None and out.rail_target_m not in (None, self.rail.target_m):
            self.rail.move_to(out.rail_target_m, d.time)
        self._physics_step(first=True)
        for _ in range(self.physics_per_control - 1):
            self._physics_step(first=False)
        self.steps += 1
        return self._fill_row(out, state)

    def _carry_own_model(self, rail_m: float) -> None:
        """Carry the controller's model of the arm to where the rail has the base, as a driver
        does (``hardware``): its terms are in the world frame."""
        robot = self.cell.config.robot
        assert robot.rail is not None and self.robot.own is not None, "a rail and an own model"
        built_m = np.array(robot.base_pos_m)  # at the carriage's coordinate there (``add_rail``)
        shift_m = rail_m - rail_coordinate_m(robot.rail, built_m)
        self.robot.own.move_base(built_m + shift_m * rail_axis_0(robot.rail))

    def _raw_reading(self) -> np.ndarray:
        """The world's exact F/T reading now, as the sensor of ``sensor.kind`` would have it."""
        return mujoco_reading(self.data.sensordata, self.cell.force_adr, self.cell.torque_adr)

    def _sensed(self) -> tuple[np.ndarray, float]:
        """The reading the robot gets this control step and when its sensor sampled it: the
        world's now through the sensor and its faults, delayed whole control steps
        (``faults.delay_s``); or, with an ``RtdeLink``, the one its state packet brings."""
        if self.link is not None:
            sample_t_s, raw = self.link.packet()
            return self.sensor_faults(sample_t_s, raw)
        reading, sample_t_s = self.sensor_faults(self.data.time, self._raw_reading())
        if self.sensor_delay.steps == 0:
            return reading, sample_t_s
        delayed = self.sensor_delay(np.append(reading, sample_t_s))
        return delayed[:6], float(delayed[6])

    def _physics_step(self, first: bool) -> None:
        """One physics step: the second half of the control step's, or a whole held one."""
        m, d = self.model, self.data
        if self.rail is not None:
            self.rail.update(d.time)
        if self.link is not None:
            tau_nm = self.link.arrived(d.time)
            if tau_nm is not None:
                self.robot.apply_torque(tau_nm)
        if first:
            mujoco.mj_step2(m, d)
        elif self.cell.cell_penalty is not None:  # its forces between the two halves
            mujoco.mj_step1(m, d)
            self.cell.press_cells(d)
            mujoco.mj_step2(m, d)
        else:
            self.cell.place_cell_planes(d)
            mujoco.mj_step(m, d)
        self.cell.sense_cells(d)
        self.physics_steps += 1
        if self.link is not None:
            self.link.record(d.time, self._raw_reading())
        self._update_soil()

    def _abort_reason(self, interrupt: bool) -> str | None:
        """Why the loop stops the stack this step: Ctrl-C/SIGTERM, the time budget, divergence."""
        if interrupt:
            return INTERRUPTED
        if self.data.time - self.stack.patch_started_s > self.config.safety.max_duration_s:
            return "sim-time budget safety.max_duration_s exceeded"
        counts = self._warning_counts
        bad_qpos, bad_qvel, bad_qacc = _BAD_STATE.values()
        if counts[bad_qpos] or counts[bad_qvel] or counts[bad_qacc]:  # MuJoCo reset the state
            bad = [name for name, warning in _BAD_STATE.items() if counts[warning] > 0]
            return f"simulation diverged (MuJoCo found and reset a bad {' and '.join(bad)})"
        return None

    def _on_phase(self, phase: Phase, t_s: float) -> None:
        if phase != self.phase:
            if phase == Phase.SWEEP:
                self.sensor_faults.sweep_started(t_s)
            self.phase = phase

    def _update_soil(self) -> None:
        """Every ``SOIL_EVERY`` steps, wipe with the cells' pressure and their slide since the last.

        The slide is the chord between the two samples: 0.5 mm at 0.1 m/s, where the path's
        curvature leaves it equal to the arc.
        """
        if self.physics_steps % SOIL_EVERY != 0:
            return
        cells_uv = self._cells_uv()
        slide_m = distances_m(cells_uv, self._cells_uv_prev)
        self._cells_uv_prev = cells_uv
        pressure_pa = self.data.sensordata[self.cell.touch_adr] / self._cell_area_m2
        self.soil.apply_pad(cells_uv, pressure_pa, slide_m, self.cell.pad.cell_side_m)

    def _fill_row(self, out: StackStep, state: RobotState) -> np.ndarray:
        """One log row in ``log_columns`` order; the true normal force waits for the flush."""
        row = self._rows.fill(out, state, self.stack.force_n)
        d, pad = self.data, self.cell.pad
        adr, c = self.cell.contact_force_adr, self._col
        row[c["true_fx_n"] : c["true_fx_n"] + 3] = d.sensordata[adr : adr + 3]
        row[c["true_contact_top_m"]] = contact_top_m(
            d.site_xpos, d.site_xmat, self._touch_sites, d.sensordata, self._touch_adr,
            pad.contact_radius_m, 0.5 * pad.cell_side_m,
        )  # fmt: skip
        row[c["true_link_force_n"]] = links_force_n(d.sensordata, self.cell.link_force_adr)
        return row

    def ground_truth(self, block: np.ndarray) -> None:
        """Fill a block's true surface normals and the normal contact force.

        The normal force is the tool's net contact force on the surface along the normal under
        the pad centre: on a steep edge, a cell pressing on a wall pushes sideways and does not
        count in full. The pad's normal is that of the plane fitted to the surface under the
        pad's cells: where the surface curves within the pad's width, the one a flat pad can lie
        on; a panel gap, which the pad bridges, is left out of it (``Surface.spanned_depth``).
        """
        c = self._col
        surface = self.cell.surface
        uv_m = surface.plane.to_plane(block[:, c["px_m"] : c["px_m"] + 3])  # the cab's plane
        normals = surface.normal_0(uv_m[:, 0], uv_m[:, 1])
        block[:, c["true_depth_m"]] = surface.depth(uv_m[:, 0], uv_m[:, 1])
        block[:, c["true_nx"] : c["true_nx"] + 3] = normals
        net_force = block[:, c["true_fx_n"] : c["true_fx_n"] + 3]
        block[:, c["true_force_n"]] = np.einsum("ij,ij->i", net_force, normals)
        footprint_u, footprint_v = self._pad_footprint_uv(block, uv_m)
        footprint_depth_m = surface.spanned_depth(footprint_u, footprint_v)
        block[:, c["true_pad_nx"] : c["true_pad_nx"] + 3] = surface.fitted_normal_0(
            footprint_u, footprint_v, footprint_depth_m
        )
        block[:, c["true_pad_depth_m"]] = footprint_depth_m.mean(axis=1)

    def _pad_footprint_uv(
        self, block: np.ndarray, uv_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Plane coordinates u and v (rows, cells) of the pad's cell centres in each logged pose;
        ``uv_m``: S's on the cab's plane (rows, 3)."""
        c = self._col
        R_0P = self.cell.surface.plane.R_0P
        z_P = block[:, c["zx"] : c["zx"] + 3] @ R_0P  # the tool's axes in the plane's
        x_P = block[:, c["xx"] : c["xx"] + 3] @ R_0P
        y_P = np.cross(z_P, x_P)
        x_m, y_m = self.cell.pad.centres_xy_m.T  # (cells,) each, in tool x, y
        u = uv_m[:, :1] + x_P[:, :1] * x_m + y_P[:, :1] * y_m
        v = uv_m[:, 1:2] + x_P[:, 1:2] * x_m + y_P[:, 1:2] * y_m
        return u, v


class TrialOutcome(NamedTuple):
    """How a simulated trial ended: what the judge adds to the log's figures."""

    status: str  # "completed" | "completed_with_skips" | "aborted" (``CleaningStack.status``)
    abort_reason: str | None
    wall_s: float
    counts: dict[str, dict[str, Any]]  # contact loss, pace (``PatchCounts.metrics``), resumes
    compiled_steps: int  # control steps the compiled sweep ran (``FastSweep``)
    identification: dict[str, Any] | None  # the start-up poses' finds and the truth, if asked
    recovery: dict[str, dict[str, Any]]  # ``CleaningStack.recovery_metrics``


LIVE_PERIOD_S = 1.0 / 30.0  # wall time between the snapshots a live view reads
VIEWER_SYNC_STEPS = 16  # the viewer's frame, one each this many control steps
LIVE_GROUPS = 3  # the geom groups 0, 1, 2 that MuJoCo's viewer shows by default
LIVE_COLUMNS = ("t_s", "phase", "patch_index", "px_m", "py_m", "pz_m", "sensor_fz_n", "setpoint_n")


class LiveFrame(NamedTuple):
    """One instant of a running trial: the last logged row's ``LIVE_COLUMNS`` (the true force
    is filled in later, when the log's rows are flushed) and the poses of the bodies that carry
    the arm's drawn geoms, in the world."""

    row: np.ndarray  # (len(LIVE_COLUMNS),)
    body_pos_m: np.ndarray  # (B, 3)
    body_wxyz: np.ndarray  # (B, 4) body frame to world


class LiveView:
    """What a running trial shows to a reader in another thread (``cabclean run --web``):
    the model, its arm's drawn geoms and the bodies that carry them once the trial starts,
    then the latest ``LiveFrame``, replaced whole about every ``LIVE_PERIOD_S`` of wall time.
    A reader poses each geom from its body's pose and its own place on the body (the model's
    ``geom_pos``, ``geom_quat``): a few bodies move, not every geom. The reader takes the
    reference; the loop never waits for it."""

    def __init__(self) -> None:
        self.config: TrialConfig | None = None
        self.model: mujoco.MjModel | None = None
        self.geom_ids: np.ndarray = np.zeros(0, dtype=np.int64)
        self.body_ids: np.ndarray = np.zeros(0, dtype=np.int64)  # the frame's bodies
        self.frame: LiveFrame | None = None
        self.done = False


class Filming:
    """The video's frames taken from the loop: one each ``every`` control steps, handed to
    the thread that renders them (none without a video). The compiled sweep's chunks end at
    the next frame's step (``steps_to_next``), so a frame shows the state of its instant. As a
    context, it renders what is queued when the loop ends."""

    def __init__(self, video: VideoThread | None, loop: TrialLoop, every: int) -> None:
        self.video, self.loop, self.every = video, loop, every
        self._next_step = every

    def take(self) -> None:
        """Queue the frame of this step, if one is due."""
        if self.video is not None and self.loop.steps >= self._next_step:
            loop = self.loop
            self.video.put(loop.data, loop.soil, loop.stack.patch_index)
            self._next_step = (loop.steps // self.every + 1) * self.every

    def steps_to_next(self) -> int:
        """Control steps until the next frame; a chunk's whole length without a video."""
        if self.video is None:
            return CHUNK_STEPS
        return max(self._next_step - self.loop.steps, 1)

    def __enter__(self) -> Filming:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.video is not None:
            self.video.close()


class TrialRun:
    """One simulated trial writing its folder: the log while it runs, then soil and images.

    Building one writes nothing; ``open`` starts the log and takes the before images; ``run``
    steps the loop until the supervisor finishes; ``finish`` writes whatever is left and says
    how the trial ended, however ``run`` returned or raised. A whole-front job (``task.scope:
    front``) writes its log in parts and a checkpoint as each patch but the first begins
    (``sim.checkpoint``), and joins the parts into ``trial.parquet`` when it ends.
    """

    def __init__(
        self,
        config: TrialConfig,
        cell_config: TrialConfig,
        job: JobPlan,
        out_dir: Path,
        start: Checkpoint | None = None,
        apart: range | None = None,
        branch_q_rad: np.ndarray | None = None,
    ) -> None:
        """``cell_config`` and ``job``: the job planner's (``planning.job.plan_job(config)``);
        ``start``: the checkpoint a resumed job goes on from; ``apart``: the patches of one
        station run alone from its start pose, from time 0 (``CleaningStack.run_apart``), with
        ``cell_config``'s base at that station and the arm on the IK branch of
        ``branch_q_rad``, if given (``sim.scene.build_cell``)."""
        first = 0 if apart is None else apart.start
        self.cell = build_cell(cell_config, job, first, branch_q_rad)
        self.config = config
        self.out_dir = out_dir
        self.start = start
        self.in_parts = config.task.scope == "front"
        self.apart = apart is not None
        self.loop = TrialLoop(config, self.cell, start)
        if apart is not None:
            self.loop.stack.run_apart(apart)
        if start is not None:
            restore_maps(out_dir, start, self.loop.soil, self.loop.stack.touch_map)
            self.loop.stack.start_at(
                start.patches_finished, start.t_s, start.counts, start.recoveries, start.skipped
            )
        self.compiled_sweep = (  # the kernel steps the cells on their planes or penalty alone
            config.sim.compiled_sweep and self.cell.compiled_contact
        )
        self.warmup_s = self.loop.warm_up() if self.compiled_sweep else 0.0

    def open(self) -> None:
        """Start the log and take the before images (a resumed job's are its first run's);
        the trial's wall time starts here."""
        config, cell, out_dir = self.config, self.cell, self.out_dir
        path = out_dir / LOG_FILE
        if self.in_parts:
            parts_dir(out_dir).mkdir(exist_ok=True)
            path = self._part(self.loop.stack.patch_index)
        self._writer = LogWriter(
            path, log_columns(cell.arm.qpos_adr.size),
            log_meta(config, cell.job, cell.arm.joint_names), before_flush=self.loop.ground_truth,
            background=True,
        )  # fmt: skip
        self._images = ImageRecorder(cell, cell.soil_texture) if config.output.images else None
        if self._images is not None and config.output.images and self.start is None:
            self._images.save_before(out_dir, self.loop.data, self.loop.soil)
        self._wall_start_s = time.perf_counter()

    def _part(self, patch_index: int) -> Path:
        """The log part of patch ``patch_index`` and the way from it, while it is written."""
        return partial_path(parts_dir(self.out_dir) / log_part_name(patch_index))

    def _wall_s(self) -> float:
        """The loop's wall time, a resumed job's earlier runs' kept work included."""
        earlier_s = 0.0 if self.start is None else self.start.wall_s
        return earlier_s + time.perf_counter() - self._wall_start_s

    def _compiled_steps(self) -> int:
        """The compiled sweep's steps, a resumed job's earlier runs' kept work included."""
        earlier = 0 if self.start is None else self.start.compiled_steps
        return earlier + self.loop.fast.steps_run + self.loop.moves.steps_run

    def _patch_started(self, index: int) -> None:
        """As patch ``index`` begins, the one before lifted off from and the way to this one
        made: the earlier patches' log part whole, then the checkpoint, both written by the
        log's thread in that order (``LogWriter.then``), of the maps as they are now."""
        if not self.in_parts:
            return
        loop = self.loop
        finished = self._part(index - 1)
        self._writer.next_file(self._part(index))
        self._writer.then(lambda: replace_whole(finished, finished.with_suffix("")))
        rail = loop.cell.rail
        checkpoint = Checkpoint(
            index, float(loop.data.time), self._wall_s(), self._compiled_steps(),
            loop.stack.patch_counts, () if self.start is None else self.start.resumed_at,
            tuple(float(q) for q in loop.data.qpos[loop.cell.arm.qpos_adr]),
            None if rail is None else rail_position_m(loop.data, rail),
            tuple(loop.stack.recoveries), tuple(loop.stack.skipped),
        )  # fmt: skip
        maps = maps_state(loop.soil, loop.stack.touch_map)
        self._writer.then(lambda: write_checkpoint(self.out_dir, checkpoint, maps))

    def run(
        self, progress: bool, viewer: bool, on_frame: FrameSink | None, live: LiveView | None = None
    ) -> None:
        """Step until done; Ctrl-C or SIGTERM stop the trial with the reason ``interrupted``."""
        loop = self.loop
        film = self._filming(on_frame)
        stream = self._streaming(live)
        with (
            signals_as_stop_requests() as requests,
            _progress(progress, loop) as tick,
            passive_viewer(viewer, loop) as sync,
            film,
        ):

            def after_step() -> None:
                tick()
                sync()
                film.take()
                stream()

            def chunk_steps() -> int:
                """Control steps until the next video frame or the viewer's, whichever first."""
                steps = film.steps_to_next()
                if viewer:
                    steps = min(steps, VIEWER_SYNC_STEPS - loop.steps % VIEWER_SYNC_STEPS)
                return steps

            try:
                _run(
                    loop,
                    self._writer,
                    self.config,
                    after_step,
                    requests,
                    self.compiled_sweep,
                    self._patch_started,
                    chunk_steps,
                )
            finally:
                if live is not None:
                    live.done = True

    def _streaming(self, live: LiveView | None) -> Callable[[], None]:
        """Writes ``live`` a new frame once ``LIVE_PERIOD_S`` of wall time has passed since the
        last, from the last logged row and the poses of the bodies of the arm's drawn geoms
        (named ``arm/``, in the groups MuJoCo's viewer shows, the pad's sprung cells left to a
        reader to draw as one pad at S)."""
        if live is None:
            return lambda: None
        model, data, writer = self.loop.model, self.loop.data, self._writer
        names = (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(model.ngeom))
        ids = np.array([
            i for i, name in enumerate(names)
            if (name or "").startswith(ARM_PREFIX) and PAD_CELL_PREFIX not in name
            and model.geom_group[i] < LIVE_GROUPS
        ])  # fmt: skip
        bodies = np.unique(model.geom_bodyid[ids])
        columns = [writer.index[name] for name in LIVE_COLUMNS]
        live.config, live.model, live.geom_ids, live.body_ids = self.config, model, ids, bodies
        due_s = [0.0]

        def stream() -> None:
            now_s = time.perf_counter()
            row = writer.last_row()
            if now_s < due_s[0] or row is None:
                return
            due_s[0] = now_s + LIVE_PERIOD_S
            live.frame = LiveFrame(row[columns].copy(), data.xpos[bodies], data.xquat[bodies])

        return stream

    def _filming(self, on_frame: FrameSink | None) -> Filming:
        """Hands ``on_frame`` the follow camera's view at ``output.video_fps`` (sim time), from
        a thread that renders beside the loop (``sim.video``)."""
        if on_frame is None:
            return Filming(None, self.loop, 1)
        every = max(round(1.0 / (self.config.output.video_fps * control_period_s(self.config))), 1)
        return Filming(VideoThread(self.cell, on_frame), self.loop, every)

    def finish(self, error: str | None) -> TrialOutcome:
        """Close the log (a job's parts joined into ``trial.parquet``), save the soil map and the
        after images; ``error`` ended the loop. A station apart leaves the touch map's exports
        and truth to the job, which makes them of the merged map (``parallel_job``)."""
        loop = self.loop
        self._writer.close()
        wall_s = self._wall_s()
        if self.in_parts:
            self._join_parts()
        loop.soil.save(self.out_dir / SOIL_FILE)
        loop.stack.touch_map.save(self.out_dir / TOUCH_MAP_FILE)
        if not self.apart:
            loop.stack.touch_map.save_exports(self.out_dir)
            save_touch_truth(
                self.out_dir / TOUCH_TRUTH_FILE, loop.cell.surface, loop.stack.touch_map,
                0.5 * self.config.tool.pad_width_m,
            )  # fmt: skip
        if self._images is not None:
            if self.config.output.images:
                self._images.save_after(self.out_dir, loop.data, loop.soil)
            self._images.close()
        stack = loop.stack
        reason = error or stack.abort_reason
        status = stack.status(reason)
        if status == "aborted" and reason is None:
            reason = "stopped before the trial finished"
        counts: dict[str, dict[str, Any]] = dict(stack.patch_counts.metrics())
        counts.update(stack.force_check_metrics())
        if self.start is not None:
            counts["resumed"] = self.start.resumed()
        identification = (
            identification_metrics(stack.identified, *loop.true_load, self.config.faults)
            if self.config.control.identify_payload
            else None
        )
        return TrialOutcome(
            status, reason, wall_s, counts, self._compiled_steps(), identification,
            stack.recovery_metrics(),
        )  # fmt: skip

    def _join_parts(self) -> None:
        """The last part whole (a stopped patch's, kept beside the finished ones until a
        resume drops it), then every part joined into ``trial.parquet``."""
        last = Path(self._writer.path)
        replace_whole(last, last.with_suffix(""))
        joined = self.out_dir / LOG_FILE
        join_logs(log_paths(self.out_dir), partial_path(joined))
        replace_whole(partial_path(joined), joined)


def save_touch_truth(
    path: Path, surface: Surface, touch: TouchMap, pad_half_width_m: float
) -> None:
    """``touch_truth.npz``, what judges the map (``metrics.touch``): the true surface at each
    felt cell's felt point, ``depth_m`` along the map plane's normal and ``normal_0`` (into the
    surface), and ``relief_m``, the relief under the pad there (``surface_relief_m``); NaN
    where never felt.

    The true point lies on the line along the map plane's normal through the felt (u, v): a few
    steps from the felt depth find it (the first is exact when the map's plane is the surface's).
    """
    point_P = touch.felt_point_m
    felt = np.isfinite(point_P[..., 2])
    plane = touch.plane
    along = float(plane.R_0P[:, 2] @ surface.plane.R_0P[:, 2])
    uv_m, depth_m = point_P[felt][:, :2], point_P[felt][:, 2]

    def on_surface_plane(depth_m: np.ndarray) -> np.ndarray:
        return surface.plane.to_plane(
            plane.origin_m + np.column_stack([uv_m, depth_m]) @ plane.R_0P.T
        )

    for _ in range(_TRUTH_STEPS):
        uvd = on_surface_plane(depth_m)
        depth_m = depth_m + (surface.depth(uvd[:, 0], uvd[:, 1]) - uvd[:, 2]) / along
    uvd = on_surface_plane(depth_m)
    true_depth_m = np.full(felt.shape, np.nan)
    true_depth_m[felt] = depth_m
    normal_0 = np.full((*felt.shape, 3), np.nan)
    normal_0[felt] = surface.normal_0(uvd[:, 0], uvd[:, 1])
    relief_m = np.full(felt.shape, np.nan)
    relief_m[felt] = surface_relief_m(surface, uvd[:, :2], pad_half_width_m)
    np.savez_compressed(path, depth_m=true_depth_m, normal_0=normal_0, relief_m=relief_m)


def surface_relief_m(surface: Surface, uv_m: np.ndarray, half_width_m: float) -> np.ndarray:
    """The relief under a pad centred at each surface-plane point ``uv_m`` (n, 2): the true
    depth's largest departure from its least-squares quadratic in (u, v) over the pad's square.

    A flat pad's squash averages a quadratic surface exactly (the curvature the touch map takes
    off, ``planning.touch_map``); what departs from one (a step, a groove, a crease) it cannot
    resolve, and its felt depth errs by about this much.
    """
    side_m = np.linspace(-half_width_m, half_width_m, _RELIEF_SAMPLES)
    du, dv = (axis.ravel() for axis in np.meshgrid(side_m, side_m))
    basis = np.column_stack([np.ones_like(du), du, dv, du * du, du * dv, dv * dv])
    depth_m = surface.depth(uv_m[:, :1] + du, uv_m[:, 1:2] + dv)  # (n, samples)
    fitted_m = depth_m @ np.linalg.pinv(basis).T @ basis.T
    return np.abs(depth_m - fitted_m).max(axis=1)


@contextmanager
def _progress(enabled: bool, loop: TrialLoop) -> Iterator[Callable[[], None]]:
    """A rich progress bar over the expected sim time, showing the phase."""
    if not enabled:
        yield lambda: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    expected_s = sum(patch.raster.duration_s + 6.0 for patch in loop.cell.job.patches)
    columns = (
        TextColumn("[bold]{task.description:<8}"), BarColumn(),
        TextColumn("sim {task.completed:5.1f} / ~{task.total:.0f} s"), TimeElapsedColumn(),
    )  # fmt: skip
    with Progress(*columns, transient=False) as bar:
        task = bar.add_task("move", total=expected_s)

        def tick() -> None:
            if loop.steps % 200 == 0:
                bar.update(task, completed=loop.data.time, description=_describe(loop))

        yield tick
        bar.update(task, completed=loop.data.time, description=_describe(loop))


def _describe(loop: TrialLoop) -> str:
    """The phase, and in a job of many patches which patch: ``sweep 3/20``."""
    patches = len(loop.cell.job.patches)
    phase = loop.phase.name.lower()
    return phase if patches == 1 else f"{phase} {loop.stack.patch_index + 1}/{patches}"


@contextmanager
def passive_viewer(enabled: bool, loop: TrialLoop) -> Iterator[Callable[[], None]]:
    """MuJoCo's passive viewer, paced to real time (needs a screen), its panels hidden (Tab and
    Shift-Tab show them), framed on the arm and its patch from the first frame, and framed
    afresh on each new patch (the user may move the camera in between); a frame each
    ``VIEWER_SYNC_STEPS`` control steps, at which the compiled steps' chunks end."""
    if not enabled:
        yield lambda: None
        return
    import mujoco.viewer

    wall_start = time.perf_counter()
    framed = {"patch": -1}  # the patch the camera was last framed on
    viewer = mujoco.viewer.launch_passive(
        loop.model, loop.data, show_left_ui=False, show_right_ui=False
    )
    with viewer as handle:

        def frame_new_patch() -> None:
            if loop.stack.patch_index != framed["patch"]:
                framed["patch"] = loop.stack.patch_index
                with handle.lock():
                    set_free_camera(handle.cam, follow_view(loop.cell, loop.data, framed["patch"]))

        frame_new_patch()
        handle.sync()

        def sync() -> None:
            if loop.steps % VIEWER_SYNC_STEPS == 0:
                frame_new_patch()
                handle.sync()
                ahead_s = loop.data.time - (time.perf_counter() - wall_start)
                if ahead_s > 0:
                    time.sleep(ahead_s)

        yield sync


def _run(
    loop: TrialLoop,
    writer: LogWriter,
    config: TrialConfig,
    after_step: Callable[[], None],
    requests: StopRequests,
    fast: bool,
    patch_started: Callable[[int], None],
    chunk_steps: Callable[[], int],
) -> None:
    """Step ``loop`` until its stack finishes; with ``fast``, the steady sweep's steps in
    chunks (``FastSweep``) of at most ``chunk_steps()``, ``after_step`` once a chunk. Every
    ``sim.log_every``-th row is logged, and the first row of each phase (a stop's step among
    them: its reason quotes it).
    ``patch_started`` is told the patch's index whenever the next one begins, the last row of
    the one before logged (a steady sweep's chunk never ends a patch)."""
    log_every = config.sim.log_every
    logged_phase = loop.phase
    patch = loop.stack.patch_index
    while not loop.stack.finished:
        begun = False
        if fast and requests.count == 0:
            steps, begun = loop.fast.run(writer, chunk_steps())
            if steps == 0 and not begun:
                steps, begun = loop.moves.run(writer, chunk_steps())
            if steps > 0:
                after_step()
                if not begun:
                    continue
        row = loop.step(interrupt=requests.count > 0, begun=begun)
        if loop.steps % log_every == 0 or loop.phase != logged_phase:
            writer.append(row)
            logged_phase = loop.phase
        if loop.stack.patch_index != patch:
            patch = loop.stack.patch_index
            patch_started(patch)
        after_step()
