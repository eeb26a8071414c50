"""``cabclean web``: the replay drawn from a run folder, its server, and the folders it refuses;
``cabclean run --web``: the live view the loop writes and its server."""

from __future__ import annotations

import io
import re
import shutil
import signal
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Page, expect, sync_playwright
from test_cli import TINY, invoke  # the tiny trial and the in-process CLI

from cabclean.config import load_config
from cabclean.log import TrialLog, read_log
from cabclean.metrics.coverage import SoilRecord
from cabclean.prior import vertical_plane
from cabclean.report.front_view import NO_TRUTH_RGB, force_colours
from cabclean.runner import run_trial
from cabclean.sim.surfaces import build_surface
from cabclean.sim.trial import LIVE_COLUMNS, LiveView
from cabclean.web.arm import arm_poses
from cabclean.web.replay import (
    CLEAN_RGB,
    INK_RGB,
    MAX_PATH_ROWS,
    SOIL_LIFT_M,
    Replay,
    load_replay,
    prior_wireframe,
    shown_rows,
    soil_mesh,
)
from cabclean.web.server import build_view

VIRIDIS_LOW = (68, 1, 84)  # viridis at 0 and at 1, as matplotlib defines it
VIRIDIS_HIGH = (253, 231, 37)
# Headless Chromium has no GPU here: WebGL through ANGLE on SwiftShader, on the CPU.
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
BROWSER_TIMEOUT_MS = 90_000  # a software-rendered frame takes seconds on a loaded machine


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny trial's run folder, written by ``cabclean run``."""
    folder = tmp_path_factory.mktemp("web")
    (folder / "tiny.yaml").write_text(TINY)
    out = folder / "run"
    result = invoke("run", folder / "tiny.yaml", "--out", out)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def replay(run_dir: Path) -> Replay:
    return load_replay(run_dir)


def test_the_path_is_the_logged_contact_frame_origin(run_dir: Path, replay: Replay) -> None:
    log = read_log(run_dir / "trial.parquet")
    assert len(log) < MAX_PATH_ROWS
    np.testing.assert_array_equal(replay.path_m, log.stack("px_m", "py_m", "pz_m"))
    np.testing.assert_array_equal(replay.t_s, log["t_s"])


def test_the_path_is_coloured_from_no_force_to_the_force_limit(replay: Replay) -> None:
    untouched = replay.true_force_n == 0.0
    pressed = replay.true_force_n > 19.0
    assert untouched.any() and pressed.any()
    assert (replay.path_colours[untouched] == VIRIDIS_LOW).all()
    # Viridis brightens from dark purple to yellow: 20 N of 30 N lies well up its green.
    assert (replay.path_colours[pressed, 1] > 150).all()


def test_force_colours_clip_at_the_limit_and_grey_without_truth() -> None:
    colours = force_colours(np.array([0.0, 30.0, 45.0, np.nan]), 30.0)
    np.testing.assert_array_equal(colours, [VIRIDIS_LOW, VIRIDIS_HIGH, VIRIDIS_HIGH, NO_TRUTH_RGB])


def test_the_wash_line_lies_at_its_height_across_the_surface(run_dir: Path, replay: Replay) -> None:
    config = load_config(run_dir / "config.yaml")
    extent = build_surface(config.surface, vertical_plane()).extent
    assert np.all(replay.wash_line_m[:, 2] == config.surface.wash_line_m)
    assert replay.wash_line_m[0, 1] == extent.u_min_m  # u is world y on the vertical plane
    assert replay.wash_line_m[-1, 1] == extent.u_max_m


def test_the_prior_wireframe_spans_the_told_outline_at_the_told_depth(
    run_dir: Path, replay: Replay
) -> None:
    prior = load_config(run_dir / "config.yaml").prior  # a flat prior: no plan circle, no lean
    points_m = replay.prior_m.reshape(-1, 3)
    np.testing.assert_allclose(points_m[:, 0], 0.0, atol=1e-12)  # depth 0: world x = 0
    np.testing.assert_allclose(
        [points_m[:, 1].min(), points_m[:, 1].max()], [-prior.width_m / 2, prior.width_m / 2]
    )
    wash_line_m = load_config(run_dir / "config.yaml").surface.wash_line_m
    np.testing.assert_allclose(
        [points_m[:, 2].min(), points_m[:, 2].max()], [prior.bottom_m, wash_line_m]
    )


