"""A job's log cut into its patches, and the job's time and area rate (Sec. 4 over the front).

A job's log has a ``patch_index`` column and ``meta["patches"]``: each entry gives the patch's
station, its own reference plane, raster region and raster (the plane coordinates of the log's
``pos_*`` and ``ref_*`` columns while it runs), and the area it cleans on the cab's plane. A log
without them (an older log, or a real robot's log of one patch) is one patch.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from cabclean.config import RegionConfig
from cabclean.log import PHASES, TrialLog
from cabclean.metrics.excluded import excluded_strips, strips_area_m2
from cabclean.metrics.trajectory import nearest_on_polyline

TRANSITION_PHASES = ("approach", "contact", "retract", "abort")


def patch_entries(log: TrialLog) -> list[dict[str, Any]]:
    """The patches of ``meta["patches"]``, or one patch made of the top-level metadata."""
    patches = log.meta.get("patches")
    if patches:
        return list(patches)
    return [{"index": 0, "station": 0, "row": 0, "column": 0, "area": log.meta.get("region")}]


def patch_rows(log: TrialLog, index: int) -> np.ndarray:
    """Bool mask of the rows logged while patch ``index`` ran (every row without the column)."""
    if "patch_index" not in log.columns:
        return np.ones(len(log), dtype=bool)
    return np.asarray(log.columns["patch_index"] == index)


def patch_log(log: TrialLog, entry: dict[str, Any]) -> TrialLog:
    """The rows of one patch, with its plane, region and raster (and its blended path) as the
    log's own metadata."""
    rows = patch_rows(log, int(entry["index"]))
    meta = dict(log.meta)
    meta.pop("path_uv_m", None)
    for key in ("plane", "region", "raster_uv_m", "path_uv_m"):
        if key in entry:
            meta[key] = entry[key]
    return TrialLog({name: column[rows] for name, column in log.columns.items()}, meta)


def patch_status(log: TrialLog) -> str:
    """``completed`` (lifted off after its sweep), ``aborted``, ``stopped`` or ``not started``."""
    if len(log) == 0:
        return "not started"
    phases = log.columns["phase"]
    if np.any(phases == PHASES.index("abort")):
        return "aborted"
    if np.any(phases == PHASES.index("retract")):
        return "completed"
    return "stopped"


