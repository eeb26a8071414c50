"""Score a finished trial: every figure of ``metrics.json`` from its log, soil map and images.

The same functions score a simulated trial and a real robot's log. Figures that need ground truth
(the true contact force and surface normal, the soil map, the images) are None when the log lacks
it, and ``missing`` lists every None figure (or whole block) with the reason. The figures follow
the paper's validation criteria (Sec. 4): force mean and spread over the sweep, mean projected
trajectory error, area covered, cleanliness; plus the contact transition (Sec. 3.3), the tool's
tilt against the true normal and the timing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cabclean.config import RegionConfig
from cabclean.log import TrialLog, read_run_log
from cabclean.metrics.alignment import angle_stats, tilt_rad
from cabclean.metrics.coverage import (
    SoilRecord,
    covered_fraction,
    load_soil,
    removed_fraction,
    widest_gap_m,
    wiped_fraction,
)
from cabclean.metrics.excluded import excluded_strips, strips_area_m2
from cabclean.metrics.force import force_stats, per_pass_force_stats
from cabclean.metrics.image import ImagePair, image_covered_fraction, load_images
from cabclean.metrics.job import (
    job_block,
    patch_entries,
    patch_log,
    patch_rows,
    patch_status,
    sample_s,
)
from cabclean.metrics.safety import limit_stats
from cabclean.metrics.scan import ScanTruth, load_scan_truth, scan_error_m, scan_gaps_found
from cabclean.metrics.touch import TouchTruth, load_touch_truth, touch_map_block
from cabclean.metrics.trajectory import distance_to_polyline_m, error_stats, tracking_error_m
from cabclean.metrics.transition import (
    SETTLE_BAND_FRACTION,
    SWEEP_WINDOW_S,
    transition_stats,
    transition_window,
)
from cabclean.planning.touch_map import TouchMapRecord, load_touch_map
from cabclean.run_files import (
    METRICS_FILE,
    SCAN_TRUTH_FILE,
    SOIL_FILE,
    TOUCH_MAP_FILE,
    TOUCH_TRUTH_FILE,
)

METRICS_FORMAT = 1
STATUSES = ("completed", "completed_with_skips", "aborted")

Missing = dict[str, str]  # {"figure": "block" or "block.figure", "reason": "..."}
Block = dict[str, Any]

_NO_SWEEP = "no sweep phase in the log (the trial ended before sweeping)"
_FORCE_KEYS = ("setpoint_n", "mean_n", "std_n", "rms_error_n", "max_n")


def _missing(figure: str, reason: str) -> Missing:
    return {"figure": figure, "reason": reason}


def _missing_all(block: str, keys: tuple[str, ...], reason: str) -> list[Missing]:
    return [_missing(f"{block}.{key}", reason) for key in keys]


def _column(log: TrialLog, name: str) -> np.ndarray:
    """A log column, or NaN throughout when the log lacks it."""
    return log.columns[name] if name in log.columns else np.full(len(log), np.nan)


def _ground_truth(log: TrialLog, names: tuple[str, ...], rows: np.ndarray) -> np.ndarray | None:
    """Ground-truth columns over ``rows``, shape (rows, len(names)); None if the log lacks them.

    They are lacking when ``meta["ground_truth"]`` is false (a real robot's log), when a column is
    absent, or when every value in the rows is NaN.
    """
    if not log.meta.get("ground_truth", True) or not all(name in log.columns for name in names):
        return None
    values = log.stack(*names)[rows]
    return values if np.isfinite(values).any() else None


def nominal_setpoint_n(log: TrialLog) -> float:
    """The full force set point: ``meta["force_setpoint_n"]``, else the set point column's peak."""
    if "force_setpoint_n" in log.meta:
        return float(log.meta["force_setpoint_n"])
    setpoint = _column(log, "setpoint_n")
    return float(np.nanmax(setpoint)) if np.isfinite(setpoint).any() else math.nan


def _force_block(log: TrialLog, column: str, sweep: np.ndarray, source: str) -> Block:
    """Force figures of one signal over the sweep, turns included, and per pass (Sec. 4)."""
    force_n = _column(log, column)[sweep]
    setpoint_n = nominal_setpoint_n(log)
    stats = force_stats(force_n, setpoint_n)
    per_pass = per_pass_force_stats(force_n, setpoint_n, _column(log, "pass_index")[sweep])
    block: Block = dict.fromkeys(_FORCE_KEYS)
    block["setpoint_n"] = setpoint_n
    if stats is not None:
        block.update({key: getattr(stats, key) for key in _FORCE_KEYS})
    block["samples"] = 0 if stats is None else stats.samples
    block["source"] = source
    block["per_pass"] = [{"pass_index": p.pass_index, **p.stats._asdict()} for p in per_pass]
    return block


def force_blocks(log: TrialLog, sweep: np.ndarray) -> tuple[Block, Block, list[Missing]]:
    """``force`` (true contact force, else the sensor's) and ``force_sensor`` blocks (Sec. 4)."""
    sensor = _force_block(log, "sensor_fz_n", sweep, "sensor")
    if not sweep.any():
        force = _force_block(log, "true_force_n", sweep, "contact")
        return force, sensor, [_missing("force", _NO_SWEEP), _missing("force_sensor", _NO_SWEEP)]
    no_sensor = "the F/T reading is NaN throughout the sweep"
    missing = [] if sensor["samples"] else [_missing("force_sensor", no_sensor)]
    if _ground_truth(log, ("true_force_n",), sweep) is not None:
        return _force_block(log, "true_force_n", sweep, "contact"), sensor, missing
    no_truth = "no ground-truth contact force (true_force_n): these figures are the F/T sensor's"
    missing.append(_missing("force", no_truth if sensor["samples"] else no_sensor))
    return dict(sensor), sensor, missing


def trajectory_block(log: TrialLog, sweep: np.ndarray) -> tuple[Block, list[Missing]]:
    """Projected error against the raster polyline and tracking error, over the sweep (Sec. 4)."""
    projected_keys = ("mean_projected_error_m", "max_projected_error_m")
    tracking_keys = ("mean_tracking_error_m", "max_tracking_error_m")
    block: Block = dict.fromkeys(projected_keys + tracking_keys)
    if not sweep.any():
        return block, [_missing("trajectory", _NO_SWEEP)]
    path_uv_m = np.column_stack([_column(log, "pos_u_m"), _column(log, "pos_v_m")])[sweep]
    reference_uv_m = np.column_stack([_column(log, "ref_u_m"), _column(log, "ref_v_m")])[sweep]
    missing = []
    errors_m = projected_errors_m(log, sweep)
    projected = None if errors_m is None else error_stats(errors_m)
    if projected is None:
        reason = "no raster in the log metadata" if errors_m is None else "no finite contact path"
        missing += _missing_all("trajectory", projected_keys, reason)
    else:
        block.update(zip(projected_keys, projected, strict=True))
    tracking = error_stats(tracking_error_m(path_uv_m, reference_uv_m))
    if tracking is None:
        missing += _missing_all("trajectory", tracking_keys, "no finite path and reference")
    else:
        block.update(zip(tracking_keys, tracking, strict=True))
    return block, missing


def projected_errors_m(log: TrialLog, sweep: np.ndarray) -> np.ndarray | None:
    """Each sweep row's distance to its patch's planned path, in that patch's plane (Sec. 4).

    The path is the raster, ``meta["raster_uv_m"]`` for one patch, each entry's of
    ``meta["patches"]`` for a job; where its corners are blended, the nearer of the raster and
    the curve the reference travels (``path_uv_m`` beside it): a recovery's rest of the raster
    runs its corners exact. None when the metadata has none.
    """
    if "raster_uv_m" in log.meta:
        contact_uv_m = log.stack("pos_u_m", "pos_v_m")[sweep]
        return _distance_to_planned_m(contact_uv_m, log.meta)
    entries = [entry for entry in patch_entries(log) if "raster_uv_m" in entry]
    if not entries:
        return None
    errors_m = []
    for entry in entries:
        rows = sweep & patch_rows(log, int(entry["index"]))
        contact_uv_m = log.stack("pos_u_m", "pos_v_m")[rows]
        errors_m.append(_distance_to_planned_m(contact_uv_m, entry))
    return np.concatenate(errors_m)


def _distance_to_planned_m(contact_uv_m: np.ndarray, entry: dict[str, Any]) -> np.ndarray:
    to_raster_m = distance_to_polyline_m(contact_uv_m, entry["raster_uv_m"])
    if "path_uv_m" not in entry:
        return to_raster_m
    return np.minimum(to_raster_m, distance_to_polyline_m(contact_uv_m, entry["path_uv_m"]))


def alignment_block(log: TrialLog, sweep: np.ndarray) -> tuple[Block, list[Missing]]:
    """Mean and max tilt of the tool axis over the sweep, degrees, from two true normals.

    ``*_tilt_deg``: from the surface normal under the pad centre. ``*_pad_tilt_deg``: from the
    normal of the plane fitted to the surface under the pad's cells, the plane a flat pad can lie
    on; the two differ where the surface curves within the pad's width (a headlight's rim).
    """
    block: Block = dict.fromkeys(
        ("mean_tilt_deg", "max_tilt_deg", "mean_pad_tilt_deg", "max_pad_tilt_deg")
    )
    if not sweep.any():
        return block, [_missing("alignment", _NO_SWEEP)]
    missing: list[Missing] = []
    tool_axis = log.stack("zx", "zy", "zz")[sweep]
    for prefix, columns in (("", "true_n"), ("pad_", "true_pad_n")):
        normal = _ground_truth(log, (f"{columns}x", f"{columns}y", f"{columns}z"), sweep)
        if normal is None:
            missing.append(_missing("alignment", f"no ground-truth surface normal ({columns}*)"))
            continue
        stats = angle_stats(tilt_rad(tool_axis, normal))
        if stats is None:
            missing.append(_missing("alignment", "no finite tool axis where the normal is known"))
            continue
        block[f"mean_{prefix}tilt_deg"] = stats.mean_deg
        block[f"max_{prefix}tilt_deg"] = stats.max_deg
    return block, missing


def transition_block(log: TrialLog) -> tuple[Block, list[Missing]]:
    """Peak, overshoot and settle time from first contact to 0.5 s into the sweep (Sec. 3.3)."""
    block: Block = dict.fromkeys(("peak_force_n", "overshoot_fraction", "settle_time_s", "source"))
    window = transition_window(_column(log, "t_s"), _column(log, "phase"))
    if not window.any():
        return block, [_missing("transition", "no contact phase in the log")]
    truth = _ground_truth(log, ("true_force_n",), window)
    block["source"] = "sensor" if truth is None else "contact"
    force_n = _column(log, "sensor_fz_n" if truth is None else "true_force_n")[window]
    stats = transition_stats(_column(log, "t_s")[window], force_n, nominal_setpoint_n(log))
    if stats is None:
        return block, [_missing("transition", "no finite force or set point at contact")]
    block.update(stats._asdict())
    if stats.settle_time_s is not None:
        return block, []
    reason = (
        f"the force did not stay within ±{SETTLE_BAND_FRACTION:.0%} of the set point "
        f"up to {SWEEP_WINDOW_S} s into the sweep"
    )
    return block, [_missing("transition.settle_time_s", reason)]


def worst_transition(patches: list[Block]) -> Block:
    """The job's transition block: its patches' worst peak, overshoot and settle time.

    ``patch`` names the patch of the highest overshoot; the settle time is None when any patch
    that made contact never settled.
    """
    touched = [patch for patch in patches if patch["transition"]["overshoot_fraction"] is not None]
    block: Block = dict.fromkeys(("peak_force_n", "overshoot_fraction", "settle_time_s", "source"))
    if not touched:
        return {**block, "patch": None}
    worst = max(touched, key=lambda patch: patch["transition"]["overshoot_fraction"])
    settles = [patch["transition"]["settle_time_s"] for patch in touched]
    return {
        "peak_force_n": max(patch["transition"]["peak_force_n"] for patch in touched),
        "overshoot_fraction": worst["transition"]["overshoot_fraction"],
        "settle_time_s": None if None in settles else max(settles),
        "source": worst["transition"]["source"],
        "patch": worst["index"],
    }


def patch_block(log: TrialLog, entry: dict[str, Any], soil: SoilRecord | None) -> Block:
    """One patch's figures (Sec. 4), from its rows and its area of the job's soil map."""
    part = patch_log(log, entry)
    sweep = part.phase_mask("sweep")
    force, _, _ = force_blocks(part, sweep)
    trajectory, _ = trajectory_block(part, sweep)
    alignment, _ = alignment_block(part, sweep)
    transition, _ = transition_block(part)
    area = None if entry.get("area") is None else RegionConfig(**entry["area"])
    excluded = excluded_strips(log.meta)
    covered = None if soil is None else covered_fraction(soil, area, excluded)
    removed = None if soil is None else removed_fraction(soil, area, excluded)
    t_s = part.columns["t_s"]
    return {
        **{key: entry.get(key) for key in ("index", "station", "row", "column", "area", "region")},
        "status": patch_status(part),
        "start_s": float(t_s[0]) if len(t_s) else None,
        "end_s": float(t_s[-1]) if len(t_s) else None,
        "force": {key: force[key] for key in (*_FORCE_KEYS, "samples", "source")},
        "trajectory": trajectory,
        "alignment": alignment,
        "transition": transition,
        "coverage": {"covered_fraction": covered},
        "cleanliness": {"removed_fraction": removed},
    }


_NO_RELIEF = "no felt cell over relief the pad cannot follow (touch_truth.npz relief_m)"
_JOB_REASONS = {
    "cleaned_area_m2": "no covered fraction of the target area (coverage.covered_fraction)",
    "area_rate_m2_per_min": "no area cleaned, or no robot time",
    "target_area_m2": "no target region in the log metadata",
    "wash_line_m": "no wash line in the log metadata",
    "max_contact_height_m": "no contact or sweep phase in the log",
    "max_contact_height_source": "no contact or sweep phase in the log",
    "time_estimate": "the log records no planner's estimate (meta.estimate_s)",
    "time_over_estimate_s": "the log records no planner's estimate (meta.estimate_s)",
}


def job_missing(job: Block) -> list[Missing]:
    """Why each None figure of the ``job`` block is missing."""
    missing = [
        _missing(f"job.{key}", reason) for key, reason in _JOB_REASONS.items() if job[key] is None
    ]
    missing += [
        _missing(f"job.worst.{key}", "no patch has this figure")
        for key, value in job["worst"].items()
        if value is None and not key.endswith("_patch")
    ]
    missing += [
        _missing(f"job.worst.{key}", "no patch has the figure it names")
        for key, value in job["worst"].items()
        if value is None and key.endswith("_patch")
    ]
    return missing


def force_limit_n(log: TrialLog) -> float:
    """The safety limit on the contact force: ``meta["force_limit_n"]``, else 1.5 x set point."""
    return float(log.meta.get("force_limit_n", 1.5 * nominal_setpoint_n(log)))


def safety_block(log: TrialLog) -> tuple[Block, list[Missing]]:
    """Peaks of the true total and normal contact force, and the sensor's, against the limit;
    the arm's links on the vehicle (``links_on_vehicle``).

    Over the whole trial. ``total``: the magnitude of the tool's net contact force, what a
    snag loads the panel with; ``normal``: its part along the true normal under the pad
    centre; ``sensor``: the magnitude of the logged (filtered) F/T force, the one the
    controller used (the supervisor judges the same reading before its low-pass).
    """
    limit = force_limit_n(log)
    step_s = sample_s(log)
    every = np.ones(len(log), dtype=bool)
    net = _ground_truth(log, ("true_fx_n", "true_fy_n", "true_fz_n"), every)
    normal = _ground_truth(log, ("true_force_n",), every)
    sensor = log.stack("sensor_fx_n", "sensor_fy_n", "sensor_fz_n")
    signals = {
        "total": None if net is None else np.linalg.norm(net, axis=1),
        "normal": None if normal is None else normal[:, 0],
        "sensor": np.linalg.norm(sensor, axis=1),
    }
    reasons = {
        "total": "no ground-truth net contact force (true_f*)",
        "normal": "no ground-truth normal contact force (true_force_n)",
        "sensor": "the F/T reading is never finite",
    }
    block: Block = {"limit_n": limit}
    missing = []
    for name, force_n in signals.items():
        stats = None if force_n is None else limit_stats(force_n, limit, step_s)
        block[name] = None if stats is None else stats._asdict()
        if stats is None:
            missing.append(_missing(f"safety.{name}", reasons[name]))
    block["links_on_vehicle"] = links_on_vehicle(log)
    if block["links_on_vehicle"] is None:
        reason = "no ground-truth force of the arm's links on the surface (true_link_force_n)"
        missing.append(_missing("safety.links_on_vehicle", reason))
    return block, missing


def links_on_vehicle(log: TrialLog) -> Block | None:
    """The arm's links (the tool's aside) on the vehicle, over the whole trial: the peak of
    their net contact force (``true_link_force_n``) and the time any touches; None without
    that column."""
    force = _ground_truth(log, ("true_link_force_n",), np.ones(len(log), dtype=bool))
    if force is None or not np.isfinite(force).any():
        return None
    force_n = force[:, 0]
    return {
        "max_n": float(np.nanmax(force_n)),
        "touching_s": float(np.sum(force_n > 0.0)) * sample_s(log),
    }


def _region(log: TrialLog) -> RegionConfig | None:
    region = log.meta.get("region")
    return None if region is None else RegionConfig(**region)


def soil_blocks(log: TrialLog, soil: SoilRecord | None) -> tuple[Block, Block, list[Missing]]:
    """Covered and wiped fractions (``coverage``) and removed ink (``cleanliness``) (Sec. 4),
    on the cleanable cells of the target: outside the features excluded from it
    (``metrics.excluded``), whose area within the target is ``coverage.excluded_m2``."""
    coverage: Block = {"covered_fraction": None, "wiped_fraction": None, "widest_gap_m": None}
    cleanliness: Block = {"removed_fraction": None}
    region, excluded = _region(log), excluded_strips(log.meta)
    if excluded.present:
        coverage["excluded_m2"] = None if region is None else strips_area_m2(excluded, region)
    if soil is None:
        reason = "no soil map (soil.npz); only the simulator keeps one"
    else:
        coverage["covered_fraction"] = covered_fraction(soil, region, excluded)
        coverage["wiped_fraction"] = wiped_fraction(soil, region, excluded)
        cleanliness["removed_fraction"] = removed_fraction(soil, region, excluded)
        coverage["widest_gap_m"] = widest_gap_m(soil, region, excluded)
        if not math.isnan(coverage["covered_fraction"]):
            return coverage, cleanliness, []
        reason = "no soiled cell of the soil map lies in the region"
    missing = _missing_all(
        "coverage", ("covered_fraction", "wiped_fraction", "widest_gap_m"), reason
    )
    return coverage, cleanliness, [*missing, _missing("cleanliness", reason)]


def image_coverage(images: ImagePair | None) -> tuple[float | None, list[Missing]]:
    """The image covered fraction (Sec. 4) and why it is missing, if it is."""
    figure = "coverage.image_covered_fraction"
    if images is None:
        return None, [_missing(figure, "no before/after images with a region mask")]
    if images.clean_rgb is None:
        return None, [_missing(figure, "no clean reference image (clean.png) to set the threshold")]
    fraction = image_covered_fraction(
        images.before_rgb, images.after_rgb, images.mask, clean_rgb=images.clean_rgb
    )
    if math.isnan(fraction):
        return None, [_missing(figure, "no ink inside the mask of the before image")]
    return fraction, []


def timing_block(
    log: TrialLog, wall_time_s: float | None, jit_warmup_s: float = 0.0
) -> tuple[Block, list[Missing]]:
    """Simulated time spanned by the log, control steps, the loop's wall time and their ratio,
    and apart from them the kernels' warm-up before the loop (``cabclean.jit``: compiling them
    on a cold cache, loading them on a warm one)."""
    t_s = _column(log, "t_s")
    sim_time_s = float(t_s[-1] - t_s[0]) if len(t_s) else 0.0
    block: Block = {
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_time_s,
        "jit_warmup_s": jit_warmup_s,
        "control_steps": len(log) * int(log.meta.get("log_every", 1)),
        "real_time_factor": None,
    }
    if wall_time_s is None or wall_time_s <= 0.0:
        return block, [_missing("timing.real_time_factor", "no wall time given")]
    block["real_time_factor"] = sim_time_s / wall_time_s
    return block, []


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers, tuples as lists and NaN or inf as None."""
    if isinstance(value, Mapping):
        return {str(key): json_ready(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(item) for item in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _scan_gaps(scan_truth: ScanTruth | None, meta: Mapping[str, Any]) -> dict[str, Any]:
    """``prior.scan_gaps``: the gaps the job used against the true ones, when they were sought
    in the scan (``metrics.scan``); else nothing."""
    if scan_truth is None or scan_truth.true_gaps is None:
        return {}
    used = excluded_strips(meta)
    return {"scan_gaps": scan_gaps_found(scan_truth.true_gaps, (used.u_m, used.v_m))}


def score_trial(
    log: TrialLog,
    soil: SoilRecord | None = None,
    images: ImagePair | None = None,
    status: str | None = None,
    abort_reason: str | None = None,
    wall_time_s: float | None = None,
    touch: TouchMapRecord | None = None,
    jit_warmup_s: float = 0.0,
    touch_truth: TouchTruth | None = None,
    scan_truth: ScanTruth | None = None,
) -> dict[str, Any]:
    """The metrics.json dict of one trial (Sec. 4 criteria and more), JSON-serialisable.

    ``status`` and ``abort_reason`` default to ``meta["status"]`` (else "completed") and
    ``meta["abort_reason"]``. An empty sweep (a trial aborted before sweeping) gives None
    figures, each listed in ``missing`` with the reason. ``prior.assumed`` is what the robot
    assumed of the surface before it touched it (``meta["prior_assumed"]``; missing from older
    logs); ``prior.scan_error_m``, given ``scan_truth``, how far the shape fitted to the scan
    lay from the true surface over the target (``metrics.scan``).
    """
    status = status or log.meta.get("status", "completed")
    if status not in STATUSES:
        raise ValueError(f"status must be one of {STATUSES}, not {status!r}")
    sweep = log.phase_mask("sweep")
    force, force_sensor, missing = force_blocks(log, sweep)
    trajectory, trajectory_missing = trajectory_block(log, sweep)
    coverage, cleanliness, soil_missing = soil_blocks(log, soil)
    coverage["image_covered_fraction"], image_missing = image_coverage(images)
    patches = [patch_block(log, entry, soil) for entry in patch_entries(log)]
    transition, transition_missing = transition_block(log)
    if len(patches) > 1:
        transition = worst_transition(patches)
        transition_missing = [
            _missing(f"transition.settle_time_s of patch {patch['index']}", "it never settled")
            for patch in patches
            if patch["transition"]["overshoot_fraction"] is not None
            and patch["transition"]["settle_time_s"] is None
        ]
    alignment, alignment_missing = alignment_block(log, sweep)
    safety, safety_missing = safety_block(log)
    timing, timing_missing = timing_block(log, wall_time_s, jit_warmup_s)
    job = job_block(log, patches, coverage["covered_fraction"])
    touch_map = None if touch is None else touch_map_block(log, touch, touch_truth)
    unjudged = "no felt cell of the map" + ("" if touch_truth else ", or no touch_truth.npz")
    touch_missing = (
        [_missing("touch_map", "no touch map (touch_map.npz) or no ground truth to judge it")]
        if touch_map is None
        else [
            _missing(f"touch_map.{key}", _NO_RELIEF if key == "relief_max_error_m" else unjudged)
            for key, value in touch_map.items() if value is None
        ]
    )  # fmt: skip
    assumed = log.meta.get("prior_assumed")
    prior_missing = [] if assumed else [_missing("prior.assumed", "the log does not record it")]
    metrics = {
        "format": METRICS_FORMAT,
        "status": status,
        "abort_reason": abort_reason if abort_reason is not None else log.meta.get("abort_reason"),
        "force": force,
        "force_sensor": force_sensor,
        "trajectory": trajectory,
        "coverage": coverage,
        "cleanliness": cleanliness,
        "transition": transition,
        "alignment": alignment,
        "safety": safety,
        "timing": timing,
        "patches": patches,
        "job": job,
        "touch_map": touch_map,
        "prior": {"assumed": assumed}
        | ({} if scan_truth is None else {"scan_error_m": scan_error_m(scan_truth)})
        | _scan_gaps(scan_truth, log.meta),
        "missing": missing
        + trajectory_missing
        + soil_missing
        + image_missing
        + transition_missing
        + alignment_missing
        + safety_missing
        + timing_missing
        + job_missing(job)
        + touch_missing
        + prior_missing,
    }
    return json_ready(metrics)


def score_run_dir(
    run_dir: Path,
    status: str | None = None,
    abort_reason: str | None = None,
    wall_time_s: float | None = None,
    jit_warmup_s: float = 0.0,
) -> dict[str, Any]:
    """``score_trial`` on a run folder: ``trial.parquet`` (else a stopped job's log parts,
    ``log.read_run_log``), and ``soil.npz``, images, ``touch_map.npz``, ``touch_truth.npz`` and
    ``scan_truth.npz`` if there.

    ``jit_warmup_s``: what the kernels took to compile or load before the loop."""
    run_dir = Path(run_dir)
    log = read_run_log(run_dir)
    soil_path = run_dir / SOIL_FILE
    soil = load_soil(soil_path) if soil_path.is_file() else None
    touch_path = run_dir / TOUCH_MAP_FILE
    touch = load_touch_map(touch_path) if touch_path.is_file() else None
    truth_path = run_dir / TOUCH_TRUTH_FILE
    truth = load_touch_truth(truth_path) if truth_path.is_file() else None
    scan_path = run_dir / SCAN_TRUTH_FILE
    scan = load_scan_truth(scan_path) if scan_path.is_file() else None
    return score_trial(
        log,
        soil,
        load_images(run_dir),
        status,
        abort_reason,
        wall_time_s,
        touch,
        jit_warmup_s,
        truth,
        scan,
    )


def metrics_before_the_loop(abort_reason: str) -> dict[str, Any]:
    """The metrics.json of a run stopped before its control loop began: no log, no figure."""
    missing = _missing("every figure", "the run stopped before its control loop began (no log)")
    return {
        "format": METRICS_FORMAT,
        "status": "aborted",
        "abort_reason": abort_reason,
        "missing": [missing],
    }


def write_metrics(run_dir: Path, metrics: Mapping[str, Any]) -> Path:
    """Write ``metrics.json`` into the run folder as strict JSON (no NaN); returns its path."""
    path = Path(run_dir) / METRICS_FILE
    path.write_text(json.dumps(json_ready(metrics), indent=2, allow_nan=False) + "\n")
    return path


def read_metrics(run_dir: Path) -> dict[str, Any]:
    """Read a run folder's ``metrics.json``."""
    return json.loads((Path(run_dir) / METRICS_FILE).read_text())