def test_the_prior_wireframe_bends_round_the_plan_circle() -> None:
    config = load_config(None, ["prior.plan_radius_m=3.5", "prior.slope_deg=0"])
    points_m = prior_wireframe(config).reshape(-1, 3)
    u_m = points_m[:, 1]  # u is world y, the depth world x on the vertical plane
    np.testing.assert_allclose(points_m[:, 0], 3.5 - np.sqrt(3.5**2 - u_m**2), atol=1e-12)


def test_the_prior_wireframe_of_a_scan_lies_on_the_scanned_shape(tmp_path: Path) -> None:
    """A scan of a plate 4 cm deep, 2.0 m wide from 0.5 m to 2.2 m: the wireframe at its depth
    over its outline (the box inside its silhouette, up to the wash line)."""
    u_m, v_m = np.meshgrid(np.arange(-1.0, 1.0001, 0.01), np.arange(0.5, 2.2001, 0.01))
    points_0 = np.column_stack([np.full(u_m.size, 0.04), u_m.ravel(), v_m.ravel()])
    np.save(tmp_path / "plate.npy", points_0)
    config = load_config(None, [f"prior.scan={tmp_path / 'plate.npy'}"])
    points_m = prior_wireframe(config).reshape(-1, 3)
    np.testing.assert_allclose(points_m[:, 0], 0.04, atol=1e-6)  # world x is the depth
    assert points_m[:, 1].min() == pytest.approx(-1.0, abs=0.01)
    assert points_m[:, 1].max() == pytest.approx(1.0, abs=0.01)
    assert points_m[:, 2].max() == pytest.approx(config.surface.wash_line_m)


def test_the_surface_mesh_lies_on_the_true_surface(replay: Replay) -> None:
    vertices = replay.surface.vertices_m
    assert np.all(vertices[:, 0] == 0.0)  # the plane kind at depth 0: world x = 0
    assert replay.surface.faces.max() == len(vertices) - 1