def _plane(meta: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    plane = meta.get("plane") or {"origin_m": [0.0, 0.0, 0.0], "R_0P": np.eye(3).tolist()}
    return np.asarray(plane["origin_m"], dtype=float), np.asarray(plane["R_0P"], dtype=float)


def front_uv_m(log: TrialLog, rows: np.ndarray) -> np.ndarray:
    """The logged S over ``rows`` on the cab's reference plane, (rows, 2).

    A log without ``meta["plane"]`` has one plane: its ``pos_u_m``, ``pos_v_m``.
    """
    if "plane" not in log.meta:
        return log.stack("pos_u_m", "pos_v_m")[rows]
    origin_m, R_0P = _plane(log.meta)
    return ((log.stack("px_m", "py_m", "pz_m")[rows] - origin_m) @ R_0P)[:, :2]


def planned_path_on_front_uv_m(log: TrialLog, entry: Mapping[str, Any]) -> np.ndarray:
    """A patch's planned path, its raster (the curve it travels, where its corners are
    blended), from its own plane, on the cab's reference plane, (k, 2)."""
    planned = np.asarray(entry.get("path_uv_m", entry.get("raster_uv_m", [])), dtype=float)
    planned = planned.reshape(-1, 2)
    if "plane" not in entry or not len(planned):
        return planned
    patch_origin_m, patch_R = _plane(entry)
    points_0 = patch_origin_m + planned @ patch_R[:, :2].T
    origin_m, R_0P = _plane(log.meta)
    return ((points_0 - origin_m) @ R_0P)[:, :2]


def sample_s(log: TrialLog) -> float:
    """Time one log row stands for: the control period (else the timestep) times ``log_every``."""
    period_s = log.meta.get("control_period_s", log.meta.get("timestep_s", 0.001))
    return float(period_s) * int(log.meta.get("log_every", 1))


def turning_rows(log: TrialLog) -> np.ndarray:
    """Sweep rows whose reference lies on a step between two passes, not on a pass.

    A raster alternates passes and steps, so its odd segments are the steps; each row's
    reference is put on its patch's raster and its nearest segment taken.
    """
    turning = np.zeros(len(log), dtype=bool)
    sweep = log.phase_mask("sweep")
    for entry in patch_entries(log):
        raster = entry.get("raster_uv_m", log.meta.get("raster_uv_m"))
        rows = sweep & patch_rows(log, int(entry["index"]))
        if raster is None or not rows.any():
            continue
        reference_uv_m = log.stack("ref_u_m", "ref_v_m")[rows]
        _, segment = nearest_on_polyline(reference_uv_m, np.asarray(raster))
        turning[np.flatnonzero(rows)] = segment % 2 == 1
    return turning


def time_split_s(log: TrialLog) -> dict[str, float]:
    """The job's time by what the arm did: sweeping passes, turning between them, transitions
    (approach, contact, lift-off, a stop's retract), free moves and rail moves."""
    step_s = sample_s(log)
    phase = log.columns["phase"]
    turning = turning_rows(log)
    sweep = phase == PHASES.index("sweep")
    transition = np.isin(phase, [PHASES.index(name) for name in TRANSITION_PHASES])
    split = {
        "sweep_s": float(np.sum(sweep & ~turning)) * step_s,
        "turn_s": float(np.sum(turning)) * step_s,
        "transition_s": float(np.sum(transition)) * step_s,
        "move_s": float(np.sum(phase == PHASES.index("move"))) * step_s,
        "rail_s": float(np.sum(phase == PHASES.index("rail"))) * step_s,
    }
    split["total_s"] = float(len(log)) * step_s
    return split


def job_block(
    log: TrialLog, patches: list[dict[str, Any]], covered: float | None
) -> dict[str, Any]:
    """``job``: patch and station counts, the time split, the area cleaned and its rate, the
    highest contact against the wash line and each figure's worst patch (``worst``).

    ``time_estimate`` is the planner's time by phase (``meta["estimate_s"]``; None when the log
    has none), under ``time``'s keys; ``time_over_estimate_s`` each phase's measured time less
    the estimate (``over_estimate_s``).

    ``branch_switches`` (``branch_switches``) only when the job plans reconfiguration moves.

    The area cleaned is the covered fraction of the target area (``meta["region"]``) times its
    cleanable area, the features excluded from it (``metrics.excluded``) left out; the rate
    divides it by the whole job's robot time, rail moves and transitions in.
    """
    region = log.meta.get("region")
    area_m2 = (
        None
        if region is None
        else (region["u_max_m"] - region["u_min_m"]) * (region["v_max_m"] - region["v_min_m"])
    )
    times = time_split_s(log)
    cleanable_m2 = area_m2
    excluded = excluded_strips(log.meta)
    if region is not None and area_m2 is not None and excluded.present:
        cleanable_m2 = area_m2 - strips_area_m2(excluded, RegionConfig(**region))
    cleaned_m2 = None if cleanable_m2 is None or covered is None else covered * cleanable_m2
    minutes = times["total_s"] / 60.0
    rate = None if cleaned_m2 is None or minutes <= 0 else cleaned_m2 / minutes
    highest_m, height_source = max_contact_height(log)
    block: dict[str, Any] = {
        "patches": len(patches),
        "patches_completed": sum(patch["status"] == "completed" for patch in patches),
        "stations": int(log.meta.get("stations", 1)),
        "time": times,
        "time_estimate": log.meta.get("estimate_s"),
        "time_over_estimate_s": over_estimate_s(times, log.meta.get("estimate_s")),
        "target_area_m2": area_m2,
        "cleaned_area_m2": cleaned_m2,
        "area_rate_m2_per_min": rate,
        "wash_line_m": log.meta.get("wash_line_m"),
        "max_contact_height_m": highest_m,
        "max_contact_height_source": height_source,
        "worst": worst_patch_figures(patches),
    }
    if "branch_switches" in log.meta:
        block["branch_switches"] = branch_switches(log)
    return block


def branch_switches(log: TrialLog) -> dict[str, Any]:
    """The job's reconfiguration moves onto another IK branch (``meta["branch_switches"]``):
    how many were planned, how many the job made (it reached their patch), and before which
    patches, 0 first."""
    planned = [int(switch["patch"]) for switch in log.meta["branch_switches"]]
    reached = int(np.max(log.columns["patch_index"])) if len(log) else -1
    return {
        "planned": len(planned), "made": sum(p <= reached for p in planned),
        "before_patches": planned,
    }  # fmt: skip


def over_estimate_s(
    times: Mapping[str, float], estimate: Mapping[str, float] | None
) -> dict[str, float] | None:
    """Each phase's measured time less the planner's estimate of it, seconds (None: no estimate).

    An older log's estimate plans the passes and their turns as one ``sweep_s`` (it has no
    ``turn_s``): there the measured turns are counted with the passes.
    """
    if estimate is None:
        return None
    measured = dict(times)
    if "turn_s" not in estimate:
        measured["sweep_s"] += measured.pop("turn_s")
    return {key: measured[key] - estimate[key] for key in measured if key in estimate}


def max_contact_height(log: TrialLog) -> tuple[float | None, str | None]:
    """The highest point of the pad in contact (world z), and where it comes from.

    ``contact``: the simulator's truth, the highest face corner of a sponge cell whose touch
    sensor reads a force (``true_contact_top_m``), over the whole trial. ``pose``: a log without
    it (a real robot's) gives the pad face's highest corner from the tool's pose and the pad's
    size (``pad_top_m``; S itself in an older log) over the contact and sweep phases.
    """
    columns = log.columns
    if log.meta.get("ground_truth", True) and "true_contact_top_m" in columns:
        heights_m = columns["true_contact_top_m"]
        if np.isfinite(heights_m).any():
            return float(np.nanmax(heights_m)), "contact"
    in_contact = np.isin(columns["phase"], [PHASES.index("contact"), PHASES.index("sweep")])
    heights_m = columns["pad_top_m" if "pad_top_m" in columns else "pz_m"][in_contact]
    heights_m = heights_m[np.isfinite(heights_m)]
    return (float(np.max(heights_m)), "pose") if heights_m.size else (None, None)


WORST_OF = (  # (figure of the job's worst patch, block and key of a patch, the worst is the max)
    ("force_std_n", "force", "std_n", True),
    ("mean_projected_error_m", "trajectory", "mean_projected_error_m", True),
    ("max_projected_error_m", "trajectory", "max_projected_error_m", True),
    ("mean_tracking_error_m", "trajectory", "mean_tracking_error_m", True),
    ("mean_pad_tilt_deg", "alignment", "mean_pad_tilt_deg", True),
    ("max_pad_tilt_deg", "alignment", "max_pad_tilt_deg", True),
    ("overshoot_fraction", "transition", "overshoot_fraction", True),
    ("covered_fraction", "coverage", "covered_fraction", False),
    ("removed_fraction", "cleanliness", "removed_fraction", False),
)


def worst_patch_figures(patches: list[dict[str, Any]]) -> dict[str, Any]:
    """Each figure's worst value over the patches, and which patch it is (``*_patch``)."""
    worst: dict[str, Any] = {}
    for name, block, key, highest in WORST_OF:
        values = [
            (patch[block][key], patch["index"])
            for patch in patches
            if patch.get(block) and patch[block].get(key) is not None
        ]
        pick = max if highest else min
        value, index = pick(values) if values else (None, None)
        worst[name], worst[f"{name}_patch"] = value, index
    return worst
