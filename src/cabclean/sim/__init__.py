"""The simulated world: arm, tool, surface and soil. The only package that touches the surface."""

import os

# Offscreen rendering without a screen: Mesa's EGL works on a CPU (docs/design.md). A user with a
# screen may set MUJOCO_GL themselves before importing cabclean.
os.environ.setdefault("MUJOCO_GL", "egl")
