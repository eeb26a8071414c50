"""The soak's draws, its invariants and the documented list of abort reasons.

``benchmarks/soak.py`` is loaded from its file; one tiny real trial gives a folder whose
``metrics.json`` is then broken on purpose, to show that each invariant can fail.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from cabclean.config import TrialConfig, load_config
from cabclean.log import PHASES, TrialLog, read_log
from cabclean.metrics.safety import limit_stats
from cabclean.prior import vertical_plane
from cabclean.run_files import TrialResult
from cabclean.runner import run_trial
from cabclean.sim.surfaces import build_surface
from cabclean.stop_reasons import STOP_REASONS, stop_kind

REPO = Path(__file__).resolve().parents[1]
TINY = [  # a 0.12 m x 0.10 m patch of a plane: a few seconds simulated
    "task.scope=patch",
    "surface.kind=plane",
    "prior.plan_radius_m=null",  # the robot is told a flat plate
    "prior.slope_deg=0",
    'task.region={"u_min_m": 0.56, "u_max_m": 0.68, "v_min_m": 1.05, "v_max_m": 1.15}',
    "output.images=false",
    "output.report=false",
]


def load_soak() -> ModuleType:
    spec = importlib.util.spec_from_file_location("soak", REPO / "benchmarks" / "soak.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


soak = load_soak()


# --- the documented abort reasons ------------------------------------------------------------
LATE_CYCLE = (
    "driver stop: a control cycle came 20.0 ms after the last, " + "over the watchdog's 10.0 ms"
)


@pytest.mark.parametrize(
    ("reason", "kind"),
    [
        ("force 31.2 N above the limit 30.0 N (F/T, unfiltered)", "force limit"),
        (
            "sideways force 20.4 N above 17.0 N (F/T, unfiltered) (the pad snagged)",
            "sideways force (a snag)",
        ),
        (
            "joint torques at their limits for 0.051 s (joint7 at 12.0 N m of 12.0 N m)",
            "torques saturated",
        ),
        (
            "joint torques at their limits for 0.002 s (wrist_2 at -56.0 N m of 56.0 N m); the "
            "force then 23.3 N (F/T, unfiltered)",
            "torques saturated",
        ),
        (
            "patch 20 (station S5, row 1, column 1): the pad's upper edge crossed the wash line "
            "at a height of 2.003 m (line 2.000 m)",
            "wash line crossed",
        ),
        (
            "joint wrist_2_joint at 3.02 rad/s, above robot.max_joint_speed_rad_s = 3.0",
            "joint too fast",
        ),
        (
            "joint elbow_joint at its position limit (3.120 rad in [-3.142, 3.142])",
            "joint at its position limit",
        ),
        ("no contact within 0.30 m of the approach start", "no contact on approach"),
        ("patch 3 (station S1, row 3, column 1): contact lost for over 1.00 s", "contact lost"),
        (
            "a force of 963.4 N on the tool during a free move (limit 30.0 N)",
            "force in a free move",
        ),
        ("interrupted", "interrupted"),
        (
            "simulation diverged (MuJoCo found and reset a bad qpos and qvel)",
            "simulation diverged",
        ),
        (LATE_CYCLE, "driver stop: a late cycle"),
        (
            "driver stop: the robot reported F/T reading that are not 6 finite values",
            "driver stop: no number from the robot",
        ),
        (
            "driver stop: the controller gave a torque that is not finite",
            "driver stop: a torque not a number",
        ),
        (
            "driver stop: the controller did not arm its watchdog (setWatchdog failed)",
            "driver stop: the controller's watchdog not armed",
        ),
        (
            "driver stop: the controller did not take the torque (directTorque failed)",
            "driver stop: a torque not taken",
        ),
    ],
)
def test_each_abort_reason_the_code_gives_is_on_the_documented_list(reason: str, kind: str) -> None:
    assert stop_kind(reason) == kind


def test_a_reason_off_the_list_is_not_recognised() -> None:
    assert stop_kind("the robot felt unwell") is None
    assert stop_kind("force 31.2 N above the limit 30.0 N (F/T, unfiltered), and more") is None
    assert len(STOP_REASONS) == len(set(STOP_REASONS.values()))


@pytest.mark.parametrize(
    "reason",
    ["error: ValueError: boom", "driver stop: the arm felt unwell", "driver stop: error: boom"],
)
def test_an_exception_or_an_unknown_driver_stop_is_no_documented_reason(reason: str) -> None:
    assert stop_kind(reason) is None


# --- the draws --------------------------------------------------------------------------------
def test_a_draw_is_reproduced_from_its_seed_and_index(tmp_path: Path) -> None:
    first = soak.draw(1, 7, tmp_path / "a")
    again = soak.draw(1, 7, tmp_path / "b")
    assert [s.split("=")[0] for s in first] == [s.split("=")[0] for s in again]
    assert [s for s in first if "surface.file" not in s] == [
        s for s in again if "surface.file" not in s
    ]
    assert soak.draw(1, 8, tmp_path / "c") != first


def test_every_draw_is_a_valid_configuration_and_every_kind_is_drawn(tmp_path: Path) -> None:
    kinds = set()
    for index in range(40):
        config = load_config(None, soak.draw(3, index, tmp_path))
        kinds.add(config.surface.kind)
        region = config.task.region
        assert 0.32 <= region.u_min_m < region.u_max_m <= 0.92
        assert 0.90 <= region.v_min_m < region.v_max_m <= 1.30
        assert 10.0 <= config.task.force_n <= 30.0 and 0.05 <= config.task.speed_m_s <= 0.3
        margin_m = config.task.wash_line_margin_m
        assert region.v_max_m + margin_m <= config.surface.wash_line_m
        assert config.surface.wash_line_m <= region.v_max_m + margin_m + 0.02
    assert kinds == set(soak.KINDS)


def test_every_trial_gets_the_fixed_keys_and_the_builtin_sensor_no_gap_feel() -> None:
    assert soak.fixed_keys(["task.scope=patch"]) == list(soak.FIXED)
    on_ur = soak.fixed_keys(["task.scope=patch", "sensor.kind=ur_builtin"])
    assert "task.gap_feel=true" in soak.FIXED and "task.gap_feel=true" not in on_ur
    assert set(on_ur) == set(soak.FIXED) - {"task.gap_feel=true"}
    config = load_config(None, soak.fixed_keys([]))
    assert config.task.gap_feel and config.task.adaptive_contact


def test_the_depot_soaks_patches_are_the_plain_soaks_with_the_realism_items_added(
    tmp_path: Path,
) -> None:
    for index in range(40):
        depot = soak.draw(1, index, tmp_path / "depot", depot=True)
        if load_config(None, depot).task.scope == "patch":
            plain = soak.draw(1, index, tmp_path / "plain")
            strip = [item for item in plain if "surface.file" not in item]
            assert [item for item in depot[: len(plain)] if "surface.file" not in item] == strip
            assert all(item.startswith(("faults.", "sensor.")) for item in depot[len(plain) :])


def test_the_depot_soak_draws_fronts_of_one_and_two_patches_a_station_and_the_realism(
    tmp_path: Path,
) -> None:
    fronts, bottoms, keys = 0, set(), set()
    for index in range(60):
        drawn = soak.draw(1, index, tmp_path, depot=True)
        config = load_config(None, drawn)
        keys |= {item.split("=")[0] for item in drawn}
        if config.task.scope == "front":
            fronts += 1
            bottoms.add(config.prior.bottom_m)
            assert config.surface.kind == "cab_front" and config.prior.width_m == 1.0
            assert 0.0 <= config.surface.depth_offset_m <= soak.CAB_OFF_PRIOR_M
    assert 0.15 * 60 <= fronts <= 0.35 * 60 and bottoms == set(soak.FRONT_BOTTOMS_M)
    realism = {
        "faults.model_error", "faults.joint_friction_nm", "sensor.kind", "faults.delay_jitter_s",
        "faults.late_packet_rate", "faults.missed_cycle_rate",
    }  # fmt: skip
    assert realism <= keys


def test_a_draw_with_a_fault_is_not_deterministic_and_a_front_on_the_ideal_cell_is(
    tmp_path: Path,
) -> None:
    drawn = [soak.draw(1, index, tmp_path, depot=True) for index in range(60)]
    fronts = [sets for sets in drawn if "task.scope=front" in sets]
    assert any(soak.deterministic(sets) for sets in fronts)
    assert not any(soak.deterministic([*sets, "faults.delay_s=0.001"]) for sets in fronts)
    assert not any(soak.deterministic([*sets, "sensor.kind=external"]) for sets in fronts)


def cleaned_up_to(column: int) -> np.ndarray:
    cleaned = np.zeros((20, 30), bool)
    cleaned[:, :column] = True
    return cleaned


def test_soil_maps_a_cell_apart_agree_and_two_cells_apart_do_not() -> None:
    assert soak.cells_apart(cleaned_up_to(10), cleaned_up_to(10)) == 0
    assert soak.cells_apart(cleaned_up_to(10), cleaned_up_to(11)) == 0
    # column 11 cleaned by one run only, column 10 left by the other only: 20 cells each
    assert soak.cells_apart(cleaned_up_to(10), cleaned_up_to(12)) == 40


def test_a_drawn_depth_map_is_smooth_and_within_a_few_centimetres(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    path = soak._write_surface_file(rng, "heightmap", tmp_path / "map")
    depth = np.load(path)
    assert depth.shape == (71, 81) and depth.min() == 0.0 and depth.max() < 0.05


# --- the invariants can fail ------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_trial(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    return run_trial(load_config(None, TINY), tmp_path_factory.mktemp("tiny"), progress=False)


def broken_copy(trial: TrialResult, tmp_path: Path, **changes: object) -> Path:
    """The trial's folder copied, its metrics.json changed at dotted paths."""
    folder = tmp_path / "copy"
    shutil.copytree(trial.out_dir, folder)
    metrics = json.loads((folder / "metrics.json").read_text())
    for dotted, value in changes.items():
        *parents, leaf = dotted.split("__")
        node = metrics
        for key in parents:
            node = node[key]
        node[leaf] = value
    (folder / "metrics.json").write_text(json.dumps(metrics))
    return folder


