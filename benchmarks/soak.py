"""A soak: many short single-patch trials of random surfaces, faults and tasks, and invariants.

Each trial draws from ``--seed`` and its index (so any one is reproduced alone): a surface of
every kind with random shape parameters (steps, gaps and offsets among them; heightmap and mesh
surfaces are written into the soak folder), a combination of faults, a force set point, a speed
and a region inside the default patch (where the default arm's placement from its default base
is known to hold), with the wash line drawn just above it (the plan's margin
``task.wash_line_margin_m`` and up to 2 cm more). The
trials run through the sweep engine (``cabclean.sweep.run_sweep``: local processes or Dask),
each in its own folder, so a rerun into the same folder runs only what is missing. Then every
trial is checked against the invariants:

- the trial ended ``completed``, ``completed_with_skips`` (its stops recovered from:
  ``task.recovery.tries`` is ``--tries``, 2 unless told) or ``aborted``: no exception escaped
  (no ``error`` row);
- its folder holds a readable ``trial.parquet`` and ``metrics.json``;
- an abort's reason is one of ``cabclean.stop_reasons.STOP_REASONS``;
- the true total contact force (``safety.total``: the net force's magnitude, not its normal
  part alone) stays above the safety limit no longer than ``ALLOWANCE_S`` at a stretch and
  passes it by no more than ``ALLOWANCE_FRACTION`` of it; a figure missing from
  ``metrics.json`` breaks it too. The monitor judges the force the sensor read at the end of
  the step before (the tool's inertia removed across its axis), so a force that rises past the
  limit does so for a step unseen, and an abort's release then unloads the pad within a few
  milliseconds: seed 1, trial 166 (a first contact on a surface 2.8x stiffer, 28.4 N) is over
  the limit for 8 ms, by 5.4 % at most. The one excuse is a dropout that holds the last
  reading, located on the log (``blind_window_s``): a frozen reading cannot be told from a
  steady one, so the monitor is blind while it lasts, and the force may rise meanwhile as it
  will. A stretch over the limit that meets that window may be longer by the dropout's length,
  and its peak is not bounded: trial 143 (a snag in a 1.7 cm gap at 0.29 m/s) is over the
  limit for 29 ms, by 52 %, behind a 25.9 ms dropout;
- no part of the pad in contact (the highest face corner of a sponge cell whose touch sensor
  reads a force, ``true_contact_top_m``) rises above the wash line.

With ``--depot`` (issue 32, item 5) a share ``FRONT_SHARE`` of the trials are whole jobs on a
reduced front (``tests/test_job.py``'s: the default cab's prior cut to 1.0 m wide, two stations
on the rail, of one patch each or, with its bottom edge drawn lower, two): the true cab is drawn
(its plan radius, lean, headlights) and lies up to ``CAB_OFF_PRIOR_M`` behind its prior along the
normal, with the faults of a patch, or, a share ``IDEAL_FRONT_SHARE`` of them, none. Every other
trial also draws the depot cell's
realism items, each on with probability one in three: the controller's model in error
(``faults.model_error``), the joints' friction, the sensor's kind and the RTDE link's timing
(jitter, late packets, missed cycles). The patches' own draws are those of the soak without it,
so its figures stay comparable. A front adds an invariant: a job killed with SIGKILL at a
random moment after its first patch's checkpoint and resumed (``cabclean run --resume``)
reaches the soil map of the run never stopped, within a soil cell (``resume_breaks``), checked
on the first ``--resumes`` fronts that completed on a deterministic cell (no faults drawn).

Ctrl-C or SIGTERM stops the soak as it stops a sweep: the running trials retract and keep their
logs, the count of unfinished ones is printed, and a rerun into the same folder runs only those.
A trial that breaks one is written to ``OUT/breaks/NAME.yaml`` (its resolved configuration; the
seed and index in its name), to become a regression test. The table goes to ``OUT/soak.md``.

Every trial also gets ``FIXED`` after its draw (``--job-defaults``: not): the gap feel
(``task.gap_feel``, not on the UR's built-in sensor), the adaptive first contact
(``task.adaptive_contact``), a first pass at 0.05 m/s (``task.first_pass_speed_m_s``) and the
F/T sensor checked against the joint torques' force (``safety.force_disagreement_factor``).

    python benchmarks/soak.py --trials 300 --seed 1 [--workers 2] [--scheduler tcp://...]
                              [--tries 2] [--set KEY=VALUE] [--depot [--resumes 3]]
                              [--job-defaults]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.ndimage import binary_dilation

from cabclean.config import ConfigError, TaskConfig, TrialConfig, dump_config, load_config
from cabclean.log import PHASES, TrialLog, read_log
from cabclean.metrics.coverage import CLEAN_BELOW, load_soil
from cabclean.metrics.job import sample_s
from cabclean.metrics.recovery import PATCH_DONE as COMPLETED
from cabclean.metrics.score import STATUSES
from cabclean.planning.touch_map import grid_faces
from cabclean.run_files import (
    CHECKPOINT_FILE,
    CONFIG_FILE,
    LOG_FILE,
    METRICS_FILE,
    PARTS_DIR,
    SOIL_FILE,
)
from cabclean.stop_reasons import stop_kind
from cabclean.sweep import SweepPoint, run_sweep, sigterm_as_interrupt, unfinished

ALLOWANCE_S = 0.010  # the true total force may stay over the limit this long at a stretch ...
ALLOWANCE_FRACTION = 0.1  # ... and pass it by this much of it (see the module's docstring)
CLOSE_FRACTION = 0.9  # a peak above this fraction of the limit counts as "came close"
KINDS = ("plane", "cylinder", "wavy", "cab_front", "heightmap", "mesh")
PATCH = {"u_min_m": 0.32, "u_max_m": 0.92, "v_min_m": 0.90, "v_max_m": 1.30}  # the default
FRONT_SHARE = 0.25  # with --depot, this share of the trials are whole jobs on a reduced front
REDUCED_FRONT = ["task.scope=front", "prior.width_m=1.0", "surface.wash_line_m=1.3"]
IDEAL_FRONT_SHARE = 1 / 3  # of the fronts, this share on the ideal cell (no fault drawn)
FRONT_BOTTOMS_M = (0.9, 0.6)  # the reduced front's bottom edge: one patch a station, or two
CAB_OFF_PRIOR_M = 0.10  # the true cab lies up to this far behind its prior along the normal
JOINT_FRICTION_NM = (8.0, 8.0, 6.0, 2.0, 2.0, 2.0)  # a UR10e's joints (BENCHMARKS, issue 31)
JOINT_VISCOUS_NM_S = (10.0, 10.0, 6.0, 2.0, 2.0, 2.0)
SENSOR_KINDS = ("ideal", "external", "ur_builtin")
KILL_AFTER_S = 0.3  # a resume's kill comes up to this long after its first checkpoint
# Every trial's keys after its draw (unless --job-defaults): the gap felt as the pad reaches it,
# the first contact adapted to the stiffness felt, a first pass over unfelt ground slow
# enough that the arm's momentum after a snag's stop carries the force little past the limit,
# and the sensor's force checked against the joint torques' (a drifting sensor).
FIXED = (
    "task.gap_feel=true", "task.adaptive_contact=true", "task.first_pass_speed_m_s=0.05",
    "safety.force_disagreement_factor=0.15",
)  # fmt: skip
NOISY_MOMENTS = "sensor.kind=ur_builtin"  # the gap feel would read this sensor's noise as gaps


def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return round(float(rng.uniform(low, high)), 4)


def draw(seed: int, index: int, surfaces_dir: Path, depot: bool = False) -> list[str]:
    """The ``--set`` overrides of trial ``index``: surface, faults, task, region, wash line;
    with ``depot`` a reduced front instead for a share ``FRONT_SHARE`` of the indices, and the
    depot cell's realism items (``_realism``) for all, each from its own stream of the seed."""
    if depot and np.random.default_rng([seed, index, 1]).random() < FRONT_SHARE:
        rng = np.random.default_rng([seed, index, 2])
        if rng.random() < IDEAL_FRONT_SHARE:  # no fault: a resume must repeat it
            return _front(rng, index)
        return [*_front(rng, index), *_faults(rng), *_realism(seed, index)]
    sets = _patch(np.random.default_rng([seed, index]), index, surfaces_dir)
    return [*sets, *_realism(seed, index)] if depot else sets


