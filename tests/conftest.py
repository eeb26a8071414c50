"""Test set-up shared by every test module."""

import os

from hypothesis import settings

# Offscreen rendering on a machine without a screen (Mesa's EGL), before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

# No deadline on a property's examples: a kernel compiles on its first call (on an empty cache,
# as in CI, up to a second or so), and these tests check the mathematics, not its speed.
settings.register_profile("cabclean", deadline=None)
settings.load_profile("cabclean")
