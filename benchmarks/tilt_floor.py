"""The least tilt from the centre normal that a flat pad can show along a trial's path.

A flat pad lying exactly on the surface under it takes the orientation of the plane fitted to
the surface under its cells; where the surface curves within the pad's width, that plane's
normal differs from the normal under the pad centre. This prints, along the sweep of a finished
trial, the angle between the two (no controller involved: the surface's geometry alone) next to
the trial's measured tilts.

    python benchmarks/tilt_floor.py RUN_DIR
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from cabclean.config import load_config
from cabclean.log import PHASES, read_log
from cabclean.sim.scene import build_cell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    args = parser.parse_args()
    config = load_config(args.run_dir / "config.yaml", [])
    cell = build_cell(config)
    log = read_log(args.run_dir / "trial.parquet")
    sweep = log["phase"] == PHASES.index("sweep")
    u_m, v_m = log["pos_u_m"][sweep], log["pos_v_m"][sweep]
    offsets = cell.pad.centres_xy_m  # the pad square, held square to u and v
    fitted = cell.surface.fitted_normal_0(
        u_m[:, None] + offsets[None, :, 0], v_m[:, None] + offsets[None, :, 1]
    )
    centre = cell.surface.normal_0(u_m, v_m)
    floor_deg = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", fitted, centre), -1.0, 1.0)))
    worst = int(np.argmax(floor_deg))
    alignment = json.loads((args.run_dir / "metrics.json").read_text())["alignment"]
    print(
        f"geometric floor of the centre-normal tilt: mean {floor_deg.mean():.2f} deg, "
        f"max {floor_deg[worst]:.2f} deg at (u, v) = ({u_m[worst]:.3f}, {v_m[worst]:.3f}) m; "
        f"measured: centre-normal max {alignment['max_tilt_deg']:.2f} deg, "
        f"pad-plane max {alignment['max_pad_tilt_deg']:.2f} deg"
    )


if __name__ == "__main__":
    main()
