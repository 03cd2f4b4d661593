"""A signal outside a command's work ends the process even when its output cannot be written.

Outside a command's work (parsing, after it, the teardown) SIGTERM ends the process at once,
after flushing what was printed (``rubexp.cli._common._exit_quietly``). A reader that stopped
reading (a test that waits for the process, a pager closed) leaves the pipes full, and that
flush waited forever: the process never ended. The flush now has 2 s.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

CHILD = textwrap.dedent("""
    import fcntl, os, signal, sys
    from rubexp.cli._common import _exit_quietly
    signal.signal(signal.SIGTERM, _exit_quietly)
    # fill the stdout pipe to the brim, then leave unflushed text in sys.stdout's buffer
    fl = fcntl.fcntl(1, fcntl.F_GETFL)
    fcntl.fcntl(1, fcntl.F_SETFL, fl | os.O_NONBLOCK)
    try:
        while True:
            os.write(1, b"x" * 4096)
    except BlockingIOError:
        pass
    fcntl.fcntl(1, fcntl.F_SETFL, fl)
    sys.stdout.write("pending")
    os.write(READY_FD, b"ready")  # tell the test, then block writing to a full stderr
    while True:
        os.write(2, b"y" * 65536)
""")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and pipes")
def test_sigterm_ends_a_process_whose_pipes_are_full() -> None:
    r, w = os.pipe()
    # block-buffered stdout (any value of PYTHONUNBUFFERED, "0" too, makes it unbuffered)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.Popen([sys.executable, "-c", CHILD.replace("READY_FD", str(w))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, pass_fds=(w,),
                            env=env)
    os.close(w)
    try:
        assert os.read(r, 5) == b"ready"
        time.sleep(0.5)  # the child is blocked on its full stderr now
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=20)  # a hang guard, not a timing: it waited forever before
        assert rc == 128 + signal.SIGTERM
    finally:
        os.close(r)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        assert proc.stdout is not None and proc.stderr is not None
        proc.stdout.close()
        proc.stderr.close()


def test_a_signal_lost_in_a_weakref_callback_still_interrupts_quietly(
        capsys: pytest.CaptureFixture[str]) -> None:
    """SIGTERM landing in a weakref callback (seen once in tests/faults/test_kills.py: the
    command printed "Exception ignored in ... Traceback ... Terminated: 15" and ended with
    exit code 0, its work done as if no signal had come): nothing is printed, and the
    command is interrupted when its work returns."""
    import weakref

    from rubexp.cli._common import Terminated, _on_signal, terminate_as_interrupt

    class Thing:
        pass

    with pytest.raises(Terminated) as caught:
        with terminate_as_interrupt():
            thing = Thing()
            weakref.finalize(thing, lambda: _on_signal(signal.SIGTERM, None))
            del thing  # the callback raises Terminated where Python can only print it
            done = True
    assert done and caught.value.signum == signal.SIGTERM
    assert capsys.readouterr().err == ""
    assert signal.getsignal(signal.SIGTERM) is not _on_signal  # handlers put back


HANGING_TEARDOWN = textwrap.dedent("""
    import threading, time, click
    from rubexp.cli._common import RubexpGroup

    @click.group(cls=RubexpGroup)
    def group():
        pass

    @group.command()
    def work():
        # a thread the interpreter's teardown waits for, and that never ends
        threading.Thread(target=time.sleep, args=(3600,)).start()
        raise KeyboardInterrupt  # as Ctrl-C, unwound by the command

    group(["work"])
""")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX exit codes")
def test_an_interrupted_command_ends_even_when_the_teardown_hangs() -> None:
    """Once an interrupted command has unwound and said so, the interpreter's teardown has
    5 s (``_TEARDOWN_LIMIT_S``): a SIGTERM'ed ``rubexp process`` once stayed alive for good
    there (tests/faults/test_kills.py), its results already safe."""
    proc = subprocess.run([sys.executable, "-c", HANGING_TEARDOWN], capture_output=True,
                          text=True, timeout=60)  # a hang guard: it waited an hour before
    assert proc.returncode == 128 + signal.SIGINT
    assert "interrupted (SIGINT)" in proc.stderr and "Traceback" not in proc.stderr
    assert "the teardown took over 5 s after the interruption" in proc.stderr


def test_an_interrupted_command_in_a_test_runner_leaves_the_process_alone() -> None:
    """Only the program's own process is ended after its teardown's limit: a command
    interrupted under click's CliRunner (which goes on after it) arms no such timer."""
    import threading

    import click
    from click.testing import CliRunner

    from rubexp.cli import _common

    @click.group(cls=_common.RubexpGroup)
    def group() -> None:
        pass

    @group.command()
    def work() -> None:
        raise KeyboardInterrupt

    res = CliRunner().invoke(group, ["work"])
    assert res.exit_code == 128 + signal.SIGINT and "interrupted (SIGINT)" in res.output
    assert not any(getattr(t, "function", None) is _common._end_teardown
                   for t in threading.enumerate())
