"""Pass or fail on the validation criteria of Sec. 4, against tolerances.

The paper names the criteria (force mean and spread, mean projected trajectory error, area
covered, cleanliness) without bounds; the defaults here are ours. Force bounds are fractions of
the set point and are judged in newtons; the true force's peaks are judged against the trial's
own safety limit (``safety.limit_n``). A criterion whose figure is missing is not judged.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple


@dataclass(frozen=True)
class Tolerances:
    """Bounds of the criteria (Sec. 4); ``*_fraction`` of the force set point unless noted."""

    force_std_fraction: float = 0.05
    force_rms_error_fraction: float = 0.05
    sensor_std_fraction: float = 0.03
    mean_projected_error_m: float = 0.001
    max_projected_error_m: float = 0.003
    mean_tracking_error_m: float = 0.002
    mean_tilt_deg: float = 1.0
    max_tilt_deg: float = 3.0
    overshoot_fraction: float = 0.10  # of the set point, at the contact transition
    covered_fraction: float = 0.995  # at least, soil map and image alike
    removed_fraction: float = 0.995  # at least: the soil taken off the region (cleanliness)
    widest_gap_m: float = 0.005  # the widest strip left uncovered (a seam between patches)
    touch_rms_error_m: float = 0.001  # the touch map's surface against the true surface
    touch_max_error_m: float = 0.003
    link_force_n: float = 1.0  # the arm's links (the tool's aside) on the vehicle: none


DEFAULT_TOLERANCES = Tolerances()


class Criterion(NamedTuple):
    """One judged figure: its path in metrics.json, its value, its bound, and the outcome."""

    criterion: str  # e.g. "force.std_n"
    value: float | None
    bound: float | None
    passed: bool | None  # None: the figure is missing, so it is not judged


# Shown beside the criteria, never judged: where the surface curves within the pad's width (a
# headlight's rim) no flat pad meets a bound on the tilt at its centre, and over a step or groove
# under it a flat pad feels about that relief, whatever it estimates.
SHOWN_NOT_JUDGED = frozenset(
    {"alignment.mean_tilt_deg", "alignment.max_tilt_deg", "touch_map.relief_max_error_m"}
)
AT_LEAST = frozenset(
    {
        "coverage.covered_fraction", "coverage.image_covered_fraction",
        "cleanliness.removed_fraction", "job.worst.covered_fraction", "job.worst.removed_fraction",
    }
)  # fmt: skip

CRITERION_LABELS: dict[str, str] = {
    "force.std_n": "contact force standard deviation",
    "force.rms_error_n": "contact force RMS error",
    "force_sensor.std_n": "sensor force standard deviation",
    "trajectory.mean_projected_error_m": "mean projected trajectory error",
    "trajectory.max_projected_error_m": "max projected trajectory error",
    "trajectory.mean_tracking_error_m": "mean tracking error",
    "alignment.mean_tilt_deg": "mean tilt from the normal at the pad centre",
    "alignment.max_tilt_deg": "max tilt from the normal at the pad centre",
    "alignment.mean_pad_tilt_deg": "mean tilt from the plane under the pad",
    "alignment.max_pad_tilt_deg": "max tilt from the plane under the pad",
    "transition.overshoot_fraction": "force overshoot at contact",
    "coverage.covered_fraction": "area covered (soil map)",
    "coverage.image_covered_fraction": "area covered (images)",
    "cleanliness.removed_fraction": "soil removed (cleanliness)",
    "safety.total.max_n": "peak true total contact force (the limit)",
    "safety.normal.max_n": "peak true normal contact force (the limit)",
    "safety.links_on_vehicle.max_n": "peak true force of the arm's links on the vehicle",
    "coverage.widest_gap_m": "widest strip left uncovered",
    "touch_map.rms_error_m": "touch map depth error RMS (true surface)",
    "touch_map.max_error_m": "touch map max depth error (smooth true surface)",
    "touch_map.relief_max_error_m": "touch map max depth error (over steps, grooves)",
    "job.max_contact_height_m": "highest point of the pad in contact (the wash line)",
    "job.worst.force_std_n": "worst patch: contact force standard deviation",
    "job.worst.mean_projected_error_m": "worst patch: mean projected trajectory error",
    "job.worst.max_projected_error_m": "worst patch: max projected trajectory error",
    "job.worst.mean_tracking_error_m": "worst patch: mean tracking error",
    "job.worst.mean_pad_tilt_deg": "worst patch: mean tilt from the plane under the pad",
    "job.worst.max_pad_tilt_deg": "worst patch: max tilt from the plane under the pad",
    "job.worst.overshoot_fraction": "worst patch: force overshoot at contact",
    "job.worst.covered_fraction": "worst patch: area covered (soil map)",
    "job.worst.removed_fraction": "worst patch: soil removed",
}


def figure(metrics: Mapping[str, Any], path: str) -> float | None:
    """The value at a dotted ``path`` such as ``"force.std_n"``; None when absent."""
    node: Any = metrics
    for key in path.split("."):
        if not isinstance(node, Mapping) or key not in node:
            return None
        node = node[key]
    return None if node is None else float(node)


def judge(metrics: Mapping[str, Any], criterion: str, bound: float | None) -> Criterion:
    """Compare one figure with its bound: at least for coverage, at most for the rest."""
    value = figure(metrics, criterion)
    if value is None or bound is None:
        return Criterion(criterion, value, bound, None)
    passed = value >= bound if criterion in AT_LEAST else value <= bound
    return Criterion(criterion, value, bound, passed)


def _of_setpoint(metrics: Mapping[str, Any], block: str, fraction: float) -> float | None:
    setpoint_n = figure(metrics, f"{block}.setpoint_n")
    return None if setpoint_n is None else fraction * setpoint_n


def verdict(
    metrics: Mapping[str, Any], tolerances: Tolerances = DEFAULT_TOLERANCES
) -> list[Criterion]:
    """Every criterion of Sec. 4 (and our additions) judged on a metrics.json dict."""
    tol = tolerances
    bounds: dict[str, float | None] = {
        "force.std_n": _of_setpoint(metrics, "force", tol.force_std_fraction),
        "force.rms_error_n": _of_setpoint(metrics, "force", tol.force_rms_error_fraction),
        "force_sensor.std_n": _of_setpoint(metrics, "force_sensor", tol.sensor_std_fraction),
        "trajectory.mean_projected_error_m": tol.mean_projected_error_m,
        "trajectory.max_projected_error_m": tol.max_projected_error_m,
        "trajectory.mean_tracking_error_m": tol.mean_tracking_error_m,
        "alignment.mean_tilt_deg": None,
        "alignment.max_tilt_deg": None,
        "alignment.mean_pad_tilt_deg": tol.mean_tilt_deg,
        "alignment.max_pad_tilt_deg": tol.max_tilt_deg,
        "transition.overshoot_fraction": tol.overshoot_fraction,
        "coverage.covered_fraction": tol.covered_fraction,
        "coverage.image_covered_fraction": tol.covered_fraction,
        "cleanliness.removed_fraction": tol.removed_fraction,
        "safety.total.max_n": figure(metrics, "safety.limit_n"),
        "safety.normal.max_n": figure(metrics, "safety.limit_n"),
        "safety.links_on_vehicle.max_n": tol.link_force_n,
    }
    bounds["coverage.widest_gap_m"] = tol.widest_gap_m
    bounds["touch_map.rms_error_m"] = tol.touch_rms_error_m
    bounds["touch_map.max_error_m"] = tol.touch_max_error_m
    bounds["touch_map.relief_max_error_m"] = None
    bounds["job.max_contact_height_m"] = figure(metrics, "job.wash_line_m")
    if (figure(metrics, "job.patches") or 1) > 1:  # a job of many patches: each is judged too
        bounds |= {
            "job.worst.force_std_n": bounds["force.std_n"],
            "job.worst.mean_projected_error_m": tol.mean_projected_error_m,
            "job.worst.max_projected_error_m": tol.max_projected_error_m,
            "job.worst.mean_tracking_error_m": tol.mean_tracking_error_m,
            "job.worst.mean_pad_tilt_deg": tol.mean_tilt_deg,
            "job.worst.max_pad_tilt_deg": tol.max_tilt_deg,
            "job.worst.overshoot_fraction": tol.overshoot_fraction,
            "job.worst.covered_fraction": tol.covered_fraction,
            "job.worst.removed_fraction": tol.removed_fraction,
        }
    return [judge(metrics, criterion, bound) for criterion, bound in bounds.items()]
