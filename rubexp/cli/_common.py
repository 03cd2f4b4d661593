"""What every command does the same way: errors, exit codes, progress on a terminal.

Exit codes, on every command:

* 0 - everything asked for was done (every record of every run processed);
* 1 - an input (rig file, record, run, results) or the environment (disk full, read-only,
  permission) failed: each is named with its reason, one line each;
* 2 - a bad command-line option or value, named as typed (``--duration``, not ``duration_s``);
* 128 + N - interrupted by signal N, as a shell reports it: 130 for SIGINT (Ctrl-C), 143 for
  SIGTERM, 129 for SIGHUP. SIGTERM and SIGHUP unwind like Ctrl-C (:class:`Terminated`), so
  that nothing half written is left behind and a batch stops its workers and says what
  finished.

No Python traceback reaches a user: anything unexpected is one ``internal error`` line
(``RUBEXP_DEBUG=1`` shows the traceback).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import click

from rubexp.pipeline.workers import hard_exit_later

T = TypeVar("T")

__all__ = ["RubexpGroup", "call_api", "fail", "option_name", "Progress", "exit_if_failed",
           "rig_argument", "Terminated", "terminate_as_interrupt", "check_interrupt",
           "tell", "capped_jobs"]

_UNIT_SUFFIXES = ("_hz", "_s", "_m", "_mm", "_kg")


def option_name(field: str | None, ctx: click.Context | None = None) -> str | None:
    """The option of the current command that sets ``field``, as typed (``--duration``)."""
    if not field:
        return None
    ctx = ctx or click.get_current_context(silent=True)
    if ctx is None:
        return None
    base = field.split("[", 1)[0].split(".", 1)[0]
    candidates = [base] + [base[: -len(s)] for s in _UNIT_SUFFIXES if base.endswith(s)]
    for cand in candidates:
        for p in ctx.command.params:
            if p.name == cand and isinstance(p, click.Option):
                return max(p.opts, key=len)
    return None


def fail(message: str, code: int = 1) -> NoReturn:
    """Print ``error: message`` on stderr and exit with ``code``: one line, or one line per
    problem when the message lists several (each on its own line)."""
    for line in str(message).splitlines() or [""]:
        if line.strip():
            click.echo(f"error: {' '.join(line.split())}", err=True)
    sys.exit(code)


def tell(line: str) -> None:
    """One line for the user on stderr, while the command goes on (that it waits for
    another writer of its results folder; that ``--jobs`` was capped)."""
    click.echo(line, err=True)


def capped_jobs(jobs: int, warn: Callable[[str], None] = tell) -> int:
    """``--jobs``, or the CPUs available when it asks for more (more workers than CPUs only
    share them, each with its memory), saying so with ``warn(line)``."""
    from rubexp.pipeline.executors import default_jobs

    cpus = default_jobs()
    if jobs <= cpus:
        return jobs
    warn(f"warning: --jobs {jobs}: only {cpus} CPU(s) available to this process; using "
         f"{cpus} worker(s)")
    return cpus


def call_api(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """Call the Python API. A RubexpError about a value this command's options set is a
    usage error naming the option (exit 2); any other RubexpError is a failed input (1)."""
    from rubexp._validate import RubexpError, SettingsError

    try:
        return fn(*args, **kwargs)
    except RubexpError as exc:
        opt = option_name(exc.field)
        if opt is not None:
            detail = exc.problem + (f" (expected {exc.expected})" if exc.expected else "")
            raise click.UsageError(f"{opt}: {detail}") from None
        if isinstance(exc, SettingsError) and exc.source in ("--set", "--only"):
            raise click.UsageError(str(exc)) from None
        fail(str(exc))


def rig_argument(rig: str) -> Any:
    """Load the RIG argument: a name that is neither a file, a folder nor a bundled rig is a
    usage error (2); a rig file that is there but bad is a failed input (1)."""
    from rubexp.rig import BUNDLED_RIGS, load_rig

    if rig not in BUNDLED_RIGS and not Path(rig).exists():
        raise click.BadParameter(f"{rig!r} is not a rig.toml, a run directory or a bundled rig "
                                 f"(expected one of {', '.join(BUNDLED_RIGS)} or a path)",
                                 param_hint="RIG")
    return call_api(load_rig, rig)


def exit_if_failed(result: Any) -> None:
    """A run that could not be processed at all: its message on stderr and exit code 1."""
    if result.status == "failed":
        fail(result.message)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread so that everything unwinds as for Ctrl-C.

    Attributes
    ----------
    signum : int
        The signal.
    signal_name : str
        Its name (``"SIGTERM"``).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.signal_name = signal.Signals(signum).name


#: Seconds the unwinding after a signal may take before the process ends regardless.
_UNWIND_LIMIT_S = 15.0


_timers: list[threading.Timer] = []
_pending: list[KeyboardInterrupt] = []
_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


def _on_signal(signum: int, frame: Any) -> None:
    from rubexp.atomic import defer_interrupt

    for name in _SIGNALS:  # a second signal must not break the unwinding
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    _timers.append(hard_exit_later(128 + signum, _UNWIND_LIMIT_S))
    exc: KeyboardInterrupt = KeyboardInterrupt() if signum == signal.SIGINT \
        else Terminated(signum)
    _pending.append(exc)
    if not defer_interrupt(frame, exc):  # never raised inside HDF5's I/O
        raise exc


def check_interrupt() -> None:
    """Raise the interruption again when a signal came but its exception was lost (raised
    where Python only prints it, in a ``__del__`` or a weakref callback); called between
    records and runs."""
    if _pending:
        raise _pending[-1]


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """While inside, SIGINT raises KeyboardInterrupt and SIGTERM and SIGHUP raise
    :class:`Terminated` (main thread only), each once; a signal landing inside the results
    writer's HDF5 I/O is raised when that returns, one landing where Python cannot raise it
    (a weakref callback) at the next :func:`check_interrupt` or at the end of the block;
    the unwinding may take 15 s."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = [getattr(signal, n) for n in _SIGNALS if hasattr(signal, n)]
    saved = {s: signal.getsignal(s) for s in sigs}
    saved_hook = sys.unraisablehook

    def unraisable(args: Any) -> None:
        # the interruption raised where Python can only print it (a weakref callback, a
        # __del__): not printed (a traceback) but kept, and raised below or between records
        if not any(args.exc_value is exc for exc in _pending):
            saved_hook(args)

    for s in sigs:
        signal.signal(s, _on_signal)
    sys.unraisablehook = unraisable
    try:
        yield
        check_interrupt()  # a signal came and its exception was lost: interrupted all the same
    finally:
        sys.unraisablehook = saved_hook
        for s, h in saved.items():
            signal.signal(s, h)
        while _timers:  # unwound in time
            _timers.pop().cancel()
        _pending.clear()


