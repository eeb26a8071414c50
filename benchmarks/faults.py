"""One default trial per fault at a realistic magnitude, and how each ended (issue 7).

Prints a Markdown table, one row per fault, from each trial's metrics.json: completed or aborted
(and why); the true force's mean, spread and RMS error against the set point over the sweep
(Sec. 4); the peaks of the true total and true normal contact force against the safety limit and
the longest stretch the total stayed over it (``safety``, whole trial); the tilt from the normal
under the pad centre and from the plane fitted under the pad, mean and max; coverage and ink
removed.

    python benchmarks/faults.py [--workers 2] [--out runs/faults] [--set key=value ...]
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from cabclean.config import load_config
from cabclean.metrics.verdict import figure
from cabclean.runner import run_trial

Metrics = Mapping[str, Any]

FAULTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("none", ()),
    ("noise 1 N", ("faults.force_noise_std_n=1.0",)),
    ("bias 5 N", ("faults.force_bias_n=5.0",)),
    ("drift 0.1 N/s", ("faults.force_drift_n_per_s=0.1",)),
    ("dropout 50 ms, hold", ("faults.dropout_s=0.05", "faults.dropout_mode=hold")),
    ("dropout 50 ms, NaN", ("faults.dropout_s=0.05", "faults.dropout_mode=nan")),
    ("delay 2 ms", ("faults.delay_s=0.002",)),
    ("stiffness 0.2x", ("faults.stiffness_scale=0.2",)),
    ("stiffness 5x", ("faults.stiffness_scale=5.0",)),
    ("friction 2x", ("faults.friction_scale=2.0",)),
    ("payload 1 kg", ("faults.payload_kg=1.0",)),
    ("step 1 cm away", ("surface.step_m=0.01",)),
    ("step 1 cm nearer", ("surface.step_m=-0.01",)),
    ("gap 3 cm", ("surface.gap_width_m=0.03",)),
)


HEADERS = (
    "fault",
    "result",
    "force mean",
    "spread (std / set point)",
    "RMS error / set point",
    "peak true total force / limit",
    "peak true normal force / limit",
    "longest true total over limit",
    "tilt from centre normal, mean / max",
    "tilt from fitted plane, mean / max",
    "coverage",
    "ink removed",
)


def run_one(
    name: str, overrides: tuple[str, ...], out: Path, base: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Run one fault's trial; its metrics.json dict."""
    quiet = ["task.scope=patch", "output.report=false", "output.images=false"]
    config = load_config(None, [*quiet, *base, *overrides])
    folder = out / name.replace(" ", "_").replace(",", "").replace("/", "_per_")
    return run_trial(config, folder, progress=False).metrics


def _number(value: float | None, fmt: str, unit: str = "") -> str:
    """``value`` formatted, with its unit; "-" if missing."""
    return "-" if value is None else f"{value:{fmt}}{unit}"


def _percent(metrics: Metrics, path: str, whole: float | None, fmt: str = ".1f") -> str:
    """The figure at ``path`` as a percentage of ``whole`` (the set point, say); "-" if missing."""
    value = figure(metrics, path)
    return _number(None if value is None or not whole else 100.0 * value / whole, fmt, " %")


def _mean_max_deg(metrics: Metrics, prefix: str) -> str:
    """``mean / max deg`` of the tilt figures ``alignment.{mean,max}_{prefix}tilt_deg``."""
    mean_deg = figure(metrics, f"alignment.mean_{prefix}tilt_deg")
    max_deg = figure(metrics, f"alignment.max_{prefix}tilt_deg")
    return f"{_number(mean_deg, '.2f')} / {_number(max_deg, '.2f')} deg"


def _peak(metrics: Metrics, signal: str) -> str:
    """``peak / limit N`` of a ``safety`` signal (``total`` or ``normal``)."""
    peak_n = figure(metrics, f"safety.{signal}.max_n")
    return f"{_number(peak_n, '.1f')} / {_number(figure(metrics, 'safety.limit_n'), '.0f')} N"


def table_row(fault: str, metrics: Metrics) -> tuple[str, ...]:
    """One fault's cells, in the order of HEADERS."""
    reason = metrics.get("abort_reason")
    setpoint_n = figure(metrics, "force.setpoint_n")
    over_limit_s = figure(metrics, "safety.total.longest_over_limit_s")
    return (
        fault,
        metrics["status"] + (f" ({reason})" if reason else ""),
        _number(figure(metrics, "force.mean_n"), ".2f", " N"),
        _percent(metrics, "force.std_n", setpoint_n),
        _percent(metrics, "force.rms_error_n", setpoint_n),
        _peak(metrics, "total"),
        _peak(metrics, "normal"),
        _number(over_limit_s, ".3f", " s"),
        _mean_max_deg(metrics, ""),
        _mean_max_deg(metrics, "pad_"),
        _percent(metrics, "coverage.covered_fraction", 1.0, ".2f"),
        _percent(metrics, "cleanliness.removed_fraction", 1.0),
    )


def _markdown_line(cells: tuple[str, ...]) -> str:
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs/faults"))
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="a configuration override for every trial (a variant to judge), repeatable",
    )  # fmt: skip
    args = parser.parse_args()
    base = tuple(args.set)
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(run_one, name, extra, args.out, base) for name, extra in FAULTS]
        rows = [table_row(name, f.result()) for (name, _), f in zip(FAULTS, futures, strict=True)]
    print(_markdown_line(HEADERS))
    print(_markdown_line(tuple("---" for _ in HEADERS)))
    for row in rows:
        print(_markdown_line(row))


if __name__ == "__main__":
    main()
