"""A trial's video, rendered beside its loop (``output.video``; issue 34, item 4).

Once every ``1 / output.video_fps`` of simulated time the loop hands a frame's state (the
joint positions, the patch being cleaned and, once every ``SOIL_REPAINT_S`` of simulated time,
a copy of the soil as it is) to a bounded queue and goes on. A thread renders each state in
order, in its own copy of the model, with its own offscreen renderer: the follow camera
(``render.follow_view``), no shadows (a software renderer spends some ten times as long on
them as on the rest of the frame), and the soil's texture painted afresh when a frame brings
the soil (its 1.4 million texels cost a software renderer more than the frame itself). It
hands every frame to ``on_frame``, the video's writer, from that thread. The loop waits only
when the queue is full, that is when rendering falls behind it.
"""

from __future__ import annotations

import copy
import queue
import threading
from collections.abc import Callable
from typing import NamedTuple

import mujoco
import numpy as np

from cabclean.sim.render import IMAGE_HEIGHT_PX, IMAGE_WIDTH_PX, follow_view, set_free_camera
from cabclean.sim.scene import Cell
from cabclean.sim.soil import SoilMap, update_soil_texture

FrameSink = Callable[[np.ndarray], None]  # takes one frame (H, W, 3) of the video
QUEUED_FRAMES = 16  # the frames the loop may run ahead of the renderer
SOIL_REPAINT_S = 0.5  # simulated time between the frames that repaint the soil


class FrameState(NamedTuple):
    """What one video frame shows, taken from the loop at its instant."""

    qpos: np.ndarray  # the world's joint positions (MjData.qpos)
    soil: SoilMap | None  # a copy, as the soil was, to repaint; None: as the last frame
    patch_index: int


class VideoThread:
    """Renders the frames the loop queues (``put``) and hands them to ``on_frame`` in order."""

    def __init__(self, cell: Cell, on_frame: FrameSink) -> None:
        self.cell = cell
        self.on_frame = on_frame
        self._queue: queue.Queue[FrameState | None] = queue.Queue(QUEUED_FRAMES)
        self._error: BaseException | None = None
        self._soil_due_s = 0.0
        self._thread = threading.Thread(target=self._render_all, name="cabclean-video")
        self._thread.start()

    def put(self, data: mujoco.MjData, soil: SoilMap, patch_index: int) -> None:
        """Queue the frame of this instant (waits while the queue is full)."""
        if self._error is not None:
            self.close()
        repaint = data.time >= self._soil_due_s
        if repaint:
            self._soil_due_s = data.time + SOIL_REPAINT_S
        state = FrameState(data.qpos.copy(), soil.copied() if repaint else None, patch_index)
        self._queue.put(state)

    def close(self) -> None:
        """Render what is queued, end the thread; raise what stopped it, if anything did."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        if self._error is not None:
            raise RuntimeError(f"the video's renderer stopped: {self._error}") from self._error

    def _render_all(self) -> None:
        model = copy.deepcopy(self.cell.model)  # its soil texture is this thread's to paint
        data = mujoco.MjData(model)
        camera = mujoco.MjvCamera()
        try:
            renderer = mujoco.Renderer(model, IMAGE_HEIGHT_PX, IMAGE_WIDTH_PX)
        except Exception as exc:  # no GL here: the loop is told at its next frame
            self._fail(exc)
            return
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        try:
            while (state := self._queue.get()) is not None:
                data.qpos[:] = state.qpos
                mujoco.mj_kinematics(model, data)
                if state.soil is not None:
                    texture = update_soil_texture(model, self.cell.soil_texture, state.soil)
                    mujoco.mjr_uploadTexture(model, renderer._mjr_context, texture)
                set_free_camera(camera, follow_view(self.cell, data, state.patch_index))
                renderer.update_scene(data, camera=camera)
                self.on_frame(renderer.render().copy())
        except Exception as exc:
            self._fail(exc)
        finally:
            renderer.close()

    def _fail(self, exc: BaseException) -> None:
        """Keep the error for the loop and take whatever is queued, so that it never waits."""
        self._error = exc
        while self._queue.get() is not None:
            pass
