"""``cabclean run --web``: the running trial in the browser, on viser (the ``web`` extra).

The loop writes a snapshot into a ``sim.trial.LiveView`` about every ``LIVE_PERIOD_S`` of wall
time and never waits; a background thread here reads it at the same pace and moves the scene:
the arm (a scene frame per body, nested as the bodies are, the cell's own geoms fixed in it as
the model places them: a frame turns a few joints' bodies, and a hinge's body keeps its place
on its parent, so that little is sent), the pad's path so far (the logged S
origin, coloured by the measured force from 0 to the safety's force limit, a new line node each
``PATH_CHUNK_S``), and the readout of time, phase, patch and force. The true surface and the
wash line are drawn once the trial starts.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import mujoco
import numpy as np
import viser

from cabclean.log import PHASES
from cabclean.prior import vertical_plane
from cabclean.report.front_view import force_colours
from cabclean.sim.surfaces import build_surface
from cabclean.sim.trial import LIVE_COLUMNS, LIVE_PERIOD_S, LiveFrame, LiveView
from cabclean.web.arm import geom_mesh
from cabclean.web.replay import surface_mesh, wash_line_points
from cabclean.web.server import (
    ARM_RGB,
    PAD_RGB,
    PAD_THICKNESS_M,
    PATH_LIFT_M,
    PATH_THICKNESS_M,
    WASH_LINE_RGB,
    add_mesh,
    polyline_segments,
)

PATH_CHUNK_S = 1.0  # wall time between the path's new line nodes
SENT_CHANGE = 1e-7  # a body's pose (m, quaternion) on its parent is sent when it changes more
TOOL_PLATE = "arm/tool_plate"  # the rigid plate the pad hangs from: the box's orientation
PAD_COLUMNS = ("px_m", "py_m", "pz_m")
_COLUMN = {name: i for i, name in enumerate(LIVE_COLUMNS)}


class LiveServer:
    """A viser server showing ``view`` as the trial writes it, from a daemon thread."""

    def __init__(self, host: str, port: int) -> None:
        self.server = viser.ViserServer(host=host, port=port, label="cabclean", verbose=False)
        self.server.scene.set_up_direction("+z")
        self.view = LiveView()
        self.readout = self.server.gui.add_markdown("waiting for the trial to start")
        self._bodies: list[viser.FrameHandle] = []  # one per LiveView.body_ids
        self._parents: list[int] = []  # each body's parent's index among them, -1 the world's
        self._path: list[np.ndarray] = []  # rows of LIVE_COLUMNS since the last path node
        self._chunks = 0
        self._pad: viser.BoxHandle | None = None
        self._plate: tuple[int, np.ndarray] | None = None  # its body's index, its quaternion there
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="cabclean-web", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def stop(self) -> None:
        """End the thread and the server."""
        self._stop.set()
        self._thread.join()
        self.server.stop()

    def _serve(self) -> None:
        shown: LiveFrame | None = None
        chunk_due_s = 0.0
        while not self._stop.wait(LIVE_PERIOD_S):
            frame = self.view.frame
            if frame is None or frame is shown:
                continue
            if shown is None:
                self._draw_cell()
            shown = frame
            self._show(frame)
            if time.perf_counter() >= chunk_due_s:
                chunk_due_s = time.perf_counter() + PATH_CHUNK_S
                self._add_path_chunk()

    def _draw_cell(self) -> None:
        """The true surface, the wash line and the arm's geoms, once the trial has started."""
        view, scene = self.view, self.server.scene
        assert view.config is not None and view.model is not None
        surface = build_surface(view.config.surface, vertical_plane())
        mesh = surface_mesh(surface)
        add_mesh(self.server, "/surface", mesh)
        self._frame_camera(mesh.vertices_m, view.config.surface.wash_line_m)
        wash_line_m = wash_line_points(surface, view.config.surface.wash_line_m)
        scene.add_line_segments(
            "/wash_line", polyline_segments(wash_line_m), WASH_LINE_RGB, thickness=0.006
        )
        model = view.model
        body_index = {int(body): k for k, body in enumerate(view.body_ids)}
        names: list[str] = []
        for body in map(int, view.body_ids):  # a parent's id is below its children's
            parent = int(model.body_parentid[body])
            while parent > 0 and parent not in body_index:
                parent = int(model.body_parentid[parent])
            self._parents.append(body_index.get(parent, -1))
            names.append(f"{names[self._parents[-1]] if parent > 0 else '/arm'}/body{body}")
            self._bodies.append(scene.add_frame(names[-1], show_axes=False))
        for geom in map(int, view.geom_ids):
            body = body_index[int(model.geom_bodyid[geom])]
            if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) == TOOL_PLATE:
                self._plate = body, model.geom_quat[geom].copy()
            shape = geom_mesh(model, geom)
            if shape is not None:
                scene.add_mesh_simple(
                    f"{names[body]}/geom{geom}", shape.vertices, shape.faces,
                    color=ARM_RGB, position=tuple(model.geom_pos[geom]),
                    wxyz=tuple(model.geom_quat[geom]),
                )  # fmt: skip
        side_m = view.config.tool.pad_width_m
        self._pad = scene.add_box("/pad", PAD_RGB, (side_m, side_m, PAD_THICKNESS_M))

    def _frame_camera(self, surface_m: np.ndarray, wash_line_m: float) -> None:
        """The camera of the browsers that open the page from now on (one opened before the
        trial started keeps its own until reloaded): on the surface below the wash line (what a
        job cleans), from the robot's side (world -x), a little above."""
        below_m = surface_m[surface_m[:, 2] <= wash_line_m]
        below_m = below_m if len(below_m) else surface_m
        centre_m = below_m.mean(axis=0)
        span_m = float(np.ptp(below_m, axis=0).max())
        camera = self.server.initial_camera
        camera.look_at = tuple(centre_m)
        camera.position = tuple(centre_m + np.array([-1.2, -0.4, 0.3]) * span_m)
        camera.up = (0.0, 0.0, 1.0)

    def _show(self, frame: LiveFrame) -> None:
        """The frame's S origin onto the path; with a browser connected, the arm and the pad
        (a box at S, turned as the tool's plate) at the frame's pose, and the readout."""
        self._path.append(frame.row)
        if not self.server.get_clients():
            return
        row = frame.row
        with self.server.atomic():
            for handle, (position_m, wxyz) in zip(
                self._bodies, self._on_parents(frame), strict=True
            ):
                if np.abs(position_m - handle.position).max() > SENT_CHANGE:
                    handle.position = position_m
                if np.abs(wxyz - handle.wxyz).max() > SENT_CHANGE:
                    handle.wxyz = wxyz
            if self._pad is not None:
                self._pad.position = row[[_COLUMN[name] for name in PAD_COLUMNS]]
                if self._plate is not None:
                    body, plate_wxyz = self._plate
                    world_wxyz = np.empty(4)
                    mujoco.mju_mulQuat(world_wxyz, frame.body_wxyz[body], plate_wxyz)
                    self._pad.wxyz = world_wxyz
        force_n, setpoint_n = row[_COLUMN["sensor_fz_n"]], row[_COLUMN["setpoint_n"]]
        self.readout.content = (
            f"**t** {row[_COLUMN['t_s']]:.2f} s (live)  \n"
            f"**phase** {PHASES[int(row[_COLUMN['phase']])]}, "
            f"patch {int(row[_COLUMN['patch_index']])}  \n"
            f"**measured force** {force_n:.1f} N (set point {setpoint_n:.1f} N)"
        )

    def _on_parents(self, frame: LiveFrame) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Each body's pose on its parent's frame (the world's for the root): position, wxyz."""
        to_parent = np.empty(4)
        for k, parent in enumerate(self._parents):
            if parent < 0:
                yield frame.body_pos_m[k], frame.body_wxyz[k]
                continue
            position_m, wxyz = np.empty(3), np.empty(4)
            mujoco.mju_negQuat(to_parent, frame.body_wxyz[parent])
            mujoco.mju_rotVecQuat(
                position_m, frame.body_pos_m[k] - frame.body_pos_m[parent], to_parent
            )
            mujoco.mju_mulQuat(wxyz, to_parent, frame.body_wxyz[k])
            yield position_m, wxyz

    def _add_path_chunk(self) -> None:
        """The path since the last node as a new line node; its last point starts the next."""
        if len(self._path) < 2:
            return
        rows = np.array(self._path)
        self._path = self._path[-1:]
        config = self.view.config
        assert config is not None
        limit_n = config.safety.force_limit_factor * config.task.force_n
        colours = force_colours(rows[:, _COLUMN["sensor_fz_n"]], limit_n)
        points_m = rows[:, [_COLUMN[name] for name in PAD_COLUMNS]]
        self.server.scene.add_line_segments(
            f"/path/{self._chunks}", polyline_segments(points_m),
            np.stack([colours[:-1], colours[1:]], axis=1), thickness=PATH_THICKNESS_M,
            position=tuple(-PATH_LIFT_M * vertical_plane().normal),
        )  # fmt: skip
        self._chunks += 1