#: Seconds the output may take to flush when a signal ends the process outside a command's
#: work (a reader that stopped reading leaves the pipe full, and a flush would wait forever).
_FLUSH_LIMIT_S = 2.0


def _end_now(code: int, say: Callable[[], None] | None = None) -> NoReturn:
    """End the process with ``code`` after ``say`` and a flush of the output so far, each
    given :data:`_FLUSH_LIMIT_S` at most (a full pipe must not hold the end)."""
    hard_exit_later(code, _FLUSH_LIMIT_S)
    if say is not None:
        with contextlib.suppress(Exception):
            say()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _end_finished(code: Any) -> None:
    """End the program whose command has returned ``code`` (an int; anything else is left to
    Python): the exit functions run, the output is flushed (waiting for a slow reader, as
    Python's own exit does), and the process ends without the interpreter's teardown, which
    frees every module and object one by one (0.3-0.5 s of CPU once scipy, pandas and h5py
    are loaded) for a process that is ending anyway. Left to Python when a thread other
    than a daemon is still running (its exit joins those first) and under a profiler or a
    tracer (``python -m cProfile``, a debugger: what they do after the program is theirs)."""
    if not isinstance(code, int) or isinstance(code, bool):
        return
    if sys.getprofile() is not None or sys.gettrace() is not None:
        return
    if any(t.is_alive() and not t.daemon for t in threading.enumerate()
           if t is not threading.main_thread()):
        return
    try:
        atexit._run_exitfuncs()  # every exit function, once (the list is cleared after)
    except BaseException:  # noqa: BLE001 - as at Python's exit: printed, the exit goes on
        traceback.print_exc()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _ignore_late_signals() -> None:
    """The program's last exit function: a signal from now on is ignored. Its work is done
    and its output flushed; what is left is the interpreter freeing memory, where Python's
    default handlers (put back after the exit functions) ended it with -2 for a Ctrl-C
    instead of the command's exit code."""
    for name in _SIGNALS:
        if hasattr(signal, name):
            with contextlib.suppress(ValueError, OSError):
                signal.signal(getattr(signal, name), signal.SIG_IGN)