def test_a_sound_trial_breaks_no_invariant(tiny_trial: TrialResult) -> None:
    row = {"status": tiny_trial.status, "abort_reason": tiny_trial.abort_reason}
    assert soak.check(tiny_trial.out_dir, row, load_config(None, TINY)) == []


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"status": "aborted", "abort_reason": "the robot felt unwell"}, "outside the documented"),
        ({"safety__total__max_n": 33.1}, "true total force 33.1 N"),
        ({"safety__total__longest_over_limit_s": 0.011}, "over the limit for 0.011 s"),
        ({"safety__total__max_n": None}, "no true total force figure"),
        ({"safety__total__longest_over_limit_s": None}, "no true total force figure"),
        ({"safety__limit_n": None}, "no true total force figure"),
        ({"safety": None}, "no true total force figure"),
    ],
)
def test_each_invariant_fails_on_a_trial_that_breaks_it(
    tiny_trial: TrialResult, tmp_path: Path, changes: dict[str, object], expected: str
) -> None:
    folder = broken_copy(tiny_trial, tmp_path, **changes)
    row = {"status": "completed", "abort_reason": None}
    broken = soak.check(folder, row, load_config(None, TINY))
    assert any(expected in line for line in broken), broken


def _log_with_a_bump(bump_from_s: float, bump_s: float, bump_n: float) -> TrialLog:
    """A synthetic log: 2 s at 1 kHz, the sweep from 0.5 s, 20 N of true force but for a bump."""
    t_s = np.round(np.arange(0.0, 2.0, 0.001), 6)
    phase = np.where(t_s >= 0.5, PHASES.index("sweep"), PHASES.index("contact")).astype(float)
    force_n = np.where((t_s >= bump_from_s) & (t_s < bump_from_s + bump_s - 1e-9), bump_n, 20.0)
    zero = np.zeros_like(t_s)
    columns = {"t_s": t_s, "phase": phase, "true_fx_n": zero, "true_fy_n": zero,
               "true_fz_n": force_n}  # fmt: skip
    return TrialLog(columns=columns, meta={"control_period_s": 0.001, "log_every": 1})


