"""A fresh clone's first run: ``cabclean run configs/patch.yaml`` on an empty kernel cache.

Each run is a new process whose ``NUMBA_CACHE_DIR`` is an empty folder, as on a machine that
has never compiled the kernels. It is timed twice in one go: on one core (the process's CPU
affinity cut to one, so that the kernels compile in it alone, as before issue 34) and on all
the cores this process may use (``jit.compile_processes``: the kernels compiled in as many
processes). For each it prints the wall time in all, the compile's share (the run's line
``kernels ready in X s``: the kernels and the compiled sweep's), the CPU time of the run and
its workers (which a busy machine stretches less than the wall time) and the machine's load
before it; then the two wall times' ratio.

    python benchmarks/first_run.py [--config configs/patch.yaml] [--only all|one]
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

from cabclean.jit import compile_processes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/patch.yaml")
    parser.add_argument("--only", choices=("all", "one"), default=None)
    args = parser.parse_args()
    cores = compile_processes()
    walls = {}
    for name in ("one", "all"):
        if args.only not in (None, name):
            continue
        load = os.getloadavg()[0]
        wall_s, cpu_s, ready_s, compiled = first_run(args.config, one_core=name == "one")
        walls[name] = wall_s
        print(
            f"on {'one core' if name == 'one' else f'{cores} cores'} (load {load:.2f}): "
            f"{wall_s:.1f} s in all ({cpu_s:.1f} s of CPU), the kernels {ready_s:.1f} s of it "
            f"({compiled})", flush=True,
        )  # fmt: skip
    if len(walls) == 2:
        print(f"all cores against one: {walls['all'] / walls['one']:.2f} of the wall time")


def first_run(config: str, one_core: bool) -> tuple[float, float, float, str]:
    """One run on an empty cache: its wall and CPU time, its kernels' seconds and its compile
    line."""
    cpu = min(os.sched_getaffinity(0))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "cabclean.cli", "run", config, "--out", out],
            env={**os.environ, "NUMBA_CACHE_DIR": cache}, capture_output=True, text=True,
            check=True, preexec_fn=(lambda: os.sched_setaffinity(0, {cpu})) if one_core else None,
        )  # fmt: skip
        wall_s = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the workers' too: the run waits
    cpu_s = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    ready = re.search(r"^kernels ready in (\d+\.\d) s$", done.stdout, re.MULTILINE)
    compiled = re.search(r"^compiled: (.*)$", done.stdout, re.MULTILINE)
    assert ready is not None and compiled is not None, done.stdout
    return wall_s, cpu_s, float(ready[1]), compiled[1]


if __name__ == "__main__":
    main()