def _exit_quietly(signum: int, _frame: Any) -> None:
    # outside a command's work (parsing, after it, the interpreter's teardown) there is
    # nothing to unwind: end now, with the output so far, as the signal would
    _end_now(128 + signum)


#: Seconds the interpreter's teardown may take once an interrupted command has unwound: by
#: then its results are whole or discarded, and what is left (joining the pools' threads,
#: the exit handlers) must not keep the process alive. A teardown that hung there once, in
#: tests/faults/test_kills.py, kept a SIGTERM'ed ``rubexp process`` alive for good.
_TEARDOWN_LIMIT_S = 5.0
#: Set when rubexp runs as the program (:meth:`RubexpGroup.__call__`), whose process ends
#: when the command does.
_AS_PROGRAM: list[bool] = []


def _interrupted(exc: KeyboardInterrupt) -> NoReturn:
    name = getattr(exc, "signal_name", "SIGINT")
    code = 128 + int(getattr(exc, "signum", signal.SIGINT))
    click.echo(f"interrupted ({name}): what was not finished was discarded, nothing half "
               "written was kept (run the command again to complete it)", err=True)
    if _AS_PROGRAM:  # the process ends after this (not a test's CliRunner, which goes on)
        t = threading.Timer(_TEARDOWN_LIMIT_S, _end_teardown, args=(code,))
        t.daemon = True
        t.start()
    sys.exit(code)


def _end_teardown(code: int) -> None:
    """End a teardown that outlived :data:`_TEARDOWN_LIMIT_S`, saying so in one line (and,
    with ``RUBEXP_DEBUG=1``, where every thread was)."""
    def say() -> None:
        sys.stderr.write(f"rubexp: the teardown took over {_TEARDOWN_LIMIT_S:g} s after the "
                         "interruption and was cut short (the results were already safe)\n")
        if os.environ.get("RUBEXP_DEBUG"):
            import faulthandler

            sys.stderr.flush()
            faulthandler.dump_traceback(all_threads=True)

    _end_now(code, say)


def _stop_pool_server() -> None:
    """The program ends after its pool's server (and its workers) have: none outlives it.
    Nothing to do when no pool was ever opened (the module was not even imported)."""
    executors = sys.modules.get("rubexp.pipeline.executors")
    if executors is None:
        return
    if threading.current_thread() is threading.main_thread():
        # the command's work is done and its exit code decided: a signal now (the stop
        # takes milliseconds) must not turn a finished command into an interrupted one
        for name in _SIGNALS:
            if hasattr(signal, name):
                signal.signal(getattr(signal, name), signal.SIG_IGN)
    executors.stop_pool_server()
#: The warning multiprocessing's resource tracker prints when the process that started it
#: ended without releasing its pools' semaphores (a SIGKILL): the tracker releases them then,
#: and its line reached the user's terminal after the kill ("5 leaked semaphore objects").
_TRACKER_WARNING = "ignore:resource_tracker:UserWarning"


def quiet_resource_tracker() -> None:
    """Have the resource tracker this program starts (with its first pool) clean up after a
    kill without a warning on the terminal: it takes this process's ``-W`` options, and gets
    this one. The program only: a library does not set warning filters."""
    if _TRACKER_WARNING not in sys.warnoptions:
        sys.warnoptions.append(_TRACKER_WARNING)


