"""A fresh clone's first run: ``cabclean run configs/patch.yaml`` on an empty kernel cache.

Each run is a new process whose ``NUMBA_CACHE_DIR`` is an empty folder, as on a machine that
has never compiled the kernels. This checkout's run on all the cores this process may use (the
kernels compiled in as many processes, ``jit.compile_processes``) is timed beside another:
by default the same on one core (the process's CPU affinity cut to one, so that the kernels
compile in it alone, as before issue 34), or with ``--against SRC`` another checkout's
(``SRC`` its ``src`` folder, a clone of the commit before, say) on all the cores. For each it
prints the wall time in all, the compile's share (the run's line ``kernels ready in X s``),
the CPU time of the run and its workers and the machine's load before it; then the two wall
times' ratio. ``--rounds`` alternates the two that many times.

    python benchmarks/first_run.py [--config configs/patch.yaml] [--against SRC] [--rounds 1]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cabclean
from cabclean.jit import compile_processes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/patch.yaml")
    parser.add_argument("--against", type=Path, default=None, metavar="SRC")
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    ours = Path(cabclean.__file__).resolve().parent.parent
    cores = f"{compile_processes()} cores"
    runs = [("this checkout, one core", ours, True), (f"this checkout, {cores}", ours, False)]
    if args.against is not None:
        runs[0] = (f"{args.against}, {cores}", args.against.resolve(), False)
    for _ in range(args.rounds):
        walls = []
        for name, src, one_core in runs:
            load = os.getloadavg()[0]
            wall_s, cpu_s, ready_s, compiled = first_run(args.config, src, one_core)
            walls.append(wall_s)
            print(
                f"{name} (load {load:.2f}): {wall_s:.1f} s in all ({cpu_s:.1f} s of CPU), "
                f"the kernels {ready_s:.1f} s of it{compiled}", flush=True,
            )  # fmt: skip
        print(f"this checkout on {cores} against the other: {walls[1] / walls[0]:.2f} of the wall")


def first_run(config: str, src: Path, one_core: bool) -> tuple[float, float, float, str]:
    """One run of the package in ``src`` on an empty cache: its wall and CPU time, its kernels'
    seconds and its compile line, if it prints one."""
    cpu = min(os.sched_getaffinity(0))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "cabclean.cli", "run", config, "--out", out],
            env={**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(src)},
            capture_output=True, text=True, check=True,
            preexec_fn=(lambda: os.sched_setaffinity(0, {cpu})) if one_core else None,
        )  # fmt: skip
        wall_s = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the workers' too: the run waits
    cpu_s = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    ready = re.search(r"^kernels ready in (\d+\.\d) s$", done.stdout, re.MULTILINE)
    compiled = re.search(r"^compiled: (.*)$", done.stdout, re.MULTILINE)
    assert ready is not None, done.stdout
    return wall_s, cpu_s, float(ready[1]), f" ({compiled[1]})" if compiled else ""


if __name__ == "__main__":
    main()