def test_the_triangles_face_the_robot(replay: Replay) -> None:
    a, b, c = (replay.surface.vertices_m[replay.surface.faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    assert np.all(normals[:, 0] < 0.0)  # towards the robot, along -n = world -x


def test_the_soil_mesh_is_lifted_off_the_surface_and_inked_by_what_is_left() -> None:
    surface = build_surface(load_config(None, ["surface.kind=plane"]).surface, vertical_plane())
    remaining = np.zeros((2, 3))
    remaining[:, 0] = 1.0  # the first column as soiled, the rest clean
    soil = SoilRecord(
        remaining=remaining, initial=np.ones((2, 3)), wiped=np.zeros((2, 3), dtype=bool),
        cell_m=0.01, u0_m=0.5, v0_m=1.0,
    )  # fmt: skip
    mesh = soil_mesh(surface, soil)
    np.testing.assert_allclose(mesh.vertices_m[:, 0], -SOIL_LIFT_M)
    np.testing.assert_allclose(mesh.vertices_m[:3, 1], [0.505, 0.515, 0.525])
    colours = mesh.colours.reshape(2, 3, 3)
    assert (colours[:, 0] == INK_RGB).all()
    assert (colours[:, 1:] == CLEAN_RGB).all()


def test_the_touch_map_points_lie_on_the_felt_surface(replay: Replay) -> None:
    assert len(replay.touch_points_m) > 0
    assert np.all(np.abs(replay.touch_points_m[:, 0]) < 1e-3)  # the plane at world x = 0


def test_a_fixed_base_is_the_one_station(run_dir: Path, replay: Replay) -> None:
    config = load_config(run_dir / "config.yaml")
    np.testing.assert_array_equal(replay.stations_m, [config.robot.base_pos_m])


def test_the_arm_at_the_logged_joint_angles_holds_its_sponge_on_the_path(replay: Replay) -> None:
    sponge = [geom.name for geom in replay.arm.geoms].index("arm/sponge")
    distance_m = np.linalg.norm(replay.arm.positions_m[:, sponge] - replay.path_m, axis=1)
    assert distance_m.max() < 0.02  # the sponge's centre, within its thickness of the face's


def test_the_arm_slides_along_the_rail_to_where_the_logged_contact_frame_puts_it(
    run_dir: Path, replay: Replay
) -> None:
    config = load_config(run_dir / "config.yaml")
    log = read_log(run_dir / "trial.parquet")
    moved = TrialLog({**log.columns, "py_m": log["py_m"] + 0.3}, log.meta)  # 0.3 m along +y
    base_m = np.asarray(config.robot.base_pos_m)
    poses = arm_poses(config, moved, replay.rows, base_m, np.array([0.0, 1.0, 0.0]))
    shift_m = poses.positions_m - replay.arm.positions_m
    np.testing.assert_allclose(shift_m, np.broadcast_to([0.0, 0.3, 0.0], shift_m.shape), atol=1e-9)


def test_a_long_log_is_thinned_to_at_most_the_rows_shown_with_its_ends() -> None:
    rows = shown_rows(3 * MAX_PATH_ROWS + 7)
    assert len(rows) <= MAX_PATH_ROWS + 1
    assert rows[0] == 0 and rows[-1] == 3 * MAX_PATH_ROWS + 6
    assert len(set(np.diff(rows[:-1]))) == 1


def test_the_server_answers_and_its_slider_spans_the_logged_time(replay: Replay) -> None:
    view = build_view(replay, "127.0.0.1", 0)
    try:
        with urllib.request.urlopen(view.url, timeout=10) as response:
            assert response.status == 200
            assert b"<html" in response.read().lower()
        assert view.slider.min == replay.t_s[0]
        assert view.slider.max == replay.t_s[-1]
    finally:
        view.server.stop()


def test_the_slider_puts_the_pad_and_the_readout_at_that_instant(replay: Replay) -> None:
    view = build_view(replay, "127.0.0.1", 0)
    try:
        sweep = replay.phases.index("sweep")
        view.show_time(float(replay.t_s[sweep]))
        np.testing.assert_allclose(view.pad.position, replay.path_m[sweep], atol=1e-6)
        assert "**phase** sweep" in view.readout.content
        assert f"{replay.true_force_n[sweep]:.1f} N" in view.readout.content
        for handle, position_m in zip(view.arm, replay.arm.positions_m[sweep], strict=True):
            np.testing.assert_allclose(handle.position, position_m, atol=1e-6)
    finally:
        view.server.stop()


@pytest.mark.parametrize("missing", ["config.yaml", "trial.parquet", "metrics.json"])
def test_a_folder_that_is_not_a_run_folder_is_refused(
    run_dir: Path, tmp_path: Path, missing: str
) -> None:
    for name in ("config.yaml", "trial.parquet", "metrics.json"):
        if name != missing:
            (tmp_path / name).write_bytes((run_dir / name).read_bytes())
    result = invoke("web", tmp_path)
    assert result.exit_code == 2
    assert result.output == f"error: {tmp_path}: not a run folder (no {missing})\n"


def test_without_viser_the_command_says_how_to_install_it(
    run_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "viser", None)  # import viser raises ImportError
    monkeypatch.delitem(sys.modules, "cabclean.web.server")
    result = invoke("web", run_dir)
    assert result.exit_code == 2
    assert "pip install 'cabclean[web]'" in result.output


def start_web(run_dir: Path) -> tuple[subprocess.Popen[str], str]:
    """``cabclean web RUN_DIR`` on any free port, and the address it prints."""
    return start_command("web", str(run_dir), "--port", "0")


def start_command(*args: str) -> tuple[subprocess.Popen[str], str]:
    """``cabclean ARGS`` in its own process, and the address it prints on its ``web: `` line."""
    process = subprocess.Popen(
        [sys.executable, "-m", "cabclean.cli", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert process.stdout is not None
    line = ""
    while not line.startswith("web: "):
        line = process.stdout.readline()
        if not line:
            process.kill()
            pytest.fail("the command ended before printing its address")
    return process, line.split(" at ")[1].split()[0]


def test_the_command_prints_its_address_and_stops_on_ctrl_c_with_130(run_dir: Path) -> None:
    process, url = start_web(run_dir)
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=30) == 130
    finally:
        process.kill()


def test_a_run_with_web_serves_the_page_while_it_runs(tmp_path: Path) -> None:
    (tmp_path / "tiny.yaml").write_text(TINY)
    process, url = start_command(
        "run", str(tmp_path / "tiny.yaml"), "--out", str(tmp_path / "run"), "--web", "--port", "0"
    )
    try:
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        assert process.poll() is None  # still loading or running the trial
        assert process.wait(timeout=300) == 0
    finally:
        process.kill()


def test_the_loop_writes_the_live_view_the_arm_where_the_log_has_the_pad(tmp_path: Path) -> None:
    (tmp_path / "tiny.yaml").write_text(TINY)
    config = load_config(tmp_path / "tiny.yaml")
    view = LiveView()
    run_trial(config, tmp_path / "run", progress=False, live=view)
    assert view.done and view.frame is not None and view.model is not None
    log = read_log(tmp_path / "run" / "trial.parquet")
    row = dict(zip(LIVE_COLUMNS, view.frame.row, strict=True))
    logged = int(np.flatnonzero(log["t_s"] == row["t_s"])[0])  # the frame is a logged row's
    assert log["sensor_fz_n"][logged] == row["sensor_fz_n"]
    model = view.model
    plate = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "arm/tool_plate")
    body = int(np.flatnonzero(view.body_ids == model.geom_bodyid[plate])[0])
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, view.frame.body_wxyz[body])
    rotation = rotation.reshape(3, 3)
    plate_m = view.frame.body_pos_m[body] + rotation @ model.geom_pos[plate]
    pad_m = log.stack("px_m", "py_m", "pz_m")[logged]
    behind_m = (pad_m - plate_m) @ rotation[:, 2]  # along the tool axis, plate to the pad's face
    assert 0.02 < behind_m < config.tool.pad_thickness_m + 0.005  # the sponge, maybe pressed
    assert np.linalg.norm(pad_m - plate_m - behind_m * rotation[:, 2]) < 0.002  # on the axis


@pytest.fixture(scope="module")
def page(run_dir: Path) -> Iterator[Page]:
    """The command's page, open in headless Chromium (Debian's), with the readout drawn."""
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run does)")
    process, url = start_web(run_dir)
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 800, "height": 600})
            page.set_default_timeout(BROWSER_TIMEOUT_MS)
            page.goto(url)
            page.get_by_text("log row").wait_for()
            yield page
            browser.close()
    finally:
        process.kill()


