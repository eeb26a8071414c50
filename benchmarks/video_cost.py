"""What a video costs a run (``output.video``; issue 34, item 4).

The same trial (``configs/patch.yaml``, no report, no images) is run in this process without a
video and with one, alternately, so that a change of the machine's load falls on each alike.
Printed: the loop's wall time with the video over without, summed over the rounds, and the
frames written. The loop hands each frame's state to a thread that renders it (``sim.video``);
the loop waits only when that thread falls behind, so on a machine whose offscreen renderer is
software (Mesa's llvmpipe behind EGL, as here) the frames' rendering sets the ratio.

    python benchmarks/video_cost.py [--rounds 2] [--fps 30] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import imageio.v2 as imageio

from cabclean.config import load_config
from cabclean.runner import run_trial

PATCH = Path(__file__).resolve().parents[1] / "configs" / "patch.yaml"


def loop_wall_s(out_dir: Path, overrides: list[str]) -> float:
    """The loop's wall time (``metrics.json``); a trial that does not complete ends the run."""
    config = load_config(PATCH, [*overrides, "output.report=false", "output.images=false"])
    run_trial(config, out_dir, progress=False)
    metrics = json.loads((out_dir / "metrics.json").read_text())
    if metrics["status"] != "completed":
        raise SystemExit(f"{out_dir.name}: {metrics['status']}: {metrics.get('abort_reason')}")
    return float(metrics["timing"]["wall_time_s"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    video = ["output.video=true", f"output.video_fps={args.fps}"]
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        loop_wall_s(root / "warm", args.set)  # kernels loaded, caches warm
        plain_s: list[float] = []
        filmed_s: list[float] = []
        for k in range(args.rounds):
            plain_s.append(loop_wall_s(root / f"plain{k}", args.set))
            filmed_s.append(loop_wall_s(root / f"video{k}", [*args.set, *video]))
            frames = imageio.get_reader(root / f"video{k}" / "trial.mp4").count_frames()
            print(
                f"round {k + 1}: loop wall {plain_s[-1]:.2f} s without, {filmed_s[-1]:.2f} s "
                f"with a video of {frames} frames at {args.fps} fps"
            )
    print(f"loop wall time with the video over without: {sum(filmed_s) / sum(plain_s):.2f}")


if __name__ == "__main__":
    main()
