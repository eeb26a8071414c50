"""The compiled kernels (``cabclean.jit``): warmed up before a loop, and nothing compiled in it.

The check runs in a fresh process: there, each kernel holds only what that process compiled or
loaded, so a type the warm-up missed shows as one more specialisation after the trial.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from cabclean.jit import kernel, warm_up

TRIAL_AFTER_WARM_UP = """
import json
from cabclean.config import load_config
from cabclean.jit import _LOOP_SIGNATURES, warm_up
from cabclean.planning.supervisor import Phase
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop

config = load_config(None, [
    "task.scope=patch", "surface.kind=plane", "output.images=false",
    "task.region.u_min_m=0.45", "task.region.u_max_m=0.80",
    "task.region.v_min_m=1.05", "task.region.v_max_m=1.23",
])
loop = TrialLoop(config, build_cell(config))
warm_up()
warmed = [len(dispatcher.signatures) for dispatcher, _ in _LOOP_SIGNATURES]
phases = set()
while not loop.stack.finished:
    loop.step(interrupt=False)
    phases.add(loop.phase.name)
after = [len(dispatcher.signatures) for dispatcher, _ in _LOOP_SIGNATURES]
names = [dispatcher.py_func.__qualname__ for dispatcher, _ in _LOOP_SIGNATURES]
print(json.dumps({"warmed": warmed, "after": after, "names": names, "phases": sorted(phases)}))
"""


def test_a_trial_through_every_phase_compiles_nothing_beyond_the_warm_up() -> None:
    done = subprocess.run(
        [sys.executable, "-c", TRIAL_AFTER_WARM_UP], capture_output=True, text=True, check=True
    )
    result = json.loads(done.stdout.splitlines()[-1])
    assert {"MOVE", "APPROACH", "CONTACT", "SWEEP", "DONE"} <= set(result["phases"])
    assert len(result["names"]) >= 8  # the loop's kernels: law, estimator, planner, soil
    counts = zip(result["names"], result["warmed"], result["after"], strict=True)
    grown = [name for name, warmed, after in counts if after != warmed]
    assert grown == [], f"compiled in the loop, not by warm_up: {grown}"


def test_warm_up_compiles_a_kernel_for_the_types_it_names() -> None:
    @kernel("(float64[::1], float64)")
    def scaled(x: np.ndarray, factor: float) -> np.ndarray:
        return factor * x

    warm_up()
    assert len(scaled.signatures) == 1  # compiled by the warm-up, before any call
    np.testing.assert_array_equal(scaled(np.array([1.0, -2.0]), 3.0), [3.0, -6.0])