def _figures(log: TrialLog, limit_n: float) -> dict[str, object]:
    """The ``safety`` figures ``metrics.json`` gives for the log (``metrics.safety``)."""
    total_n = np.linalg.norm(log.stack("true_fx_n", "true_fy_n", "true_fz_n"), axis=1)
    stats = limit_stats(total_n, limit_n, 0.001)
    assert stats is not None
    return {"safety": {"limit_n": limit_n, "total": stats._asdict()}}


@pytest.mark.parametrize(
    ("bump_from_s", "mode", "breaks"),
    [
        (1.005, "hold", []),  # within the held dropout (1.0 to 1.02 s): the monitor was blind
        (1.5, "hold", ["true total force 45.0 N", "over the limit for 0.025 s"]),  # after it
        (1.005, "nan", ["true total force 45.0 N", "over the limit for 0.025 s"]),  # not blind
    ],
)
def test_only_a_held_dropout_the_log_shows_excuses_a_force_over_the_limit(
    bump_from_s: float, mode: str, breaks: list[str]
) -> None:
    # 25 ms at 45 N against a 30 N limit: 1.5x for longer than ALLOWANCE_S, but within it plus
    # the 20 ms the monitor was blind, when the bump meets the dropout's window.
    config = load_config(None, [*TINY, "faults.dropout_s=0.02", f"faults.dropout_mode={mode}"])
    log = _log_with_a_bump(bump_from_s, 0.025, 45.0)
    assert soak.blind_window_s(log, config) == (
        pytest.approx((1.0, 1.02)) if mode == "hold" else None
    )
    found = soak._force_breaks(_figures(log, 30.0), log, config)
    assert len(found) == len(breaks)
    assert all(expected in line for expected, line in zip(breaks, found, strict=True)), found


