"""The compiled steady sweep (issue 14) and line moves (issue 34) against the Python loop they
stand in for.

``sim.compiled_sweep`` runs the steady sweep's control steps in one compiled kernel and the
free moves', approaches', contacts' and lift-offs' in another; every other step, and every step
they hand back, runs in Python. The two must give the same trial to the last digit: the same
log, soil and touch map. Each case runs the trial both ways.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cabclean.config import load_config
from cabclean.log import log_columns
from cabclean.planning.job import plan_job
from cabclean.run_files import TrialResult
from cabclean.runner import run_trial
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop, TrialRun

QUIET = ["output.report=false", "output.images=false"]
SHORT_PATCH = [  # two passes of 0.35 m on the cab front
    "task.scope=patch",
    "task.region.u_min_m=0.45",
    "task.region.u_max_m=0.80",
    "task.region.v_min_m=1.05",
    "task.region.v_max_m=1.23",
]
STEP_PATCH = [  # three passes over a plate stepping 12 mm deeper: the pace slows the last two
    "task.scope=patch",
    "surface.kind=plane",
    "prior.plan_radius_m=null",  # the robot is told a flat plate (not of the step)
    "prior.slope_deg=0",
    "surface.step_m=0.012",
    "task.speed_m_s=0.2",
    "task.region.u_min_m=0.45",
    "task.region.u_max_m=0.80",
    "task.region.v_min_m=1.03",
    "task.region.v_max_m=1.27",
]
REDUCED_FRONT = [  # two stations of one patch: transfers, a rail move
    "prior.width_m=1.0",
    "prior.bottom_m=0.9",
    "surface.wash_line_m=1.3",
    "task.speed_m_s=0.2",
]
GAP_PATCH = [*SHORT_PATCH, "surface.gap_width_m=0.03", "surface.gap_u_m=0.6"]  # a snag stops it
OWN_MODEL_PATCH = [  # the controller's own, erred model, a payload, the load identified
    *SHORT_PATCH,
    "faults.model_error=0.05",
    "faults.payload_kg=0.2",
    "control.identify_payload=true",
]
JOINT_FRICTION = [  # the world's joints with friction (issue 31): MuJoCo steps it in the kernel
    *SHORT_PATCH, "faults.joint_friction_nm=[8,8,6,2,2,2]", "faults.joint_viscous_nm_s=2",
]  # fmt: skip


def _both_ways(
    tmp_path_factory: pytest.TempPathFactory, name: str, overrides: list[str]
) -> tuple[TrialResult, TrialResult]:
    results = []
    for compiled in (True, False):
        config = load_config(None, [*QUIET, *overrides, f"sim.compiled_sweep={compiled}"])
        folder = tmp_path_factory.mktemp(f"{name}_{'compiled' if compiled else 'python'}")
        results.append(run_trial(config, folder, progress=False))
    return results[0], results[1]


def _same_trial(compiled: TrialResult, python: TrialResult) -> None:
    """The same log column by column, soil and touch map, to the last digit, and the same
    metrics but the timing (a figure the supervisor counts, as ``pace.slowed_s``, among them)."""
    a = pq.read_table(compiled.out_dir / "trial.parquet").to_pydict()
    b = pq.read_table(python.out_dir / "trial.parquet").to_pydict()
    assert a.keys() == b.keys() and len(a["t_s"]) == len(b["t_s"])
    differing = [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)]
    assert differing == []
    for name in ("soil.npz", "touch_map.npz"):
        with np.load(compiled.out_dir / name) as x, np.load(python.out_dir / name) as y:
            assert [k for k in x.files if not np.array_equal(x[k], y[k], equal_nan=True)] == []
    assert compiled.status == python.status and compiled.abort_reason == python.abort_reason
    untimed = [{k: v for k, v in r.metrics.items() if k != "timing"} for r in (compiled, python)]
    assert untimed[0] == untimed[1]


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("cab_patch", SHORT_PATCH),
        ("paced_step", STEP_PATCH),
        ("reduced_front", REDUCED_FRONT),
        ("snag", GAP_PATCH),
        ("own_model", OWN_MODEL_PATCH),
        ("joint_friction", JOINT_FRICTION),
        ("gap_felt", [*GAP_PATCH, "task.gap_feel=true"]),
        ("penalty", [*SHORT_PATCH, "sim.cell_contact=penalty"]),
        ("cruising_lag", [*STEP_PATCH, "task.edge_lag_accel_m_s2=0.05", "task.edge_lag_s=0.012"]),
        ("time_optimal_lines", [*REDUCED_FRONT, "task.free_motion=ruckig"]),
        ("overlapped_rail", [*REDUCED_FRONT, "task.rail_overlap=true"]),
        ("held_torques", [*SHORT_PATCH, "control.rate_hz=500"]),
        ("held_penalty", [*SHORT_PATCH, "control.rate_hz=500", "sim.cell_contact=penalty"]),
        ("held_rail", [*REDUCED_FRONT, "control.rate_hz=500", "task.rail_overlap=true"]),
        ("adapted_contact", [*SHORT_PATCH, "task.adaptive_contact=true"]),
    ],
)
def test_the_compiled_sweep_gives_the_python_loops_trial_to_the_last_digit(
    tmp_path_factory: pytest.TempPathFactory, name: str, overrides: list[str]
) -> None:
    compiled, python = _both_ways(tmp_path_factory, name, overrides)
    _same_trial(compiled, python)
    # The same trial only proves something if the kernel ran it: its share of the sweep's steps.
    assert python.metrics["timing"]["compiled_steps"] == 0
    assert _kernel_share(compiled) >= KERNEL_SHARE[name]


# The compiled kernels' least share of each case's steps (the sweep's and the line moves'), a
# little under what they ran on 2026-12-21: nearly all on a patch, the paced crossings and a
# transfer overlapped with the rail's move and torques held over two physics steps (500 Hz
# control at 1 ms) too (0.998-0.999 of theirs); a gap felt and crossed, the start-up's
# identification poses (own_model) and an adapted first contact stay in Python.
KERNEL_SHARE = {
    "cab_patch": 0.99, "paced_step": 0.99, "reduced_front": 0.99, "snag": 0.85, "own_model": 0.44,
    "joint_friction": 0.99, "gap_felt": 0.65, "penalty": 0.99, "cruising_lag": 0.99,
    "time_optimal_lines": 0.93, "adapted_contact": 0.7, "overlapped_rail": 0.99,
    "held_torques": 0.99, "held_penalty": 0.99, "held_rail": 0.99,
}  # fmt: skip


def _kernel_share(result: TrialResult) -> float:
    """The compiled kernels' control steps over the trial's."""
    timing = result.metrics["timing"]
    return timing["compiled_steps"] / timing["control_steps"]


def test_the_kernel_runs_nearly_every_step_of_a_steady_sweep() -> None:
    config = load_config(None, [*QUIET, *SHORT_PATCH])
    loop = TrialLoop(config, build_cell(*plan_job(config)))
    python_sweep_steps = 0
    sink = _Sink(len(log_columns(loop.cell.arm.qpos_adr.size)))
    while not loop.stack.finished:  # as TrialRun runs it, counting whose each step is
        steps, begun = loop.fast.run(sink)
        if steps and not begun:
            continue
        python_sweep_steps += loop.stack.supervisor.phase.name == "SWEEP"
        loop.step(interrupt=False, begun=begun)
    assert loop.fast.steps_run > 0.98 * (loop.fast.steps_run + python_sweep_steps)


def test_the_line_kernel_runs_nearly_every_step_of_the_moves_approach_and_contact() -> None:
    """Of a patch's free move, approach, force ramp and settle and lift-off, the Python path
    takes only the steps the line moves' kernel hands back (each phase's first and last, the
    tare, the touch's debounce)."""
    config = load_config(None, [*QUIET, *SHORT_PATCH])
    loop = TrialLoop(config, build_cell(*plan_job(config)))
    python_steps = {"MOVE": 0, "APPROACH": 0, "CONTACT": 0, "RETRACT": 0}
    sink = _Sink(len(log_columns(loop.cell.arm.qpos_adr.size)))
    while not loop.stack.finished:  # as TrialRun runs it, counting whose each step is
        steps, begun = loop.fast.run(sink)
        if steps == 0 and not begun:
            steps, begun = loop.moves.run(sink, 500)
        if steps and not begun:
            continue
        phase = loop.stack.supervisor.phase.name
        python_steps[phase] = python_steps.get(phase, 0) + 1
        loop.step(interrupt=False, begun=begun)
    line_steps = loop.moves.steps_run + sum(
        python_steps[name] for name in python_steps if name != "SWEEP"
    )
    assert loop.moves.steps_run > 1000  # the approach alone is over a second at 1 kHz
    assert loop.moves.steps_run > 0.98 * line_steps


class _Sink:
    """A log writer that keeps nothing (``FastSweep.run`` writes rows into it)."""

    def __init__(self, columns: int) -> None:
        self._rows = np.zeros((2000, columns))

    def free_rows(self) -> np.ndarray:
        return self._rows

    def commit(self, rows: int) -> None:
        pass


def test_a_trial_on_the_heightfields_own_contacts_runs_every_step_in_python(
    tmp_path: Path,
) -> None:
    """The kernel steps the cells on their planes or their penalty contact alone: MuJoCo's
    heightfield contacts leave the compiled sweep off, and the trial is built (it was an
    AssertionError at its start)."""
    config = load_config(None, [*QUIET, *SHORT_PATCH, "sim.cell_contact=heightfield"])
    trial = TrialRun(config, *plan_job(config), tmp_path)
    assert trial.cell.cell_planes is None
    assert not trial.compiled_sweep
    assert trial.warmup_s == 0.0
