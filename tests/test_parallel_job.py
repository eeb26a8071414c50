"""A whole-front job's stations run apart (``sim.station_processes``), then merged into one folder.

The reduced front of ``test_job`` (two stations of one patch each, at 0.2 m/s) runs serially,
with its stations in two processes and as Dask tasks; the second station also runs alone in
this process. The first station apart is the serial job's first station row for row, since both
start from the same pose; the second, from its own start pose, is the same wherever it runs, and
the job's files are its stations' merged: one clock, the soil removed summed, the felt points
added."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cabclean.config import ConfigError, TrialConfig, load_config
from cabclean.log import PHASES, TrialLog, read_log
from cabclean.metrics.coverage import load_soil
from cabclean.parallel_job import STATIONS_DIR, run_station, station_patches, stations_apart
from cabclean.planning.job import plan_job
from cabclean.run_files import TrialResult
from cabclean.runner import run_trial
from cabclean.sim.scene import build_cell

REDUCED_FRONT = [  # test_job's: two columns of one row, two stations of one patch
    "prior.width_m=1.0",
    "prior.bottom_m=0.9",
    "surface.wash_line_m=1.3",
    "task.speed_m_s=0.2",
    "output.report=false",
    "output.images=false",
]


def config_of(*overrides: str) -> TrialConfig:
    return load_config(None, [*REDUCED_FRONT, *overrides])


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    return run_trial(config_of(), tmp_path_factory.mktemp("serial"), progress=False)


@pytest.fixture(scope="module")
def apart(tmp_path_factory: pytest.TempPathFactory) -> TrialResult:
    config = config_of("sim.station_processes=2")
    return run_trial(config, tmp_path_factory.mktemp("apart"), progress=False)


@pytest.fixture(scope="module")
def second_here(tmp_path_factory: pytest.TempPathFactory) -> TrialLog:
    """The second station run apart in this process, into a folder of its own."""
    config = config_of("sim.station_processes=2")
    cell_config, job = plan_job(config)
    folder = tmp_path_factory.mktemp("second") / "S2"
    start_q_rad = build_cell(cell_config, job).start_q_rad  # the job's, whose branch it keeps
    run_station(config, cell_config, job, station_patches(job)[1], folder, start_q_rad)
    return read_log(folder / "trial.parquet")


def log_of(result: TrialResult) -> TrialLog:
    return read_log(result.out_dir / "trial.parquet")


def rows(log: TrialLog) -> np.ndarray:
    return log.stack(*log.columns)


def same_rows(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def test_the_job_apart_completes_both_patches_in_two_processes(apart: TrialResult) -> None:
    assert apart.status == "completed", apart.abort_reason
    assert [patch["status"] for patch in apart.metrics["patches"]] == ["completed"] * 2
    assert apart.metrics["stations_apart"]["processes"] == 2


def test_the_first_station_apart_is_the_serial_jobs_first_row_for_row(
    serial: TrialResult, apart: TrialResult
) -> None:
    """Both start from the same pose at time 0; apart, the station ends at its lift-off,
    where the serial job goes on with the transfer to the next station."""
    serial_log, apart_log = log_of(serial), log_of(apart)
    first = int(np.sum(apart_log["patch_index"] == 0))
    assert same_rows(rows(apart_log)[:first], rows(serial_log)[:first])
    assert apart_log["phase"][first - 1] == PHASES.index("done")
    after = serial_log["phase"][first:]
    assert PHASES.index("rail") in after[serial_log["patch_index"][first:] == 0]


def test_the_second_station_runs_the_same_in_its_process_as_in_this_one(
    apart: TrialResult, second_here: TrialLog
) -> None:
    """A station apart depends on its start alone; the job's log holds it shifted in time to
    start where the first station ended."""
    apart_log = log_of(apart)
    second = apart_log["patch_index"] == 1
    first_end_s = apart.metrics["stations_apart"]["stations"][0]["sim_time_s"]
    shifted = rows(apart_log)[second]
    t_column = list(apart_log.columns).index("t_s")
    shifted[:, t_column] -= first_end_s
    here = rows(second_here)
    assert np.allclose(shifted[:, t_column], here[:, t_column], rtol=0, atol=1e-9)
    shifted[:, t_column] = here[:, t_column]
    assert same_rows(shifted, here)


def test_each_station_apart_starts_as_the_job_does_facing_its_own_patch(
    apart: TrialResult,
) -> None:
    """Each station's first row: S over its raster's first vertex, as far in front of its
    patch as the job's first start (the start pose, behind the approach start)."""
    log = log_of(apart)
    starts = [int(np.argmax(log["patch_index"] == k)) for k in (0, 1)]
    for patch, start in enumerate(starts):
        vertex_uv_m = np.asarray(log.meta["patches"][patch]["raster_uv_m"])[0]
        uv_m = [log["pos_u_m"][start], log["pos_v_m"][start]]
        assert np.allclose(uv_m, vertex_uv_m, rtol=0, atol=1e-4)
    assert log["pos_depth_m"][starts[1]] == pytest.approx(log["pos_depth_m"][0], abs=1e-4)


