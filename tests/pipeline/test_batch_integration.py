"""Real batches: ``process_run`` on a small simulated campaign, serial = pool = Dask."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from rubexp.pipeline.batch import run_batch
from rubexp.pipeline.executors import ExecutorSpec

pytest.importorskip("rubexp.sim.sweeps")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both cases, stepped up and down at two speeds (records just long enough to analyse:
    8 revolutions at 10 Hz), plus a copy of each under a second date folder."""
    from rubexp.sim.sweeps import simulate_run

    root = tmp_path_factory.mktemp("campaign")
    for case in ("choi1994-case1", "choi1994-case2"):
        run = simulate_run(case, root / "day1" / case, speeds_hz=(10.0, 16.0), sweep="both",
                           duration_s=1.0, settle_s=0.5, sample_rate_hz=4000.0, noise=1.0,
                           seed=7, baseline_speeds_hz=(8.0, 14.0))
        shutil.copytree(run, root / "day2" / case)
    return root


def _table(path: str | None) -> pd.DataFrame:
    assert path is not None
    return pd.read_csv(path)


def test_real_batch_serial_equals_pool_and_is_incremental(campaign: Path,
                                                           tmp_path: Path) -> None:
    serial = run_batch(campaign, out_dir=tmp_path / "serial",
                       executor=ExecutorSpec(kind="serial"))
    assert [o.run for o in serial.outcomes] == ["day1/choi1994-case1", "day1/choi1994-case2",
                                                "day2/choi1994-case1", "day2/choi1994-case2"]
    assert all(o.status == "processed" and o.n_failed == 0 for o in serial.outcomes), \
        serial.table()
    table = _table(serial.campaign_csv)
    # 4 records per run (2 speeds x up/down), one window each for steady records
    assert len(table) == 16
    assert set(table["rig"]) == {"choi1994-case1", "choi1994-case2"}
    assert set(table["sweep_direction"]) == {"up", "down"}
    # the nominal speeds of the sweep come through, and the measured speeds match them to
    # 0.5 % (gear-derived speed of a simulated steady record; the simulator holds the speed)
    assert sorted(set(table["nominal_speed_hz"])) == [10.0, 16.0]
    rel = (table["speed_hz"] - table["nominal_speed_hz"]).abs() / table["nominal_speed_hz"]
    assert rel.max() < 5e-3
    # copies of the same run give the same results
    d1 = table[table["run"].str.startswith("day1")].drop(columns="run").reset_index(drop=True)
    d2 = table[table["run"].str.startswith("day2")].drop(columns="run").reset_index(drop=True)
    pd.testing.assert_frame_equal(d1, d2)

    pool = run_batch(campaign, out_dir=tmp_path / "pool", executor=ExecutorSpec(jobs=2))
    assert [o.comparable() for o in pool.outcomes] == [o.comparable() for o in serial.outcomes]
    pd.testing.assert_frame_equal(_table(pool.campaign_csv), table)

    again = run_batch(campaign, out_dir=tmp_path / "pool", executor=ExecutorSpec(kind="serial"))
    assert {o.status for o in again.outcomes} == {"skipped"}
    pd.testing.assert_frame_equal(_table(again.campaign_csv), table)
    changed = run_batch(campaign, out_dir=tmp_path / "pool", settings={"settle_s": 0.1},
                        executor=ExecutorSpec(kind="serial"))
    assert {o.status for o in changed.outcomes} == {"processed"}


@pytest.mark.slow
def test_real_batch_on_dask_equals_serial(campaign: Path, tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    serial = run_batch(campaign, out_dir=tmp_path / "serial",
                       executor=ExecutorSpec(kind="serial"), only=("speed", "whirl"))
    dask = run_batch(campaign, out_dir=tmp_path / "dask",
                     executor=ExecutorSpec(kind="dask", jobs=2), only=("speed", "whirl"))
    assert [o.comparable() for o in dask.outcomes] == [o.comparable() for o in serial.outcomes]
    pd.testing.assert_frame_equal(_table(dask.campaign_csv), _table(serial.campaign_csv))
