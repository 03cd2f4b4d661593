"""How the ``rubexp`` program ends once its command has returned.

The program skips the interpreter's teardown (``rubexp.cli._common._end_finished``): after
the command, its exit functions run, its output is flushed and the process ends with the
command's exit code. These check that nothing a normal exit does is lost: the exit code
(0, 2 for a usage error), every exit function (registered before and after the command
started), all of the output in a block-buffered pipe read slowly, and a thread that is not a
daemon, which Python's own exit waits for (the program leaves that case to Python, whose
teardown then runs).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

PROGRAM = textwrap.dedent("""
    import atexit, os, sys, threading, time
    class Marker:  # says when the interpreter's teardown frees it
        def __del__(self, write=os.write):
            write(1, b"teardown\\n")
    marker = Marker()
    atexit.register(lambda: print("exit function before", flush=True))
    if "--thread" in sys.argv:
        sys.argv.remove("--thread")
        def late():
            time.sleep(0.3)
            print("thread done")
        threading.Thread(target=late).start()
    from rubexp.cli import main
    atexit.register(lambda: print("exit function after"))
    sys.argv = ["rubexp", *sys.argv[1:]]
    main()
""")


def _program(*args: str, slow_reader: bool = False) -> tuple[int, str, str]:
    # block-buffered stdout (PYTHONUNBUFFERED, any value, makes it unbuffered)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.Popen([sys.executable, "-c", PROGRAM, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)
    if slow_reader:
        time.sleep(0.5)  # the program has finished writing into a pipe nobody read yet
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out.decode(), err.decode()


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX pipes")
def test_a_finished_command_keeps_its_output_exit_functions_and_code() -> None:
    code, out, err = _program("settings", slow_reader=True)
    assert code == 0, err
    # the whole table (as `rubexp settings` prints it), then both exit functions, the
    # later one first, and no teardown
    assert out.startswith("setting ")
    assert "window_s" in out and out.count("\n") > 20
    assert out.endswith("exit function after\nexit function before\n")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX pipes")
def test_a_usage_error_keeps_its_exit_code() -> None:
    code, out, err = _program("process", "--no-such-option")
    assert code == 2
    assert "no-such-option" in err
    assert out.endswith("exit function after\nexit function before\n")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX pipes")
def test_a_thread_still_running_is_waited_for() -> None:
    code, out, err = _program("settings", "--thread")
    assert code == 0, err
    assert "thread done" in out
    assert "exit function before\n" in out
    assert out.endswith("teardown\n")  # Python's own exit


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX pipes")
def test_a_profiled_program_ends_as_python_does(tmp_path: Path) -> None:
    script = tmp_path / "prog.py"
    script.write_text(PROGRAM)
    stats = tmp_path / "prof.out"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(stats), str(script),
                           "settings"], capture_output=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert stats.is_file()  # the profiler wrote its statistics after the program