def _patch(rng: np.random.Generator, index: int, surfaces_dir: Path) -> list[str]:
    """A single patch's overrides (``draw``)."""
    kind = KINDS[int(rng.integers(len(KINDS)))]
    sets = ["task.scope=patch", "output.report=false", "output.images=false", f"sim.seed={index}"]
    sets += _surface(rng, kind, surfaces_dir / f"{index:04d}")
    sets += _faults(rng)
    sets += [
        f"task.force_n={_uniform(rng, 10.0, 30.0)}",
        f"task.speed_m_s={_uniform(rng, 0.05, 0.3)}",
    ]
    width_m, height_m = _uniform(rng, 0.15, 0.35), _uniform(rng, 0.12, 0.25)
    u_min = _uniform(rng, PATCH["u_min_m"], PATCH["u_max_m"] - width_m)
    v_min = _uniform(rng, PATCH["v_min_m"], PATCH["v_max_m"] - height_m)
    region = {"u_min_m": u_min, "u_max_m": round(u_min + width_m, 4),
              "v_min_m": v_min, "v_max_m": round(v_min + height_m, 4)}  # fmt: skip
    margin_m = TaskConfig().wash_line_margin_m  # the pad's upper edge reaches the region's top
    wash_line_m = round(region["v_max_m"] + margin_m + _uniform(rng, 0.0, 0.02), 4)
    return [*sets, "task.region=" + json.dumps(region), f"surface.wash_line_m={wash_line_m}"]


