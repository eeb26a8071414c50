"""Test set-up shared by every test module."""

import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings

# Offscreen rendering on a machine without a screen (Mesa's EGL), before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

# No deadline on a property's examples: a kernel compiles on its first call (on an empty cache,
# as in CI, up to a second or so), and these tests check the mathematics, not its speed.
settings.register_profile("cabclean", deadline=None)
settings.load_profile("cabclean")


def pytest_configure(config: pytest.Config) -> None:
    """With workers (pytest-xdist, ``-n``), compile the kernels once before they start.

    On an empty cache (a fresh clone, as in CI) every process that runs a trial would compile
    them itself, for about 80 s of a core each: both workers, and a sweep's worker processes
    started before the cache is filled. The controller fills it first; the workers and their
    subprocesses then load it. A run without workers compiles in its first trial, as before.
    """
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    if config.option.collectonly:
        return
    compile_kernels()


def compile_kernels() -> None:
    """Every kernel of the control step and the compiled steps', compiled or loaded, in as
    many processes as cores, as a first run does."""
    from cabclean.config import load_config
    from cabclean.jit import compile_processes, held_workers, warm_up
    from cabclean.planning.job import plan_job
    from cabclean.sim.trial import TrialRun

    config = load_config(None, ["task.scope=patch", "output.images=false"])
    with held_workers(), tempfile.TemporaryDirectory() as folder:  # a trial built writes nothing
        warm_up(compile_processes())
        TrialRun(config, *plan_job(config), Path(folder))