def test_the_browser_draws_the_scene_in_the_canvas(page: Page, tmp_path: Path) -> None:
    canvas = page.locator("canvas[data-engine^='three.js']")
    box = canvas.bounding_box()
    assert box is not None
    shot = tmp_path / "web.png"
    pixels = np.asarray(Image.open(io.BytesIO(page.screenshot(path=shot))).convert("RGB"))
    # The canvas's middle, clear of the panel (top right) and of any notice (top left).
    x0, y0, width, height = (int(box[key]) for key in ("x", "y", "width", "height"))
    middle = pixels[
        y0 + height * 3 // 10 : y0 + height * 7 // 10, x0 + width // 4 : x0 + width * 11 // 20
    ]
    colours = np.unique(middle.reshape(-1, 3), axis=0)
    assert len(colours) > 50, f"{len(colours)} colours in the canvas's middle"
    assert middle.std() > 10.0


def test_moving_the_slider_changes_the_time_shown(page: Page, replay: Replay) -> None:
    def shown(i: int) -> str:
        return f"t {replay.t_s[i]:.3f} s (log row {int(replay.rows[i])})"

    expect(page.get_by_text(shown(0))).to_be_visible()
    slider = page.get_by_role("slider")
    slider.focus()
    slider.press("End")  # the thumb to the slider's end: the last shown row
    expect(page.get_by_text(shown(-1))).to_be_visible()
    expect(page.get_by_text(shown(0))).to_have_count(0)


def test_without_a_run_folder_named_or_in_runs_it_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    result = invoke("web")
    assert result.exit_code == 2
    assert result.output == "error: no RUN_DIR given and no run folder in runs/\n"


def test_help_lists_web_after_report() -> None:
    commands = re.findall(r"^│ (\w+) ", invoke("--help").stdout, flags=re.MULTILINE)
    assert commands.index("web") == commands.index("report") + 1