def _front(rng: np.random.Generator, index: int) -> list[str]:
    """A whole job on the reduced front: the true cab drawn and off its prior, the set point
    and the speed as a patch's."""
    bottom_m = FRONT_BOTTOMS_M[int(rng.integers(len(FRONT_BOTTOMS_M)))]
    return [
        *REDUCED_FRONT, f"prior.bottom_m={bottom_m}", "output.report=false",
        "output.images=false", f"sim.seed={index}", "surface.kind=cab_front",
        f"surface.cab_front.plan_radius_m={_uniform(rng, 3.0, 5.0)}",
        f"surface.cab_front.slope_start_m={_uniform(rng, 1.2, 1.6)}",
        f"surface.cab_front.slope_deg={_uniform(rng, 5.0, 20.0)}",
        f"surface.cab_front.headlight_u_m={_uniform(rng, 0.2, 0.6)}",
        f"surface.cab_front.headlight_v_m={_uniform(rng, 0.8, 1.2)}",
        f"surface.cab_front.headlight_bulge_m={_uniform(rng, 0.0, 0.025)}",
        f"surface.depth_offset_m={_uniform(rng, 0.0, CAB_OFF_PRIOR_M)}",
        f"task.force_n={_uniform(rng, 10.0, 30.0)}",
        f"task.speed_m_s={_uniform(rng, 0.05, 0.3)}",
    ]  # fmt: skip


def _realism(seed: int, index: int) -> list[str]:
    """The depot cell's realism items, each on with probability one in three: the model's
    error, the joints' friction, the sensor's kind, the RTDE link's timing."""
    rng = np.random.default_rng([seed, index, 3])
    sets = []
    if rng.random() < 1 / 3:
        sets += [f"faults.model_error={_uniform(rng, 0.0, 0.1)}",
                 f"faults.model_error_seed={index}"]  # fmt: skip
    if rng.random() < 1 / 3:
        share = _uniform(rng, 0.0, 1.0)
        sets += [
            f"faults.joint_friction_nm={[round(share * f, 3) for f in JOINT_FRICTION_NM]}",
            f"faults.joint_viscous_nm_s={[round(share * f, 3) for f in JOINT_VISCOUS_NM_S]}",
        ]
    if rng.random() < 1 / 3:
        sets.append(f"sensor.kind={SENSOR_KINDS[int(rng.integers(len(SENSOR_KINDS)))]}")
    if rng.random() < 1 / 3:
        sets += [f"faults.delay_jitter_s={_uniform(rng, 0.0, 0.0005)}",
                 f"faults.late_packet_rate={_uniform(rng, 0.0, 0.02)}",
                 f"faults.missed_cycle_rate={_uniform(rng, 0.0, 0.02)}"]  # fmt: skip
    return sets


def fixed_keys(drawn: list[str]) -> list[str]:
    """``FIXED`` for a draw: without the gap feel on the UR's built-in sensor, whose moments
    are too noisy for it (docs/design.md)."""
    if NOISY_MOMENTS in drawn:
        return [key for key in FIXED if not key.startswith("task.gap_feel=")]
    return list(FIXED)