class RubexpGroup(click.Group):
    """A click group whose commands never show a traceback (see the module notes)."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        # The program (not a test's CliRunner, which calls .main): from here to the end of
        # the process a signal outside a command's work ends it quietly, never with a
        # KeyboardInterrupt traceback from the teardown.
        if threading.current_thread() is threading.main_thread():
            for name in _SIGNALS:
                if hasattr(signal, name):
                    signal.signal(getattr(signal, name), _exit_quietly)
            _AS_PROGRAM.append(True)
            # the first exit function registered runs last, just before Python puts the
            # default handlers back (after which a signal would end the process with -N)
            atexit.register(_ignore_late_signals)
        quiet_resource_tracker()
        try:
            return super().__call__(*args, **kwargs)
        except SystemExit as exc:  # how click's main always ends
            code = exc.code
            raise
        finally:
            _stop_pool_server()
            if _AS_PROGRAM and "code" in locals() and kwargs.get("standalone_mode", True):
                _end_finished(code)

    def invoke(self, ctx: click.Context) -> Any:
        from rubexp._validate import RubexpError

        try:
            with terminate_as_interrupt():
                return super().invoke(ctx)
        except (click.exceptions.ClickException, click.exceptions.Exit,
                click.exceptions.Abort, SystemExit):
            raise
        except KeyboardInterrupt as exc:
            _interrupted(exc)
        except RubexpError as exc:
            fail(str(exc))
        except OSError as exc:
            from rubexp.atomic import os_error_message

            fail(os_error_message(exc))
        except MemoryError:
            fail("out of memory (the input or the settings ask for more than this machine "
                 "has; see `rubexp settings`)")
        except Exception as exc:  # noqa: BLE001 - the last line of defence
            if os.environ.get("RUBEXP_DEBUG"):
                traceback.print_exc()
            tb = traceback.extract_tb(exc.__traceback__)
            at = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
            fail(f"internal error {type(exc).__name__}: {exc}{at}; please report it "
                 "(RUBEXP_DEBUG=1 shows the traceback)")


class Progress:
    """Progress on stderr, never on stdout (which holds what a script reads: tables, JSON).

    On a terminal, ``label [done/total] item`` on one line, redrawn in place. In a pipe or a
    log (where a carriage return leaves a wall of half-lines), a plain line of the same text
    with the time so far, at most one every :attr:`interval_s` seconds and none before the
    first interval has passed: a command that ends within seconds prints none, a long one
    shows it is alive and how far it got. ``enabled``: None chooses from stderr (a terminal
    or not), True forces the bar, False prints nothing (``--quiet``). ``clock``: the time
    source of the lines' throttle (seconds).
    """

    #: Seconds between two plain lines (pipes and logs).
    interval_s = 5.0

    def __init__(self, label: str, enabled: bool | None = None,
                 clock: Callable[[], float] | None = None) -> None:
        import time

        self.label = label
        self.mode = ("bar" if enabled or (enabled is None and sys.stderr.isatty())
                     else "lines" if enabled is None else "off")
        self.enabled = self.mode != "off"
        self._clock = clock or time.monotonic
        self._t0 = self._last = self._clock()
        self._width = 0

    def __call__(self, n_done: int, n_total: int, item: Any = None) -> None:
        check_interrupt()
        if not self.enabled or n_total == 0:
            return
        text = f"{self.label} [{n_done}/{n_total}]" + (f" {item}" if item else "")
        text = text[:119]
        if self.mode == "lines":
            now = self._clock()
            if now - self._last >= self.interval_s:
                self._last = now
                sys.stderr.write(f"{text} ({now - self._t0:.0f} s)\n")
                sys.stderr.flush()
            return
        pad = max(0, self._width - len(text))
        sys.stderr.write("\r" + text + " " * pad)
        sys.stderr.flush()
        self._width = len(text)

    def close(self) -> None:
        if self._width:
            sys.stderr.write("\r" + " " * self._width + "\r")
            sys.stderr.flush()
            self._width = 0

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
