"""Wall time per control step of the whole trial loop against the raw physics step.

The whole loop is what ``run_trial`` runs each step: physics, faults, the F/T estimate, the
supervisor, the controller, soil and the log row, written to a log that adds the ground truth
to each block it flushes; below 1 kHz of control (``control.rate_hz``) its time is given per
physics step, the stack's cost shared among the steps it holds. It is timed twice on the same
sweep: compiled (``sim.compiled_sweep``, what a run does: the steady sweep's steps in one
kernel, ``sim/fast_sweep.py``) and in Python (every step, the reference). Two loops built
alike step the same way to the sweep; one then runs the compiled sweep, the other the Python
loop, whose states, the same to the last digit as the compiled one's, the raw physics step is
timed again from. All the figures come from one run on the same states, timed side by side
in blocks of 500 steps (the compiled loop's, the Python loop's, the physics on them), so that a
change of the machine's load falls on all three; the blocks' median ratio is printed too.
``--job`` also runs a whole-front job and gives its simulated time, wall time and real-time
factor (``reduced``: the prior cut to two stations of one patch, as in tests/test_job.py;
``full``: the default job, about 2-3 minutes).

    python benchmarks/trial_speed.py [--surface cab_front] [--steps 3000] [--job reduced|full]
                                     [--cold] [--set KEY=VALUE ...]

``--set`` overrides any configuration key of the timed trial, as ``cabclean run`` does (a
heightfield's ``surface.resolution_m``, ``tool.pad_cells``): the cost of a model change is
measured on the same footing as the default's.

The physics is MuJoCo's step alone, timed twice on the recorded states: as the cell steps, and
in free space (a copy of the model with its contacts disabled and no gravity), the floor issue
34 measures the compiled sweep against; with ``sim.cell_contact`` = ``tangent_plane`` (the
default) the loop also puts each pad cell's plane under it before the step, and with
``penalty`` (``sim/penalty.py``) it computes the cells' forces between the step's halves: that
cost, part of the loop's, is printed apart (the recorded states hold the forces applied, so the
physics replayed from them steps the same forces).

The compiled kernels' warm-up (``cabclean.jit.warm_up``) is timed first and printed apart; it
loads them from Numba's disk cache, or compiles them where the cache is empty. ``--cold`` also
times a warm-up in a fresh process on an empty cache, as a fresh machine's first run pays it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from replay import free_space_physics_us, raw_physics_us, record_and_time

from cabclean.config import TrialConfig, load_config
from cabclean.jit import warm_up
from cabclean.log import LogWriter, log_columns
from cabclean.planning.job import plan_job
from cabclean.planning.supervisor import Phase
from cabclean.run_files import LOG_FILE
from cabclean.runner import run_trial
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop
from cabclean.stack import log_meta


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--surface", default="cab_front")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--job", choices=("reduced", "full"), default=None)
    parser.add_argument("--cold", action="store_true", help="also time a warm-up, empty cache")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    defaults = ["task.scope=patch", f"surface.kind={args.surface}", "output.images=false"]
    config = load_config(None, [*defaults, *args.overrides])
    if args.cold:
        print(f"kernels' warm-up on an empty cache, in a fresh process: {cold_warm_up_s():.2f} s")
    print(f"kernels' warm-up (compile, or load from the disk cache): {warm_up():.2f} s")
    loop, twin = (TrialLoop(config, build_cell(*plan_job(config))) for _ in range(2))
    for each in (loop, twin):
        while each.phase != Phase.SWEEP:
            each.step(interrupt=False)
    print(f"the compiled steps' kernels' warm-up: {twin.warm_up():.2f} s")
    blocks = max(args.steps // BLOCK_STEPS, 1)
    timed = np.empty((blocks, 4))  # per block: compiled, Python, physics, free space (us/step)
    with tempfile.TemporaryDirectory() as folder:
        writer = logged(loop, config, Path(folder))
        (Path(folder) / "compiled").mkdir()
        twin_writer = logged(twin, config, Path(folder) / "compiled")
        for k in range(blocks):  # the three timed side by side, block by block
            timed[k, 0] = compiled_sweep_us(twin, twin_writer, BLOCK_STEPS)
            control_us, states = record_and_time(
                loop.model, loop.data, lambda: writer.append(loop.step(interrupt=False)),
                BLOCK_STEPS,
            )  # fmt: skip
            timed[k, 1] = control_us / loop.physics_per_control  # below 1 kHz: per physics step
            timed[k, 2] = raw_physics_us(loop.model, states)
            timed[k, 3] = free_space_physics_us(loop.model, states)
        writer.close()
        twin_writer.close()
    compiled_us, loop_us, raw_us, free_us = timed.sum(axis=0) / blocks
    given = f" ({', '.join(args.overrides)})" if args.overrides else ""
    print(
        f"sweep on {args.surface}{given}: physics {raw_us:.1f} us/step; in free space (no "
        f"contact, no gravity) {free_us:.1f} us/step: the contact physics {raw_us / free_us:.2f}x"
    )
    for name, us, column in (
        ("compiled sweep", compiled_us, 0), ("trial loop in Python", loop_us, 1)
    ):  # fmt: skip
        real_time_factor = 1e6 * config.sim.timestep_s / us
        block_ratios = timed[:, column] / timed[:, 2]
        print(
            f"  {name}: {us:.1f} us/step, ratio {us / raw_us:.2f} (median of the blocks' "
            f"{np.median(block_ratios):.2f}), {us / free_us:.2f}x free space, real-time factor "
            f"{real_time_factor:.2f}"
        )
    if loop.cell.cell_planes is not None:
        print(f"  of the loop, placing the cells' planes: {placing_us(loop):.1f} us/step")
    if loop.cell.cell_penalty is not None:
        print(f"  of the loop, the cells' penalty forces: {pressing_us(loop):.1f} us/step")
    if args.job is not None:
        print(job_speed(args.job))


def logged(loop: TrialLoop, config: TrialConfig, folder: Path) -> LogWriter:
    """The log a run writes, every row (``sim.log_every`` = 1), with the ground truth added to
    each block before it is flushed, as ``TrialRun`` writes it (in the log's own thread)."""
    cell = loop.cell
    return LogWriter(
        folder / LOG_FILE, log_columns(cell.arm.qpos_adr.size),
        log_meta(config, cell.job, cell.arm.joint_names), before_flush=loop.ground_truth,
        background=True,
    )  # fmt: skip


def compiled_sweep_us(loop: TrialLoop, writer: LogWriter, steps: int) -> float:
    """Microseconds per control step of ``steps`` steps as a run takes them: the compiled
    sweep's chunks, and in Python the steps it hands back."""
    start_steps = loop.steps
    began = time.perf_counter()
    while loop.steps - start_steps < steps:
        ran, begun = loop.fast.run(writer, steps - (loop.steps - start_steps))
        if ran == 0 or begun:
            writer.append(loop.step(interrupt=False, begun=begun))
    return (time.perf_counter() - began) / (loop.steps - start_steps) * 1e6


def placing_us(loop: TrialLoop, repeats: int = 2000) -> float:
    """Microseconds the loop spends each step putting the cells' planes under them
    (``sim.contact``), in the sweep's last pose."""
    start = time.perf_counter()
    for _ in range(repeats):
        loop.cell.place_cell_planes(loop.data)
    return (time.perf_counter() - start) / repeats * 1e6


def pressing_us(loop: TrialLoop, repeats: int = 2000) -> float:
    """Microseconds the loop spends each step on the cells' penalty forces (``sim.penalty``;
    their sensors' writing after the step, a few additions, left out), in the sweep's last
    pose (each press writes the same forces again)."""
    start = time.perf_counter()
    for _ in range(repeats):
        loop.cell.press_cells(loop.data)
    return (time.perf_counter() - start) / repeats * 1e6


COLD_WARM_UP = (
    "import cabclean.sim.trial, cabclean.stack; from cabclean.jit import warm_up; print(warm_up())"
)


def cold_warm_up_s() -> float:
    """The seconds ``warm_up`` takes in a new process whose kernel cache is an empty folder."""
    with tempfile.TemporaryDirectory() as empty:
        done = subprocess.run(
            [sys.executable, "-c", COLD_WARM_UP], env={**os.environ, "NUMBA_CACHE_DIR": empty},
            capture_output=True, text=True, check=True,
        )  # fmt: skip
    return float(done.stdout.split()[-1])


BLOCK_STEPS = 500  # the three loops are timed side by side in blocks of this many steps

REDUCED_FRONT = ["prior.width_m=1.0", "prior.bottom_m=0.9", "surface.wash_line_m=1.3"]


def job_speed(which: str) -> str:
    """One whole-front job, quiet: its simulated and wall time and their ratio."""
    overrides = [*(REDUCED_FRONT if which == "reduced" else []), "output.report=false"]
    config = load_config(None, [*overrides, "output.images=false"])
    with tempfile.TemporaryDirectory() as folder:
        timing = run_trial(config, Path(folder), progress=False).metrics["timing"]
    return (
        f"{which} whole-front job: {timing['sim_time_s']:.1f} s simulated in "
        f"{timing['wall_time_s']:.1f} s ({timing['jit_warmup_s']:.2f} s of it the kernels' "
        f"warm-up), real-time factor {timing['real_time_factor']:.2f}"
    )


if __name__ == "__main__":
    main()
