"""The least tilt from the centre normal that a flat pad can show along a trial's path.

A flat pad lying exactly on the surface under it takes the orientation of the plane fitted to
the surface under its cells (the log's ``true_pad_n*``); where the surface curves within the
pad's width, that plane's normal differs from the normal under the pad centre (``true_n*``).
This prints, along the sweep of a finished trial, the angle between the two (no controller
involved: the surface's geometry alone) next to the trial's measured tilts.

    python benchmarks/tilt_floor.py RUN_DIR
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cabclean.log import PHASES, read_log
from cabclean.metrics import angle_stats, tilt_floor_rad


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    args = parser.parse_args()
    log = read_log(args.run_dir / "trial.parquet")
    sweep = log["phase"] == PHASES.index("sweep")
    centre = log.stack("true_nx", "true_ny", "true_nz")[sweep]
    fitted = log.stack("true_pad_nx", "true_pad_ny", "true_pad_nz")[sweep]
    floor = angle_stats(tilt_floor_rad(centre, fitted))
    if floor is None:
        parser.error(f"{args.run_dir}: no finite surface normals along the sweep")
    u_m, v_m = log["pos_u_m"][sweep][floor.max_index], log["pos_v_m"][sweep][floor.max_index]
    alignment = json.loads((args.run_dir / "metrics.json").read_text())["alignment"]
    print(
        f"geometric floor of the centre-normal tilt: mean {floor.mean_deg:.2f} deg, "
        f"max {floor.max_deg:.2f} deg at (u, v) = ({u_m:.3f}, {v_m:.3f}) m; "
        f"measured: centre-normal max {alignment['max_tilt_deg']:.2f} deg, "
        f"pad-plane max {alignment['max_pad_tilt_deg']:.2f} deg"
    )


if __name__ == "__main__":
    main()
