"""Wall time per control step of the whole trial loop against the raw physics step.

The whole loop is what ``run_trial`` runs each step: physics, faults, the F/T estimate, the
supervisor, the controller, soil and the log row. Both figures are measured in one run on the
same model and states (the raw step timed again from every state the loop went through), and
the real-time factor comes from the same run.

    python benchmarks/trial_speed.py [--surface cab_front] [--steps 3000]
"""

from __future__ import annotations

import argparse

from replay import raw_physics_us, record_and_time

from cabclean.config import load_config
from cabclean.planning.supervisor import Phase
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--surface", default="cab_front")
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    config = load_config(
        None, ["task.scope=patch", f"surface.kind={args.surface}", "output.images=false"]
    )
    loop = TrialLoop(config, build_cell(config))
    while loop.phase != Phase.SWEEP:
        loop.step(interrupt=False)
    loop_us, states = record_and_time(
        loop.model, loop.data, lambda: loop.step(interrupt=False), args.steps
    )
    raw_us = raw_physics_us(loop.model, states)
    real_time_factor = 1e6 * config.sim.timestep_s / loop_us
    print(
        f"sweep on {args.surface}: trial loop {loop_us:.1f} us/step, physics {raw_us:.1f} us/step, "
        f"ratio {loop_us / raw_us:.2f}, real-time factor {real_time_factor:.2f}"
    )


if __name__ == "__main__":
    main()
