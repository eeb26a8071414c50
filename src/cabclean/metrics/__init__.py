"""The judge: the paper's validation criteria (Sec. 4) and more, computed from a trial log.

Pure functions of a ``TrialLog`` (and, when there are any, the soil map and the before/after
images), so a real robot's log is scored the same way as a simulated one. This package imports
neither ``cabclean.sim`` nor ``cabclean.control``.
"""

from cabclean.metrics.alignment import AngleStats, angle_stats, tilt_floor_rad, tilt_rad
from cabclean.metrics.coverage import (
    SoilRecord,
    covered_fraction,
    load_soil,
    removed_fraction,
    wiped_fraction,
)
from cabclean.metrics.force import ForceStats, force_stats, per_pass_force_stats
from cabclean.metrics.image import (
    ImagePair,
    image_covered_fraction,
    ink_index,
    load_images,
    mask_from_image,
)
from cabclean.metrics.safety import LimitStats, limit_stats
from cabclean.metrics.score import (
    read_metrics,
    score_run_dir,
    score_trial,
    write_metrics,
)
from cabclean.metrics.trajectory import distance_to_polyline_m, error_stats, tracking_error_m
from cabclean.metrics.transition import TransitionStats, transition_stats, transition_window
from cabclean.metrics.verdict import DEFAULT_TOLERANCES, Criterion, Tolerances, verdict

__all__ = [
    "DEFAULT_TOLERANCES",
    "AngleStats",
    "Criterion",
    "ForceStats",
    "ImagePair",
    "LimitStats",
    "SoilRecord",
    "Tolerances",
    "TransitionStats",
    "angle_stats",
    "covered_fraction",
    "distance_to_polyline_m",
    "error_stats",
    "force_stats",
    "image_covered_fraction",
    "ink_index",
    "limit_stats",
    "load_images",
    "load_soil",
    "mask_from_image",
    "per_pass_force_stats",
    "read_metrics",
    "removed_fraction",
    "score_run_dir",
    "score_trial",
    "tilt_floor_rad",
    "tilt_rad",
    "tracking_error_m",
    "transition_stats",
    "transition_window",
    "verdict",
    "wiped_fraction",
    "write_metrics",
]