def deterministic(sets: list[str]) -> bool:
    """Whether a draw's cell is the ideal one (no fault, no realism item): a run repeats."""
    return not any(item.startswith(("faults.", "sensor.")) for item in sets)


def _surface(rng: np.random.Generator, kind: str, stem: Path) -> list[str]:
    """The surface's kind and random shape within the documented ranges.

    The robot is told the default ``prior.*`` (the default cab's coarse front) on a cab front,
    whatever plan radius is drawn, and a flat plate at depth 0 on every other kind, which no
    drawn shape lies nearer than (a step towards the robot aside, which it is never told).
    """
    sets = [f"surface.kind={kind}"]
    if kind != "cab_front":
        sets += ["prior.plan_radius_m=null", "prior.slope_deg=0"]
    if kind == "cylinder":
        sets.append(f"surface.cylinder_radius_m={_uniform(rng, 0.9, 3.0)}")
    elif kind == "wavy":
        sets += [f"surface.wavy_amplitude_m={_uniform(rng, 0.0, 0.01)}",
                 f"surface.wavy_wavelength_m={_uniform(rng, 0.3, 0.8)}"]  # fmt: skip
    elif kind == "cab_front":
        sets += [f"surface.cab_front.plan_radius_m={_uniform(rng, 3.0, 5.0)}",
                 f"surface.cab_front.headlight_u_m={_uniform(rng, 0.4, 0.9)}",
                 f"surface.cab_front.headlight_v_m={_uniform(rng, 0.95, 1.25)}",
                 f"surface.cab_front.headlight_bulge_m={_uniform(rng, 0.0, 0.025)}"]  # fmt: skip
    elif kind in ("heightmap", "mesh"):
        sets.append(f"surface.file={_write_surface_file(rng, kind, stem)}")
    if rng.random() < 0.3:
        sets.append(f"surface.depth_offset_m={_uniform(rng, 0.0, 0.02)}")
    if rng.random() < 0.25:
        sets += [f"surface.step_m={_uniform(rng, -0.01, 0.01)}",
                 f"surface.step_u_m={_uniform(rng, 0.4, 0.85)}"]  # fmt: skip
    if rng.random() < 0.2:
        sets += [f"surface.gap_width_m={_uniform(rng, 0.005, 0.03)}",
                 f"surface.gap_u_m={_uniform(rng, 0.4, 0.85)}"]  # fmt: skip
    return sets


