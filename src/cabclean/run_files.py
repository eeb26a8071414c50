"""A trial's folder: the names of its files, shared by the simulator, a real arm's run, the judge
and the report, and what a run that wrote one returns."""

from pathlib import Path
from typing import Any, NamedTuple

CONFIG_FILE = "config.yaml"  # the resolved configuration
LOG_FILE = "trial.parquet"  # the time series (cabclean.log)
SOIL_FILE = "soil.npz"  # the soil map before and after (simulation only)
METRICS_FILE = "metrics.json"
BEFORE_FILE = "before.png"
AFTER_FILE = "after.png"
CLEAN_FILE = "clean.png"  # the clean reference: the same panel with no ink
MASK_FILE = "region_mask.png"
TOUCH_MAP_FILE = "touch_map.npz"  # the surface as the pad felt it (planning.touch_map)
TOUCH_TRUTH_FILE = "touch_truth.npz"  # the true surface at the map's felt points (simulation only)
SCAN_TRUTH_FILE = "scan_truth.npz"  # a scan prior's shape and the truth (simulation only)

# A whole-front job in the simulator keeps its log in parts while it runs, one file per patch,
# and as each patch begins a checkpoint to resume from (``sim.checkpoint``); a completed job's
# folder no longer has them.
PARTS_DIR = "parts"
CHECKPOINT_FILE = "checkpoint.json"  # in PARTS_DIR: the patches finished, the state they left
PARTIAL_SUFFIX = ".partial"  # a file being written, renamed to its name once whole


def log_part_name(patch_index: int) -> str:
    """The log part of patch ``patch_index`` and the way from it to the next."""
    return f"log-{patch_index:03d}.parquet"


def log_paths(run_dir: Path) -> list[Path]:
    """The files a run folder's log is read from, in order: ``trial.parquet``, else (a job
    stopped while it ran) the whole parts in ``parts/``."""
    joined = Path(run_dir) / LOG_FILE
    if joined.is_file():
        return [joined]
    return sorted((Path(run_dir) / PARTS_DIR).glob("log-*.parquet"))


class TrialResult(NamedTuple):
    """How a trial ended and the folder it wrote (``runner``, ``hardware.run_on_robot``)."""

    status: str  # "completed" | "completed_with_skips" | "aborted"
    abort_reason: str | None
    metrics: dict[str, Any]
    out_dir: Path
