"""The compiled kernels (``cabclean.jit``): warmed up before a loop, and nothing compiled in it.

The check runs in a fresh process: there, each kernel holds only what that process compiled or
loaded, so a type the warm-up missed shows as one more specialisation after the trial.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import cabclean
from cabclean import jit
from cabclean.jit import kernel, warm_up
from cabclean.planning.supervisor import pad_top_m

TRIAL_AFTER_WARM_UP = """
import json
import sys
from cabclean.config import load_config
from cabclean.jit import _LOOP_SIGNATURES, warm_up
from cabclean.planning.supervisor import Phase
from cabclean.planning.job import plan_job
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop

config = load_config(None, [*json.loads(sys.argv[1]), "output.images=false"])
loop = TrialLoop(config, build_cell(*plan_job(config)))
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


PLANE_PATCH = [
    "task.scope=patch", "surface.kind=plane", "prior.plan_radius_m=null", "prior.slope_deg=0",
    "task.region.u_min_m=0.45", "task.region.u_max_m=0.80", "task.region.v_min_m=1.05",
    "task.region.v_max_m=1.23",
]  # fmt: skip
TWO_STATIONS = [  # tests/test_job.py's reduced front: a rail move between its two patches
    "prior.width_m=1.0", "prior.bottom_m=0.9", "surface.wash_line_m=1.3", "task.speed_m_s=0.2",
]  # fmt: skip