def _bumps_m(rng: np.random.Generator, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A smooth random depth map: a tilt and three Gaussian bumps of at most 1 cm."""
    depth = _uniform(rng, -0.02, 0.02) * (u - 0.62) + _uniform(rng, -0.02, 0.02) * (v - 1.10)
    for _ in range(3):
        u0, v0 = _uniform(rng, 0.3, 0.95), _uniform(rng, 0.85, 1.35)
        width, height = _uniform(rng, 0.08, 0.3), _uniform(rng, -0.01, 0.01)
        depth = depth + height * np.exp(-((u - u0) ** 2 + (v - v0) ** 2) / (2 * width**2))
    return depth - depth.min()


def _write_surface_file(rng: np.random.Generator, kind: str, stem: Path) -> Path:
    """A depth map (.npy) over the default patch surface, or the same as an STL mesh."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    u, v = np.meshgrid(np.linspace(-0.18, 1.42, 81), np.linspace(0.40, 1.80, 71))
    depth = _bumps_m(rng, u, v)
    if kind == "heightmap":
        path = stem.with_suffix(".npy")
        np.save(path, depth)
        return path
    # the mesh a little larger than the patch, in world axes: x = depth, y = u, z = v
    u, v = np.meshgrid(np.linspace(-0.25, 1.49, 88), np.linspace(0.33, 1.87, 78))
    depth = _bumps_m(rng, u, v)
    vertices = np.column_stack([depth.ravel(), u.ravel(), v.ravel()])
    faces = grid_faces(*u.shape)
    path = stem.with_suffix(".stl")
    trimesh.Trimesh(vertices, faces).export(path)
    return path


def _faults(rng: np.random.Generator) -> list[str]:
    """A random combination of faults, each on with probability one in three."""
    choices = {
        "faults.force_noise_std_n": lambda: _uniform(rng, 0.0, 1.5),
        "faults.force_bias_n": lambda: _uniform(rng, -3.0, 3.0),
        "faults.force_drift_n_per_s": lambda: _uniform(rng, -0.5, 0.5),
        "faults.dropout_s": lambda: _uniform(rng, 0.0, 0.05),
        "faults.dropout_mode": lambda: ["hold", "nan"][int(rng.integers(2))],
        "faults.delay_s": lambda: [0.001, 0.002][int(rng.integers(2))],
        "faults.stiffness_scale": lambda: _uniform(rng, 0.5, 3.0),
        "faults.friction_scale": lambda: _uniform(rng, 0.5, 2.0),
        "faults.payload_kg": lambda: _uniform(rng, 0.0, 1.5),
    }
    return [f"{key}={value()}" for key, value in choices.items() if rng.random() < 1 / 3]


def check(folder: Path, row: dict[str, Any], config: TrialConfig) -> list[str]:
    """The invariants a trial breaks (see the module docstring); empty if none."""
    if row["status"] not in STATUSES:
        return [f"the trial raised: {row.get('abort_reason')}"]
    broken = []
    try:
        log = read_log(folder / LOG_FILE)
        metrics = json.loads((folder / METRICS_FILE).read_text())
    except (OSError, ValueError) as exc:
        return [f"unreadable log or metrics: {type(exc).__name__}: {exc}"]
    reason = metrics.get("abort_reason")
    if metrics["status"] == "aborted" and (reason is None or stop_kind(reason) is None):
        broken.append(f"an abort reason outside the documented list: {reason!r}")
    broken += _force_breaks(metrics, log, config)
    heights_m = log["true_contact_top_m"]  # the highest corner of a sponge cell in contact
    if np.isfinite(heights_m).any() and np.nanmax(heights_m) > config.surface.wash_line_m:
        broken.append(f"the pad in contact at {np.nanmax(heights_m):.3f} m, above the wash line")
    return broken


def blind_window_s(log: TrialLog, config: TrialConfig) -> tuple[float, float] | None:
    """When a dropout holding the last reading blinded the monitor, on the log's clock: from
    ``faults.dropout_at_s`` after the sweep's first step, for ``faults.dropout_s``
    (``sim.faults.SensorFaults``); None if none did (no such fault, or no sweep)."""
    faults = config.faults
    sweeping = np.flatnonzero(log["phase"] == PHASES.index("sweep"))
    if faults.dropout_mode != "hold" or faults.dropout_s == 0.0 or sweeping.size == 0:
        return None
    start_s = float(log["t_s"][sweeping[0]]) + faults.dropout_at_s
    return start_s, start_s + faults.dropout_s


def blind_stretch(
    log: TrialLog, limit_n: float, window_s: tuple[float, float] | None
) -> tuple[float, float]:
    """The true total force's longest stretch over ``limit_n`` that meets the blind window, and
    the highest force over the stretches that do, from the log (0 and 0 if none)."""
    total_n = np.linalg.norm(log.stack("true_fx_n", "true_fy_n", "true_fz_n"), axis=1)
    over = np.nan_to_num(total_n, nan=-np.inf) > limit_n
    edges = np.flatnonzero(np.diff(np.r_[0, over.astype(np.int8), 0]))
    longest_s, peak_n = 0.0, 0.0
    if window_s is None:
        return longest_s, peak_n
    t_s = log["t_s"]
    for first, end in zip(edges[::2], edges[1::2], strict=True):
        if t_s[first] < window_s[1] and t_s[end - 1] >= window_s[0]:
            longest_s = max(longest_s, (end - first) * sample_s(log))
            peak_n = max(peak_n, float(total_n[first:end].max()))
    return longest_s, peak_n


def _force_breaks(metrics: dict[str, Any], log: TrialLog, config: TrialConfig) -> list[str]:
    """The true total force's invariant (the module's docstring); a missing figure breaks it."""
    safety = metrics.get("safety") or {}
    total = safety.get("total") or {}
    limit_n, peak_n = safety.get("limit_n"), total.get("max_n")
    longest_s = total.get("longest_over_limit_s")
    if limit_n is None or peak_n is None or longest_s is None:
        return ["no true total force figure (safety.limit_n, safety.total.max_n and "
                "longest_over_limit_s)"]  # fmt: skip
    window_s = blind_window_s(log, config)
    blind_longest_s, blind_peak_n = blind_stretch(log, limit_n, window_s)
    blind_length_s = 0.0 if window_s is None else window_s[1] - window_s[0]
    broken = []
    if peak_n > (1.0 + ALLOWANCE_FRACTION) * limit_n and blind_peak_n < peak_n:
        broken.append(f"true total force {peak_n:.1f} N, limit {limit_n:.1f} N")
    excused = longest_s <= blind_longest_s and longest_s <= ALLOWANCE_S + blind_length_s
    if longest_s > ALLOWANCE_S and not excused:
        broken.append(f"true total force over the limit for {longest_s} s")
    return broken


def cells_apart(ours: np.ndarray, theirs: np.ndarray) -> int:
    """How many cells one of two soil maps' masks of cleaned cells holds (or leaves) more than a
    cell (8-neighbours) from every cell the other holds (leaves)."""
    near = np.ones((3, 3), bool)
    return sum(
        int(np.count_nonzero(a & ~binary_dilation(b, near)))
        for a, b in ((ours, theirs), (theirs, ours), (~ours, ~theirs), (~theirs, ~ours))
    )


def resume_breaks(sets: list[str], whole_dir: Path, out: Path, seed: int) -> list[str]:
    """A front run again into ``out`` in its own process, killed with SIGKILL a random moment
    (seeded by ``seed``) up to ``KILL_AFTER_S`` after its first patch's checkpoint, then resumed:
    what it breaks against the run in ``whole_dir``, never stopped (its status, or a cell of
    its soil map cleaned, or left, more than a cell from where that run's were)."""
    shutil.rmtree(out, ignore_errors=True)
    command = [sys.executable, "-m", "cabclean.cli", "run"]
    process = subprocess.Popen(
        [*command, "--out", str(out), *(arg for item in sets for arg in ("--set", item))],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    while not (out / PARTS_DIR / CHECKPOINT_FILE).exists():
        if process.poll() is not None:
            return [f"the run to be killed ended before its checkpoint ({process.returncode})"]
        time.sleep(0.01)
    time.sleep(random.Random(seed).uniform(0.0, KILL_AFTER_S))
    if process.poll() is not None:
        return ["the run to be killed ended before the kill"]
    process.send_signal(signal.SIGKILL)
    process.wait()
    resumed = subprocess.run(
        [*command, "--resume", str(out)], capture_output=True, text=True, check=False
    )
    if not (out / METRICS_FILE).is_file():
        return [f"the resume left no metrics (exit {resumed.returncode})"]
    status = json.loads((out / METRICS_FILE).read_text())["status"]
    whole_status = json.loads((whole_dir / METRICS_FILE).read_text())["status"]
    broken = [] if status == whole_status else [f"resumed {status}, never stopped {whole_status}"]
    ours = load_soil(out / SOIL_FILE).remaining < CLEAN_BELOW
    theirs = load_soil(whole_dir / SOIL_FILE).remaining < CLEAN_BELOW
    if ours.shape != theirs.shape:
        return [*broken, "the resumed soil map's grid is not the uninterrupted one's"]
    apart = cells_apart(ours, theirs)
    if apart:
        broken.append(f"the resumed soil map is off the uninterrupted one at {apart} cells")
    return broken


def summary(
    rows: list[dict[str, Any]], breaks: dict[str, list[str]], ran: int, wall_s: float,
    resumed: int = 0,
) -> str:  # fmt: skip
    """The soak's table in Markdown; ``resumed``: how many fronts were killed and resumed."""
    completed = [row for row in rows if row["status"] in COMPLETED]
    skips = sum(row["status"] == "completed_with_skips" for row in rows)
    kinds = Counter(
        stop_kind(row["abort_reason"]) or row["abort_reason"]
        for row in rows
        if row["status"] == "aborted"
    )
    peaks = [row["peak_fraction"] for row in rows if row["peak_fraction"] is not None]
    coverage = [row["coverage.covered_fraction"] for row in completed
                if row["coverage.covered_fraction"] is not None]  # fmt: skip
    fronts = [row for row in rows if row.get("scope") == "front"]
    jobs = [
        f"Of them {len(fronts)} whole jobs on a reduced front, "
        f"{sum(row['status'] in COMPLETED for row in fronts)} completed; {resumed} killed after "
        "their first patch and resumed."
    ]
    lines = [
        f"{len(rows)} trials ({ran} run now in {wall_s / 60:.1f} min, the rest read back from "
        f"the folder); {len(completed)} completed ({skips} with skips), "
        f"{len(rows) - len(completed)} aborted; {len(breaks)} broke an invariant.",
        *(jobs if fronts else []),
        "",
        "| ended | trials |",
        "|---|---|",
        f"| completed | {len(completed) - skips} |",
        f"| completed with skips | {skips} |",
        *(f"| aborted: {kind} | {count} |" for kind, count in kinds.most_common()),
        "",
        f"Largest true total force against the limit: {max(peaks, default=math.nan):.3f}x; "
        f"{sum(peak > CLOSE_FRACTION for peak in peaks)} trials above {CLOSE_FRACTION}x. "
        f"Worst coverage among completed trials: {min(coverage, default=math.nan):.4f}.",
    ]
    for name, broken in breaks.items():
        lines.append(f"- {name}: {'; '.join(broken)}")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT")
    parser.add_argument("--out", type=Path, default=Path("runs/soak"))
    parser.add_argument(
        "--tries", type=int, default=2,
        help="task.recovery.tries for every trial (jobs recover from their stops); 0: none",
    )  # fmt: skip
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="a configuration key for every trial, after its draw, --tries and FIXED",
    )  # fmt: skip
    parser.add_argument(
        "--job-defaults", action="store_true",
        help=f"leave out the keys every trial gets after its draw: {', '.join(FIXED)}",
    )  # fmt: skip
    parser.add_argument(
        "--depot", action="store_true",
        help=f"a share {FRONT_SHARE} of whole jobs on a reduced front, the depot cell's realism",
    )  # fmt: skip
    parser.add_argument(
        "--resumes", type=int, default=3,
        help="with --depot: kill and resume this many fronts that completed on an ideal cell",
    )  # fmt: skip
    args = parser.parse_args()
    out = args.out.resolve()
    points, drawn = [], {}
    for index in range(args.trials):
        drawn_keys = draw(args.seed, index, out / "surfaces", args.depot)
        fixed = [] if args.job_defaults else fixed_keys(drawn_keys)
        overrides = [*drawn_keys, f"task.recovery.tries={args.tries}", *fixed, *args.set]
        try:
            config = load_config(None, overrides)
        except ConfigError as exc:  # a draw outside what the configuration admits is a defect
            parser.error(f"trial {index} draws an invalid configuration: {exc}")
        points.append(SweepPoint(f"seed{args.seed}-{index:04d}", {"index": index}, config))
        drawn[points[-1].name] = overrides
    ran = len(unfinished(points, out))
    start_s = time.perf_counter()
    try:
        with sigterm_as_interrupt():
            rows = run_sweep(points, out, args.workers, args.scheduler)
    except KeyboardInterrupt:
        left = unfinished(points, out)
        raise SystemExit(
            f"interrupted: {len(points) - len(left)} of {len(points)} trials finished, "
            f"{len(left)} unfinished; run again with --out {out} to run only those"
        ) from None
    wall_s = time.perf_counter() - start_s
    by_name = {point.name: point for point in points}
    breaks: dict[str, list[str]] = {}
    for row in rows:
        folder = out / row["folder"]
        metrics_path = folder / METRICS_FILE
        metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
        total = (metrics.get("safety") or {}).get("total") or {}
        row["peak_fraction"] = total.get("max_fraction")
        row["scope"] = by_name[row["folder"]].config.task.scope
        broken = check(folder, row, by_name[row["folder"]].config)
        if broken:
            breaks[row["folder"]] = broken
            (out / "breaks").mkdir(exist_ok=True)
            config_path = folder / CONFIG_FILE
            target = out / "breaks" / f"{row['folder']}.yaml"
            if config_path.is_file():
                shutil.copyfile(config_path, target)
            else:
                target.write_text(dump_config(by_name[row["folder"]].config))
    resumable = [
        row for row in rows
        if row["scope"] == "front" and row["status"] in COMPLETED
        and deterministic(drawn[row["folder"]])
    ][: args.resumes if args.depot else 0]  # fmt: skip
    for row in resumable:
        name = row["folder"]
        broken = resume_breaks(drawn[name], out / name, out / "resumed" / name, args.seed)
        if broken:
            breaks[name] = [*breaks.get(name, []), *broken]
    table = summary(rows, breaks, ran, wall_s, len(resumable))
    (out / "soak.md").write_text(table)
    print(table, end="")


if __name__ == "__main__":
    main()
