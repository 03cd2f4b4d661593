"""Executors: the serial executor behaves like a pool, specs are validated, Dask is optional."""

from __future__ import annotations

import multiprocessing
import operator
import os
import sys

import pytest

from rubexp._validate import SettingsError
from rubexp.pipeline.executors import (
    ExecutorSpec,
    SerialExecutor,
    as_spec,
    check_dask_available,
    check_scheduler_address,
    open_executor,
)


def _start_method(_: int) -> str:
    return multiprocessing.get_start_method()


def test_serial_executor_returns_finished_futures_and_stores_exceptions() -> None:
    ex = SerialExecutor()
    ok = ex.submit(operator.mul, 6, 7)
    bad = ex.submit(operator.truediv, 1, 0)
    assert ok.done() and ok.result() == 42
    assert isinstance(bad.exception(), ZeroDivisionError)
    assert list(ex.map(operator.neg, [1, 2])) == [-1, -2]
    ex.shutdown()
    with pytest.raises(RuntimeError):
        ex.submit(operator.neg, 1)


@pytest.mark.parametrize(("mp_context", "expected"),
                         [(None, "forkserver"), ("forkserver", "forkserver"), ("spawn", "spawn")])
def test_process_pool_never_forks_the_parent(mp_context: str | None, expected: str) -> None:
    # h5py and a fork of a process with open files do not mix: workers are forked from a
    # clean server (the default) or spawned, never forked from the batch process itself.
    spec = (ExecutorSpec(kind="process", jobs=2) if mp_context is None
            else ExecutorSpec(kind="process", jobs=2, mp_context=mp_context))
    with open_executor(spec) as handle:
        assert handle.breaks_on_crash and handle.max_in_flight == 4
        methods = set(handle.executor.map(_start_method, range(4)))
    assert methods == {expected}


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"kind": "threads"}, "executor"),
    ({"jobs": 0}, "jobs"),
    ({"jobs": 1.5}, "jobs"),
    ({"kind": "process", "scheduler": "tcp://x:1"}, "scheduler"),
    ({"kind": "dask", "scheduler": " "}, "scheduler"),
    ({"mp_context": "fork"}, "mp_context"),
])
def test_bad_specs_are_settings_errors(kwargs: dict, field: str) -> None:
    with pytest.raises(SettingsError) as info:
        ExecutorSpec(**kwargs)
    assert info.value.field == field


def test_as_spec_maps_cli_choices_and_refuses_two() -> None:
    assert as_spec().kind == "process"
    assert as_spec(jobs=3).n_workers == 3
    assert as_spec(serial=True).kind == "serial"
    assert as_spec(dask_local=True, jobs=2) == ExecutorSpec(kind="dask", jobs=2)
    assert as_spec(scheduler="tcp://h:8786").scheduler == "tcp://h:8786"
    with pytest.raises(SettingsError, match="--serial and --dask-local"):
        as_spec(serial=True, dask_local=True)


def test_missing_dask_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(SettingsError, match=r"pip install rubexp\[dask\]"):
        check_dask_available()
    with pytest.raises(SettingsError, match=r"rubexp\[dask\]"), \
            open_executor(ExecutorSpec(kind="dask")):
        pass


def test_unreachable_scheduler_is_a_settings_error() -> None:
    pytest.importorskip("distributed")
    # port 9 (discard) is closed here; a short timeout keeps the test quick
    spec = ExecutorSpec(kind="dask", scheduler="tcp://127.0.0.1:9", connect_timeout_s=1.0)
    with pytest.raises(SettingsError, match="cannot reach the Dask scheduler"), \
            open_executor(spec):
        pass


def test_dask_is_not_imported_by_the_batch_modules() -> None:
    import subprocess

    code = ("import sys, rubexp.pipeline.batch, rubexp.pipeline.executors, rubexp.cli; "
            "print('distributed' in sys.modules or 'dask' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("address", ["tcp://host:8786", "host:8786", "tls://a.b-c.example:1",
                                     "tcp://[::1]:8786", "ws://10.0.0.2:8786", "inproc://x"])
def test_well_formed_scheduler_addresses_are_accepted(address: str) -> None:
    assert check_scheduler_address(address) == address
    assert ExecutorSpec(kind="dask", scheduler=address).scheduler == address


@pytest.mark.parametrize(("address", "why"), [
    ("localhost", "no port"), ("tcp://host:notaport", "bad port"), ("tcp://:8786", "bad host"),
    ("http://host:8786", "unknown protocol"), ("tcp://host:0", "bad port"),
    ("tcp://host:65536", "bad port"), ("tcp://ho st:1", "bad host"), ("inproc://", "no name"),
    ("tcp://-host:1", "bad host"),
])
def test_malformed_scheduler_addresses_are_refused_by_name(address: str, why: str) -> None:
    with pytest.raises(SettingsError, match=why) as info:
        ExecutorSpec(kind="dask", scheduler=address)
    assert info.value.field == "scheduler" and repr(address) in str(info.value)


def test_an_interrupted_pool_stops_its_workers_at_once() -> None:
    """KeyboardInterrupt in the batch: the workers busy on 30 s tasks are stopped (SIGTERM,
    unwinding, then exit) instead of finishing their tasks (the old pool left them running)."""
    import time

    pids: tuple[int, ...] = ()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt), \
            open_executor(ExecutorSpec(kind="process", jobs=2)) as handle:
        futures = [handle.executor.submit(time.sleep, 30.0) for _ in range(4)]
        deadline = time.monotonic() + 30.0
        while len(pids) < 2 and time.monotonic() < deadline:
            pids = handle.executor.worker_pids()  # type: ignore[attr-defined]
            time.sleep(0.05)
        assert len(pids) == 2 and not any(f.done() for f in futures)
        raise KeyboardInterrupt
    assert time.monotonic() - t0 < 30.0  # not waited for the tasks
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_stop_python_cannot_raise_ends_the_worker_silently() -> None:
    """A worker's SIGTERM landing in a ``__del__`` or weakref callback: Python cannot raise
    the WorkerStop there and printed "Exception ignored in ..." with a traceback on the
    user's terminal (seen on a full disk), then went on; the worker's hook ends it silently."""
    import subprocess
    import sys

    code = ("import sys\nfrom rubexp.pipeline import workers\n{hook}"
            "class A:\n    def __del__(self):\n        raise workers.WorkerStop\n"
            "a = A()\ndel a\nprint('went on')\n")
    hooked = subprocess.run([sys.executable, "-c", code.format(
        hook="sys.unraisablehook = workers._unraisable\n")], capture_output=True, text=True,
        timeout=60)
    assert hooked.returncode == 128 + 15 and hooked.stderr == "" and hooked.stdout == ""
    plain = subprocess.run([sys.executable, "-c", code.format(hook="")], capture_output=True,
                           text=True, timeout=60)
    assert "Exception ignored" in plain.stderr and plain.stdout == "went on\n"


def test_the_worker_hook_reports_other_unraisable_errors_as_python_does(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import sys
    import types

    from rubexp.pipeline import workers

    seen: list[object] = []
    monkeypatch.setattr(sys, "__unraisablehook__", seen.append)
    other = types.SimpleNamespace(exc_value=ValueError("x"))
    workers._unraisable(other)
    assert seen == [other]