def test_a_held_dropout_excuses_no_longer_than_its_own_length() -> None:
    config = load_config(None, [*TINY, "faults.dropout_s=0.02", "faults.dropout_mode=hold"])
    too_long_s = soak.ALLOWANCE_S + 0.02 + 0.005
    log = _log_with_a_bump(1.005, too_long_s, 45.0)
    found = soak._force_breaks(_figures(log, 30.0), log, config)
    assert len(found) == 1 and "true total force over the limit for 0.035" in found[0], found


def test_the_pads_upper_edge_above_the_wash_line_breaks_an_invariant(
    tiny_trial: TrialResult,
) -> None:
    # The pad centre's top pass runs at 1.10 m, its upper edge at 1.15 m: a line at 1.12 m lies
    # between them, and the pad's edge in contact crosses it though its centre never does.
    row = {"status": tiny_trial.status, "abort_reason": None}
    config = load_config(None, TINY)
    lower = config.model_copy(
        update={"surface": config.surface.model_copy(update={"wash_line_m": 1.12})}
    )
    log = read_log(tiny_trial.out_dir / "trial.parquet")
    assert np.max(log["pz_m"][np.isfinite(log["true_contact_top_m"])]) < 1.12
    broken = soak.check(tiny_trial.out_dir, row, lower)
    assert any("above the wash line" in line for line in broken), broken