def test_the_job_apart_runs_on_one_clock(apart: TrialResult) -> None:
    t_s = log_of(apart)["t_s"]
    stations_s = sum(s["sim_time_s"] for s in apart.metrics["stations_apart"]["stations"])
    assert np.all(np.diff(t_s) > 0)
    assert t_s[-1] == pytest.approx(stations_s, abs=0.002)


def test_the_soil_map_apart_is_the_stations_removal_summed(apart: TrialResult) -> None:
    """Removal adds up and what is left is clipped at 0: the job's soil left is 1 less every
    station's removal, where each station's file keeps its own left."""
    job = load_soil(apart.out_dir / "soil.npz")
    stations = [load_soil(apart.out_dir / STATIONS_DIR / f"S{k}" / "soil.npz") for k in (1, 2)]
    removed = sum(1.0 - station.remaining for station in stations)
    assert np.allclose(job.remaining, np.clip(1.0 - removed, 0.0, None), rtol=0, atol=1e-12)
    assert np.array_equal(job.wiped, stations[0].wiped | stations[1].wiped)
    assert np.sum(stations[0].wiped & stations[1].wiped) > 100  # the seam both wiped


def test_the_touch_map_apart_holds_every_stations_felt_points(apart: TrialResult) -> None:
    """The points felt added cell by cell, each seen last at the job's time: the second
    station's shifted by the first's end."""

    def grids(folder: Path) -> tuple[np.ndarray, np.ndarray]:
        with np.load(folder / "touch_map.npz") as touch:
            return np.asarray(touch["count"]), np.asarray(touch["last_seen_s"])

    (job_count, job_seen_s) = grids(apart.out_dir)
    (count_1, seen_1_s), (count_2, seen_2_s) = (
        grids(apart.out_dir / STATIONS_DIR / f"S{k}") for k in (1, 2)
    )
    assert count_1.sum() > 0 and count_2.sum() > 0
    assert np.array_equal(job_count, count_1 + count_2)
    first_end_s = apart.metrics["stations_apart"]["stations"][0]["sim_time_s"]
    second = count_2 > 0
    assert np.allclose(job_seen_s[second], seen_2_s[second] + first_end_s, rtol=0, atol=1e-3)
    assert np.array_equal(job_seen_s[~second], seen_1_s[~second], equal_nan=True)


def test_dask_tasks_write_the_files_of_the_local_processes(
    apart: TrialResult, tmp_path: Path
) -> None:
    distributed = pytest.importorskip("dask.distributed")
    config = config_of("sim.station_processes=2")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        on_dask = run_trial(config, tmp_path, progress=False, scheduler=cluster.scheduler_address)
    assert on_dask.metrics["stations_apart"]["processes"] == "dask"
    for name in ("trial.parquet", "soil.npz", "touch_map.npz"):
        assert (tmp_path / name).read_bytes() == (apart.out_dir / name).read_bytes(), name


def test_one_process_a_station_is_the_serial_job_by_default() -> None:
    config = config_of()
    assert config.sim.station_processes == 1
    assert not stations_apart(config, plan_job(config).job)


@pytest.mark.parametrize(
    "key", ["output.video=true", "control.identify_payload=true", "safety.link_clearance_m=0.03"]
)
def test_stations_apart_refuse_what_one_process_alone_can_do(key: str) -> None:
    job = plan_job(config_of()).job
    config = config_of("sim.station_processes=2", key)
    with pytest.raises(ConfigError, match=rf"sim.station_processes: .*{key.split('=')[0]}"):
        stations_apart(config, job)


def test_a_scheduler_needs_stations_apart() -> None:
    config = config_of()
    with pytest.raises(ConfigError, match=r"--scheduler .* sim.station_processes"):
        stations_apart(config, plan_job(config).job, "tcp://127.0.0.1:8786")
