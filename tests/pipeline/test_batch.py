"""Batch loop: discovery, executors agree, crash isolation, incremental skips, campaign table.

These use the cheap module-level stand-in ``test_batch_fakes.fake_process`` so that the loop's
logic is tested on its own; ``test_batch_integration.py`` runs the real ``process_run``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest
from test_batch_fakes import fake_process, make_campaign

from rubexp._validate import SettingsError
from rubexp.pipeline.batch import discover_runs, is_run_dir, process_one, run_batch
from rubexp.pipeline.executors import ExecutorSpec

HERE = Path(__file__).resolve().parent
SERIAL = ExecutorSpec(kind="serial")
POOL = ExecutorSpec(kind="process", jobs=2)


def _batch(root: Path, spec: ExecutorSpec = SERIAL, **kw):
    return run_batch(root, executor=spec, process_fn=fake_process, **kw)


def _campaign(path: str | None) -> pd.DataFrame:
    assert path is not None
    return pd.read_csv(path)


def test_discover_runs_finds_runs_and_skips_results_and_hidden(tmp_path: Path) -> None:
    runs = make_campaign(tmp_path, n_runs=4)
    found = discover_runs(tmp_path)
    assert found == tuple(sorted(runs, key=lambda p: p.as_posix()))
    assert discover_runs(runs[0]) == (runs[0],)  # a run directory is its own campaign
    assert is_run_dir(runs[0]) and not is_run_dir(tmp_path)


def test_discover_runs_follows_symlinks_once(tmp_path: Path) -> None:
    runs = make_campaign(tmp_path / "data", n_runs=2)
    (tmp_path / "camp").mkdir()
    os.symlink(runs[0], tmp_path / "camp" / "linked")
    os.symlink(tmp_path / "camp", tmp_path / "camp" / "loop")  # a cycle must not hang
    assert [p.name for p in discover_runs(tmp_path / "camp")] == ["linked"]


def test_discover_runs_refuses_a_missing_root(tmp_path: Path) -> None:
    with pytest.raises(SettingsError, match="no such directory"):
        discover_runs(tmp_path / "nope")


def test_serial_batch_processes_every_run_and_writes_the_campaign(tmp_path: Path) -> None:
    runs = make_campaign(tmp_path, n_runs=5, n_records=3)
    res = _batch(tmp_path)
    assert [o.run for o in res.outcomes] == sorted(r.relative_to(tmp_path).as_posix()
                                                   for r in runs)
    assert {o.status for o in res.outcomes} == {"processed"}
    assert res.exit_code == 0
    table = _campaign(res.campaign_csv)
    assert Path(res.campaign_csv) == tmp_path / "campaign.csv"
    assert list(table.columns[:4]) == ["run", "rig", "sweep_direction", "nominal_speed_hz"]
    assert len(table) == 5 * 3
    # the rig column is each run's rig name, read from its rig.toml
    by_run = table.groupby("run")["rig"].first()
    for r in runs:
        assert by_run[r.relative_to(tmp_path).as_posix()] == r.parent.name
    # each run's own results are intact and equal to its slice of the campaign table
    own = pd.read_csv(runs[2] / "results" / "results.csv")
    part = table[table["run"] == runs[2].relative_to(tmp_path).as_posix()]
    assert part["speed_hz"].tolist() == own["speed_hz"].tolist()


def test_out_dir_takes_results_and_campaign(tmp_path: Path) -> None:
    make_campaign(tmp_path / "root", n_runs=2)
    res = _batch(tmp_path / "root", out_dir=tmp_path / "out")
    assert Path(res.campaign_csv) == tmp_path / "out" / "campaign.csv"
    for o in res.outcomes:
        assert Path(o.out_dir) == tmp_path / "out" / o.run
        assert (Path(o.out_dir) / "results.csv").is_file()
        assert not (Path(o.run_dir) / "results").exists()


def test_serial_and_pool_give_identical_results(tmp_path: Path) -> None:
    make_campaign(tmp_path / "a", n_runs=6)
    make_campaign(tmp_path / "b", n_runs=6)
    serial = _batch(tmp_path / "a", SERIAL)
    pool = _batch(tmp_path / "b", POOL)
    assert [o.comparable() for o in serial.outcomes] == [o.comparable() for o in pool.outcomes]
    pd.testing.assert_frame_equal(_campaign(serial.campaign_csv), _campaign(pool.campaign_csv))


@pytest.fixture
def dask_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """Dask workers are fresh processes: let them import the fakes by name."""
    pytest.importorskip("distributed")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE),
                                                      os.environ.get("PYTHONPATH", "")]))


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_results(tmp_path: Path, dask_path: None) -> None:
    make_campaign(tmp_path / "a", n_runs=6)
    make_campaign(tmp_path / "b", n_runs=6)
    serial = _batch(tmp_path / "a", SERIAL)
    dask = _batch(tmp_path / "b", ExecutorSpec(kind="dask", jobs=2))
    assert dask.executor == "dask LocalCluster (2 workers)"
    assert [o.comparable() for o in serial.outcomes] == [o.comparable() for o in dask.outcomes]
    pd.testing.assert_frame_equal(_campaign(serial.campaign_csv), _campaign(dask.campaign_csv))


@pytest.mark.slow
def test_dask_scheduler_crash_loses_no_other_run(tmp_path: Path, dask_path: None) -> None:
    import dask
    import distributed

    make_campaign(tmp_path, n_runs=6)
    # An existing cluster, joined by address (the --scheduler path), with Dask's default
    # retries: the crashing run kills a worker on every try; the others must all come through.
    # The cluster's own rule closes a worker's nanny for good when its restart takes longer
    # than lost-worker-timeout (15 s by default, exceeded on a loaded 2-core machine): given
    # 120 s, the workers this test kills come back however busy the machine is.
    with dask.config.set({"distributed.deploy.lost-worker-timeout": "120s"}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None, memory_limit="1GiB") as cluster:
        res = _batch(tmp_path, ExecutorSpec(kind="dask", scheduler=cluster.scheduler_address),
                     settings={"crash_on": "run_003"})
    status = {o.run.split("/")[-1]: o for o in res.outcomes}
    assert status["run_003"].status == "failed"
    assert "worker process died" in status["run_003"].reason
    # A bystander whose summary died with a worker after its results were written is found
    # up to date when run again: skipped, not lost.
    others = [o for n, o in status.items() if n != "run_003"]
    assert all(o.status in ("processed", "skipped") for o in others), [
        (o.run, o.status, o.reason) for o in others]
    assert all(Path(o.results_csv).is_file() for o in others)
    assert len(status) == 6 and res.exit_code == 1
    assert set(_campaign(res.campaign_csv)["run"]) == {o.run for o in others}


@pytest.mark.slow
def test_a_scheduler_without_workers_fails_its_runs_instead_of_waiting(
        tmp_path: Path, dask_path: None) -> None:
    import distributed

    make_campaign(tmp_path, n_runs=3)
    # a cluster whose workers are all gone (a nanny whose restart failed does not come back):
    # the batch ends, every run failed with the reason, instead of waiting for ever
    with distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=None) as cl:
        res = _batch(tmp_path, ExecutorSpec(kind="dask", scheduler=cl.scheduler_address,
                                            no_worker_grace_s=1.0))
    assert len(res.outcomes) == 3 and res.exit_code == 1
    for o in res.outcomes:
        assert o.status == "failed"
        assert "no worker for 1 s" in o.reason, o.reason


def test_a_crashing_worker_loses_no_other_run(tmp_path: Path) -> None:
    runs = make_campaign(tmp_path, n_runs=7)
    res = _batch(tmp_path, POOL, settings={"crash_on": "run_002"})
    status = {o.run.split("/")[-1]: o for o in res.outcomes}
    assert len(status) == 7
    assert status["run_002"].status == "failed"
    assert "worker process died" in status["run_002"].reason
    # as on Dask: a bystander in flight when the pool broke is run again alone; when its
    # results were written before it was lost it is found up to date (skipped), not lost
    assert all(o.status in ("processed", "skipped")
               for name, o in status.items() if name != "run_002")
    assert sum(o.status == "processed" for o in status.values()) >= 3  # 4 in flight at most
    assert res.exit_code == 1
    for r in runs:
        assert (r / "results" / "results.csv").is_file() == (r.name != "run_002")
    assert "run_002" in res.table() and "worker process died" in res.table()


@pytest.mark.parametrize("spec", [SERIAL, POOL], ids=["serial", "pool"])
def test_an_exception_fails_one_run_only(tmp_path: Path, spec: ExecutorSpec) -> None:
    make_campaign(tmp_path, n_runs=4)
    res = _batch(tmp_path, spec, settings={"raise_on": "run_001"})
    failed = res.failed
    assert [o.run.split("/")[-1] for o in failed] == ["run_001"]
    assert "RuntimeError: boom on run_001" in failed[0].reason
    assert len(res.processed) == 3 and res.exit_code == 1
    assert set(_campaign(res.campaign_csv)["run"]) == {o.run for o in res.processed}


def test_failed_records_are_listed_and_set_exit_code(tmp_path: Path) -> None:
    make_campaign(tmp_path, n_runs=2, n_records=3)
    res = _batch(tmp_path, settings={"fail_record_on": "run_000"})
    o = res.outcomes[0]
    assert o.status == "processed" and o.n_failed == 1
    assert o.failures == (("records/rec_000.h5", "truncated record"),)
    assert res.exit_code == 1 and res.n_failed_records == 1
    assert "records/rec_000.h5: truncated record" in res.table()


def test_incremental_skip_force_and_changed_inputs(tmp_path: Path) -> None:
    runs = make_campaign(tmp_path, n_runs=4)
    first = _batch(tmp_path, settings={"gain": 2.0})
    again = _batch(tmp_path, settings={"gain": 2.0})
    assert {o.status for o in again.outcomes} == {"skipped"}
    # skipped runs still feed the campaign table, unchanged
    pd.testing.assert_frame_equal(_campaign(first.campaign_csv), _campaign(again.campaign_csv))
    (runs[1] / "records" / "rec_001.h5").write_bytes(b"changed")
    changed = _batch(tmp_path, settings={"gain": 2.0})
    assert [o.run for o in changed.processed] == [runs[1].relative_to(tmp_path).as_posix()]
    forced = _batch(tmp_path, settings={"gain": 2.0}, force=True)
    assert len(forced.processed) == 4
    forced_speeds = _campaign(forced.campaign_csv)["speed_hz"]
    other = _batch(tmp_path, settings={"gain": 3.0})
    assert len(other.processed) == 4
    # speeds scale with the gain: exact up to float rounding of one multiplication
    ratio = _campaign(other.campaign_csv)["speed_hz"] / forced_speeds
    assert ratio.round(12).unique().tolist() == [1.5]


def test_progress_is_called_once_per_run(tmp_path: Path) -> None:
    make_campaign(tmp_path, n_runs=3)
    seen = []
    res = _batch(tmp_path, POOL, progress=lambda i, n, o: seen.append((i, n, o)))
    assert [(i, n) for i, n, _ in seen] == [(0, 3), (1, 3), (2, 3), (3, 3)]
    assert seen[0][2] is None
    assert sorted(o.run for _, _, o in seen[1:]) == [o.run for o in res.outcomes]


def test_empty_root_gives_an_empty_result(tmp_path: Path) -> None:
    res = _batch(tmp_path)
    assert res.outcomes == () and res.campaign_csv is None and res.exit_code == 0


def test_bad_settings_type_is_a_settings_error(tmp_path: Path) -> None:
    with pytest.raises(SettingsError, match="settings"):
        _batch(tmp_path, settings=[("gain", 1.0)])


def test_process_one_turns_errors_into_failed_outcomes(tmp_path: Path) -> None:
    make_campaign(tmp_path, n_runs=1)
    run = discover_runs(tmp_path)[0]
    out = process_one(fake_process, "r", str(run), None, {"raise_on": run.name}, None, False,
                      None)
    assert out.status == "failed" and "boom" in out.reason and "test_batch_fakes.py" in out.reason
    gone = process_one(fake_process, "r", str(tmp_path / "missing"), None, None, None, False,
                       None)
    # an environment failure (here a folder that vanished) is named by its path, in words
    assert gone.status == "failed" and gone.reason.startswith(str(tmp_path / "missing"))
    assert "no such file or directory" in gone.reason.lower()