@pytest.mark.parametrize(
    ("overrides", "phases"),
    [
        (PLANE_PATCH, {"MOVE", "APPROACH", "CONTACT", "SWEEP", "DONE"}),
        (TWO_STATIONS, {"MOVE", "APPROACH", "CONTACT", "SWEEP", "RAIL", "DONE"}),
    ],
    ids=["single-patch", "two-stations"],
)
def test_a_trial_through_every_phase_compiles_nothing_beyond_the_warm_up(
    overrides: list[str], phases: set[str]
) -> None:
    done = subprocess.run(
        [sys.executable, "-c", TRIAL_AFTER_WARM_UP, json.dumps(overrides)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    result = json.loads(done.stdout.splitlines()[-1])
    assert phases <= set(result["phases"])
    assert len(result["names"]) >= 8  # the loop's kernels: law, estimator, planner, soil
    counts = zip(result["names"], result["warmed"], result["after"], strict=True)
    grown = [name for name, warmed, after in counts if after != warmed]
    assert grown == [], f"compiled in the loop, not by warm_up: {grown}"


KERNEL_AFTER_WARM_UP = """
import json
import numba
from cabclean.config import load_config
from cabclean.jit import _LOOP_SIGNATURES, warm_up
from cabclean.planning.job import plan_job
from cabclean.sim import fast_moves, fast_sweep
from cabclean.sim.scene import build_cell
from cabclean.sim.trial import TrialLoop

config = load_config(None, ["task.scope=patch", "output.images=false"])
loop = TrialLoop(config, build_cell(*plan_job(config)))
warm_up()
warmed = [len(dispatcher.signatures) for dispatcher, _ in _LOOP_SIGNATURES]
loop.warm_up()  # the compiled steps' two kernels: loaded from the cache, or compiled
for steps in (fast_sweep._sweep_steps, fast_moves._line_steps):
    afresh = numba.njit(steps.py_func)  # not cached: typed and compiled here
    afresh.compile(steps.signatures[0])
after = [len(dispatcher.signatures) for dispatcher, _ in _LOOP_SIGNATURES]
names = [dispatcher.py_func.__qualname__ for dispatcher, _ in _LOOP_SIGNATURES]
print(json.dumps({"warmed": warmed, "after": after, "names": names}))
"""


def test_the_compiled_steps_kernels_call_their_callees_as_warm_up_compiled_them() -> None:
    """Compiled afresh, the sweep's kernel and the line moves' add no specialisation to the
    kernels they call (a literal ``True`` would be one): those are compiled before them, in
    the warm-up's processes."""
    done = subprocess.run(
        [sys.executable, "-c", KERNEL_AFTER_WARM_UP], capture_output=True, text=True, check=True
    )
    result = json.loads(done.stdout.splitlines()[-1])
    counts = zip(result["names"], result["warmed"], result["after"], strict=True)
    grown = [name for name, warmed, after in counts if after != warmed]
    assert grown == [], f"compiled for a compiled step's kernel, not by warm_up: {grown}"


def test_warm_up_compiles_a_kernel_for_the_types_it_names(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(jit, "_LOOP_SIGNATURES", [])  # this kernel stays out of later warm-ups

    @kernel("(float64[::1], float64)")
    def scaled(x: np.ndarray, factor: float) -> np.ndarray:
        return factor * x

    warm_up()
    assert len(scaled.signatures) == 1  # compiled by the warm-up, before any call
    np.testing.assert_array_equal(scaled(np.array([1.0, -2.0]), 3.0), [3.0, -6.0])


APPLIED_AT_S = """
import json
import numba
import numpy as np
from cabclean.control.sensing import _applied_at_S
from cabclean.planning.job import plan_job
reading = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
print(json.dumps(_applied_at_S(reading, np.zeros(3), np.zeros((6, 3)), np.eye(6)).tolist()))
"""


def test_an_edit_to_a_called_kernel_reaches_its_callers_cache(tmp_path: Path) -> None:
    """``sensing._applied_at_S`` inlines ``frames.applied_wrench_from_reading``: after an edit to
    the callee alone, a new process must not load the caller compiled with the old one."""
    shutil.copytree(Path(cabclean.__file__).parent, tmp_path / "cabclean")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "nb")}

    def applied() -> list[float]:
        done = subprocess.run(
            [sys.executable, "-c", APPLIED_AT_S], env=env, capture_output=True, text=True,
            check=True,
        )  # fmt: skip
        return json.loads(done.stdout)

    before = applied()
    frames = tmp_path / "cabclean/control/frames.py"
    edited = frames.read_text().replace("return gravity_F - reading_F", "return 2.0 * gravity_F")
    assert edited != frames.read_text()
    frames.write_text(edited)
    np.testing.assert_allclose(before, [-1.0, -2.0, -3.0, -0.1, -0.2, -0.3])
    np.testing.assert_allclose(applied(), 0.0)  # the edited callee: twice a zero weight


MAT_VEC_COUNTS = """
import json
import numpy as np
from cabclean import jit
from cabclean.linalg import mat_vec
mat_vec(np.eye(3), np.ones(3))
stats = mat_vec.stats
print(json.dumps({"compiled": len(stats.cache_misses), "loaded": len(stats.cache_hits),
                  "folder": str(jit._CACHE_FOLDER)}))
"""


def test_a_second_install_of_the_same_sources_loads_the_kernels_the_first_compiled(
    tmp_path: Path,
) -> None:
    """Two copies of the package in other folders, the second's files written later: the
    second compiles nothing, from the user's cache both find."""
    package = Path(cabclean.__file__).parent
    ignored = shutil.ignore_patterns("__pycache__")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    env.pop("NUMBA_CACHE_DIR", None)
    counts = []
    for install in ("first", "second"):
        shutil.copytree(package, tmp_path / install / "cabclean", ignore=ignored)
        if install == "second":
            for path in (tmp_path / install).rglob("*.py"):
                os.utime(path, (path.stat().st_atime, path.stat().st_mtime + 3600.0))
        done = subprocess.run(
            [sys.executable, "-c", MAT_VEC_COUNTS], capture_output=True, text=True, check=True,
            env={**env, "PYTHONPATH": str(tmp_path / install)},
        )  # fmt: skip
        counts.append(json.loads(done.stdout))
    first, second = counts
    assert first["folder"] == second["folder"]
    assert Path(first["folder"]).parent == tmp_path / "cache" / "cabclean"
    assert (first["compiled"], first["loaded"]) == (1, 0)
    assert (second["compiled"], second["loaded"]) == (0, 1)


def test_a_users_cache_keeps_the_folders_used_last(tmp_path: Path) -> None:
    folders = [tmp_path / f"{jit.CACHE_PREFIX}{k}" for k in range(6)]
    for k, folder in enumerate(folders):
        folder.mkdir()
        os.utime(folder, (1000.0 + k, 1000.0 + k))  # the last the newest
    jit._remove_older(tmp_path, folders[0], kept=3)  # folders[0]: the one in use
    assert sorted(tmp_path.iterdir()) == [folders[0], folders[4], folders[5]]


WARM_UP_COUNTS = """
import json
import sys
import cabclean.sim.trial, cabclean.stack
from cabclean.jit import _LOOP_SIGNATURES, warm_up
kept = sys.argv[2].split(",")  # a few kernels, in this order: a warm-up of all takes a minute
_LOOP_SIGNATURES[:] = sorted(
    (kernel for kernel in _LOOP_SIGNATURES if kernel[0].py_func.__qualname__ in kept),
    key=lambda kernel: kept.index(kernel[0].py_func.__qualname__),
)
warm_up(int(sys.argv[1]))
print(json.dumps({
    "compiled": sum(len(dispatcher.stats.cache_misses) for dispatcher, _ in _LOOP_SIGNATURES),
    "loaded": sum(len(dispatcher.stats.cache_hits) for dispatcher, _ in _LOOP_SIGNATURES),
    "kernels": len(_LOOP_SIGNATURES),
}))
"""


# The law first, for this process (12 s: the worker starts meanwhile), then three small ones.
FEW_KERNELS = "hybrid_law,pad_top_m,contact_top_m,links_force_n"


def test_a_warm_up_in_two_processes_leaves_every_kernel_loadable(tmp_path: Path) -> None:
    """On an empty cache each process compiles a share (this one loads the worker's); a fresh
    process then loads every kernel and compiles none (of ``FEW_KERNELS``)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}

    def counts(processes: int) -> dict[str, int]:
        done = subprocess.run(
            [sys.executable, "-c", WARM_UP_COUNTS, str(processes), FEW_KERNELS], env=env,
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        return json.loads(done.stdout.splitlines()[-1])

    first = counts(2)
    assert first["compiled"] > 0 and first["loaded"] > 0  # a share here, a share in the worker
    after = counts(1)
    assert (after["compiled"], after["loaded"]) == (0, after["kernels"])


COMPILE_FOR_COUNTS = """
import json
import sys
import numba
import numpy as np
from cabclean.jit import compile_for
from cabclean.planning.supervisor import pad_top_m, projected_target

eye, v3, v2 = np.eye(3), np.zeros(3), np.zeros(2)
kernels = [
    (pad_top_m, (v3, eye, 0.1)),  # two kernels, called with a loop's values
    (projected_target, (v3, eye, v2, v2, v2, v3, eye, eye)),
]
compile_for(kernels, int(sys.argv[1]))
print(json.dumps({
    "compiled": sum(len(kernel.stats.cache_misses) for kernel, _ in kernels),
    "loaded": sum(len(kernel.stats.cache_hits) for kernel, _ in kernels),
}))
"""


def test_kernels_compiled_for_a_loops_types_in_two_processes_load_in_the_next(
    tmp_path: Path,
) -> None:
    """``compile_for`` on an empty cache compiles each kernel here or loads it from the worker
    (which of the two is a race: these compile in well under a worker's start; the split is
    ``warm_up``'s, tested above); a fresh process then loads both, compiling none."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}

    def counts(processes: int) -> dict[str, int]:
        done = subprocess.run(
            [sys.executable, "-c", COMPILE_FOR_COUNTS, str(processes)], env=env,
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        return json.loads(done.stdout.splitlines()[-1])

    first = counts(2)
    assert first["compiled"] + first["loaded"] == 2
    assert counts(1) == {"compiled": 0, "loaded": 2}


HELD_WORKERS = """
import json
import sys
from pathlib import Path
import numpy as np
from cabclean import jit
from cabclean.planning.supervisor import pad_top_m, projected_target

started = []
popen = jit.subprocess.Popen
def counted(*args, **kwargs):
    started.append(popen(*args, **kwargs))
    return started[-1]
jit.subprocess.Popen = counted
jit._CACHE_FOLDER = Path(sys.argv[1])  # no marks there: the kernels load, in two processes
eye, v3, v2 = np.eye(3), np.zeros(3), np.zeros(2)
with jit.held_workers():
    jit.warm_up(2)
    jit.compile_for([(pad_top_m, (v3, eye, 0.1)),
                     (projected_target, (v3, eye, v2, v2, v2, v3, eye, eye))], 2)
    running = [worker.poll() is None for worker in started]
print(json.dumps({"running": running, "ended": [w.poll() for w in started]}))
"""


def test_held_workers_serve_a_warm_up_and_the_next_compile_and_end_with_the_block(
    tmp_path: Path,
) -> None:
    """On a cache not marked filled, the warm-up's worker also takes its share of the loop's
    compile (``held_workers``): one worker started in all, still running until the block ends,
    and ended (exit status 0) after it."""
    done = subprocess.run(
        [sys.executable, "-c", HELD_WORKERS, str(tmp_path)], capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    assert json.loads(done.stdout.splitlines()[-1]) == {"running": [True], "ended": [0]}


def test_kernels_compile_for_marks_start_no_worker(unfilled_cache: Path) -> None:
    """Marked once compiled for their types, the kernels load here alone after."""
    eye, v3 = np.eye(3), np.zeros(3)
    kernels = [(pad_top_m, (v3, eye, 0.1)), (pad_top_m, (v3, eye, 0.2))]
    jit.compile_for(kernels, 1)
    assert len(list(unfilled_cache.glob("compiled-*"))) == 1  # one kernel, the same types
    jit.compile_for(kernels, 2)  # would start a worker for kernels not marked


@pytest.fixture
def unfilled_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A cache folder ``warm_up`` has not filled, where no worker may start (the kernels still
    load from, or compile into, the cache Numba was given at their decoration)."""

    def no_worker(*args: object, **kwargs: object) -> None:
        raise AssertionError("a worker started")

    monkeypatch.setattr(jit, "_CACHE_FOLDER", tmp_path)
    monkeypatch.setattr(jit.subprocess, "Popen", no_worker)
    return tmp_path


def test_a_warm_up_in_one_process_starts_no_worker_and_marks_the_cache_filled(
    unfilled_cache: Path,
) -> None:
    assert not jit.cache_filled()
    warm_up(1)
    assert jit.cache_filled()


def test_a_warm_up_whose_cache_folder_was_removed_meanwhile_marks_it_again(
    unfilled_cache: Path,
) -> None:
    """A process of other sources in the same checkout removes older digests' folders (as a
    test run beside a soak did): this process's next warm-up, its kernels already in memory,
    still ends, and marks the folder made again."""
    warm_up(1)
    shutil.rmtree(unfilled_cache)
    warm_up(1)
    assert jit.cache_filled()


def test_a_filled_cache_starts_no_worker(unfilled_cache: Path) -> None:
    (unfilled_cache / jit.FILLED_MARK).touch()
    warm_up(2)  # would start one on an unfilled cache


def test_a_kernels_slice_assignment_from_another_shape_raises_the_plain_error() -> None:
    @numba.njit
    def assign(out: np.ndarray, source: np.ndarray) -> None:
        out[:2] = source

    with pytest.raises(ValueError, match=r"^cannot assign slice from input of different size$"):
        assign(np.zeros(3), np.ones(3))
