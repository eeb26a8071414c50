"""One default trial per fault at a realistic magnitude, and how each ended (issue 7).

Prints a table: fault, completed or aborted (and why), true force mean and spread over the
sweep, the largest true normal force of the trial against the safety limit, and coverage.

    python benchmarks/faults.py [--workers 2] [--out runs/faults] [--set key=value ...]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from cabclean.config import load_config
from cabclean.sim.trial import run_trial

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


def run_one(name: str, overrides: tuple[str, ...], out: Path, base: tuple[str, ...] = ()) -> dict:
    config = load_config(None, [*base, *overrides, "output.report=false", "output.images=false"])
    folder = out / name.replace(" ", "_").replace(",", "").replace("/", "_per_")
    result = run_trial(config, folder, progress=False)
    m = result.metrics
    force = m["force"] or {}
    peaks = [x for x in (force.get("max_n"), (m["transition"] or {}).get("peak_force_n")) if x]
    return {
        "fault": name,
        "status": result.status,
        "reason": result.abort_reason or "",
        "mean_n": force.get("mean_n"),
        "std_pct": None if not force else 100 * force["std_n"] / config.task.force_n,
        "max_n": max(peaks) if peaks else None,
        "limit_n": config.safety.force_limit_factor * config.task.force_n,
        "coverage_pct": 100 * (m["coverage"]["covered_fraction"] or 0.0),
    }


def _cell(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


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
        rows = [f.result() for f in futures]
    print("| fault | result | force mean | spread | max force / limit | coverage |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        result = r["status"] + (f" ({r['reason']})" if r["reason"] else "")
        print(
            f"| {r['fault']} | {result} | {_cell(r['mean_n'], '.2f')} N | "
            f"{_cell(r['std_pct'], '.1f')} % | {_cell(r['max_n'], '.1f')} / {r['limit_n']:.0f} N "
            f"| {r['coverage_pct']:.2f} % |"
        )


if __name__ == "__main__":
    main()