def test_a_trial_that_raised_or_left_no_metrics_breaks_an_invariant(
    tiny_trial: TrialResult, tmp_path: Path
) -> None:
    config = load_config(None, TINY)
    raised = {"status": "error", "abort_reason": "error: RuntimeError: boom"}
    assert soak.check(tiny_trial.out_dir, raised, config)
    folder = broken_copy(tiny_trial, tmp_path)
    (folder / "metrics.json").unlink()
    assert soak.check(folder, {"status": "completed", "abort_reason": None}, config)


# --- regressions: the soak's invariant breaks, kept -------------------------------------------
def told_as_found(config: TrialConfig) -> str:
    """``task.surface_depth_m`` at the true surface's nearest point over ``task.region`` (on a
    61 x 61 grid): what the robot was told of a depth map or mesh when the soak found these
    trials, before issue 28 kept the true surface from it."""
    r = config.task.region
    u, v = np.meshgrid(np.linspace(r.u_min_m, r.u_max_m, 61), np.linspace(r.v_min_m, r.v_max_m, 61))
    depth_m = build_surface(config.surface, vertical_plane()).depth(u, v)
    return f"task.surface_depth_m={float(np.min(depth_m))}"


def test_a_stiff_contact_behind_a_held_dropout_is_stopped_within_the_soaks_own_bounds(
    tmp_path: Path,
) -> None:
    """Seed 1, trial 143 of ``python benchmarks/soak.py --trials 300 --seed 1``: a surface 2.7x
    stiffer; the pad snags in a 1.7 cm gap at 0.29 m/s behind a 25.9 ms held dropout. The force
    limit stops it, with the true total force over the limit no longer than the dropout and
    the soak's allowance (see ``benchmarks/soak.py``): no looser figure here. It runs as it was
    found, the robot told where the true surface starts over the region (``told_as_found``)."""
    drawn = soak.draw(1, 143, tmp_path / "surfaces")
    config = load_config(None, [*drawn, told_as_found(load_config(None, drawn))])
    result = run_trial(config, tmp_path / "trial", progress=False)
    assert result.status == "aborted" and stop_kind(result.abort_reason or "") == "force limit"
    safety = result.metrics["safety"]
    total, limit_n = safety["total"], safety["limit_n"]
    log = read_log(result.out_dir / "trial.parquet")
    window_s = soak.blind_window_s(log, config)
    blind_longest_s, blind_peak_n = soak.blind_stretch(log, limit_n, window_s)
    assert total["longest_over_limit_s"] > 0.0
    assert window_s is not None and blind_longest_s == total["longest_over_limit_s"]
    assert blind_peak_n == total["max_n"]
    assert blind_longest_s <= soak.ALLOWANCE_S + (window_s[1] - window_s[0])
    row = {"status": result.status, "abort_reason": result.abort_reason}
    assert soak.check(result.out_dir, row, config) == []


def test_an_untared_bias_no_longer_meets_a_stiff_surface_over_the_force_limit(
    tmp_path: Path,
) -> None:
    """Seed 1, trial 166: a surface 2.8x stiffer, a 28.4 N set point and a -2.81 N bias, which
    read as a touch before the approach's tare and drove the pad through the air into the
    surface, over the force limit (aborted, until ``Supervisor._approach`` took a contact as a
    force beyond the free-air reading). Now it meets the surface at the approach's speed and
    cleans the patch with the true total force under the limit throughout."""
    drawn = soak.draw(1, 166, tmp_path / "surfaces")
    assert "faults.force_bias_n=-2.8082" in drawn
    config = load_config(None, [*drawn, told_as_found(load_config(None, drawn))])
    result = run_trial(config, tmp_path / "trial", progress=False)
    assert result.status == "completed"
    total = result.metrics["safety"]["total"]
    assert total["over_limit_s"] == 0.0 and total["max_fraction"] < 1.0
    row = {"status": result.status, "abort_reason": result.abort_reason}
    assert soak.check(result.out_dir, row, config) == []
