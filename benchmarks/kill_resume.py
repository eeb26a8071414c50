"""A whole-front job killed with SIGKILL at random moments, resumed each time (issue 32, item 3).

The job (``cabclean run``, the default front unless ``--set`` says otherwise) is started in a
process of its own and killed with SIGKILL ``--kills`` times, each time resumed with ``cabclean
run --resume``; the last resume runs to its end. The moments are drawn from ``--seed`` over the
whole job: for each kill a patch, uniformly among the job's (sorted, so that the job moves on),
and a wall time uniformly between ``--min-s`` and ``--max-s`` after the run killed next reaches
that patch (its checkpoint, written as each patch begins, says so) or, for a patch it has passed,
after it starts: kills come in loading, in sweeps, in moves and in writes alike. A kill before
the job's first checkpoint leaves nothing to resume (``--resume`` refuses such a folder): the job
is started afresh then, and that is counted. The job's end is judged against an uninterrupted
run of the same configuration (``--reference RUN_DIR``, or one run here first): its status,
patches, coverage, and its soil map cell by cell.

    python benchmarks/kill_resume.py [--kills 10] [--seed 1] [--min-s 0] [--max-s 6]
                                     [--reference RUN_DIR] [--out DIR] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cabclean.sim.checkpoint import read_checkpoint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--min-s", type=float, default=0.0, help="least wall time before a kill")
    parser.add_argument("--max-s", type=float, default=6.0, help="most wall time before a kill")
    parser.add_argument("--reference", type=Path, default=None, metavar="RUN_DIR")
    parser.add_argument("--out", type=Path, default=Path("runs/kill_resume"))
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    keys = [*args.overrides, "output.report=false"]
    settings = [item for key in keys for item in ("--set", key)]
    reference = args.reference or args.out / "uninterrupted"
    if args.reference is None:
        run(["run", "--out", str(reference), *settings])
    job = args.out / "killed"
    rng = np.random.default_rng(args.seed)
    patches = len(json.loads((reference / "metrics.json").read_text())["patches"])
    at_patches = np.sort(rng.integers(0, patches, args.kills))
    fresh_starts, kills = 0, 0
    started = ["run", "--out", str(job), *settings]
    for kill, at_patch in enumerate(at_patches):
        after_s = float(rng.uniform(args.min_s, args.max_s))
        print(
            f"kill {kill + 1}: SIGKILL {after_s:.1f} s of wall time after patch {at_patch + 1} "
            "begins", flush=True,
        )  # fmt: skip
        killed_at_end = kill_after(started, job, int(at_patch), after_s)
        if killed_at_end:
            print("  the job had ended before the kill", flush=True)
            break
        kills += 1
        if read_checkpoint(job) is None:
            fresh_starts += 1
            print("  killed before its first checkpoint: started afresh", flush=True)
            started = ["run", "--out", str(job), *settings]
        else:
            started = ["run", "--resume", str(job)]
    if not killed_at_end:
        run(started)
    print(judged(job, reference, kills, fresh_starts))


def cabclean(arguments: list[str]) -> list[str]:
    return [sys.executable, "-m", "cabclean.cli", *arguments]


def run(arguments: list[str]) -> None:
    """Run ``cabclean`` to its end (its verdict's exit code is the job's, not checked here);
    SystemExit with its last words when it wrote no ``metrics.json``."""
    done = subprocess.run(cabclean(arguments), capture_output=True, text=True)
    out = Path(arguments[arguments.index("--out") + 1] if "--out" in arguments else arguments[2])
    if not (out / "metrics.json").exists():
        raise SystemExit(f"cabclean {' '.join(arguments)} wrote no metrics.json:\n{done.stderr}")


def kill_after(arguments: list[str], job: Path, at_patch: int, after_s: float) -> bool:
    """Start ``cabclean`` and SIGKILL it ``after_s`` of wall time after its job's checkpoint
    says patch ``at_patch`` (0 first) has begun (at once if it had when the run started);
    whether it had ended before (then it is not killed)."""
    process = subprocess.Popen(
        cabclean(arguments), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    while at_patch > 0 and process.poll() is None:
        checkpoint = read_checkpoint(job)
        if checkpoint is not None and checkpoint.patches_finished >= at_patch:
            break
        time.sleep(POLL_S)
    try:
        process.wait(timeout=after_s)
        return True
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGKILL)
        process.wait()
        return False


POLL_S = 0.05  # how often the checkpoint is read while a kill waits for its patch


def judged(job: Path, reference: Path, kills: int, fresh_starts: int) -> str:
    """The killed job's end against the uninterrupted run's."""
    metrics = json.loads((job / "metrics.json").read_text())
    uninterrupted = json.loads((reference / "metrics.json").read_text())
    soil, soil_ref = np.load(job / "soil.npz"), np.load(reference / "soil.npz")
    difference = np.abs(soil["remaining"] - soil_ref["remaining"])
    patches = metrics["patches"]
    lines = [
        f"{kills} kills ({fresh_starts} of them before the first checkpoint: started afresh)",
        f"status: {metrics['status']} (uninterrupted: {uninterrupted['status']})",
        f"patches completed: {sum(p.get('status') == 'completed' for p in patches)} of "
        f"{len(patches)}",
        f"covered: {100 * metrics['coverage']['covered_fraction']:.2f} % (uninterrupted "
        f"{100 * uninterrupted['coverage']['covered_fraction']:.2f} %), removed "
        f"{100 * metrics['cleanliness']['removed_fraction']:.3f} %",
        f"soil map: {int((difference > 0.01).sum())} of {difference.size} cells differ by more "
        f"than 0.01 from the uninterrupted run's; the largest difference {difference.max():.4f}",
        f"resumes recorded in metrics.json: {metrics.get('resumed')}",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
