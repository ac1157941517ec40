"""The command line in a process of its own, without paying the interpreter's start each time.

`python -m machine_sim.cli ...` spends about 1.7 s of CPU starting Python and importing numpy,
MuJoCo, numba and the package before it reads its first argument; a corpus of 40 bad inputs
paid that 40 times. `CliProcesses` starts one interpreter that imports those modules once and
then, for each command, forks a child that runs ``machine_sim.cli`` as ``__main__`` exactly as
``python -m`` does (``runpy``, ``sys.argv``, ``sys.path[0]`` = the working directory, stdin
from /dev/null, stdout and stderr to files), and ends the way the interpreter ends (an uncaught
exception printed by ``sys.excepthook`` and exit 1, ``SystemExit``'s code, the atexit
handlers, the streams flushed). Each command runs in a fresh child of the warmed interpreter,
so no state passes from one command to the next. The timeout is the command's own: from the
fork to its exit. `test_bad_input` holds one case to a plain ``python -m`` subprocess to show
the two give the same exit code, stdout and stderr.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

_SERVER = r"""
import atexit, json, os, runpy, signal, sys, time

# What `machine_sim.cli` imports for its commands (not machine_sim.cli itself: runpy would
# then warn that the module is already imported, which `python -m` never does).
import machine_sim.commands, machine_sim.sweep, machine_sim.programs.standard  # noqa: F401


def exit_code(exc):
    code = exc.code
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return 1


def child(req):
    code = 1
    try:
        for fd, path, flags in (
            (0, os.devnull, os.O_RDONLY),
            (1, req["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
            (2, req["stderr"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
        ):
            os.dup2(os.open(path, flags, 0o644), fd)
        os.chdir(req["cwd"])
        sys.path[0] = req["cwd"]
        sys.argv = ["-m", *req["args"]]
        try:
            runpy.run_module(req["module"], run_name="__main__", alter_sys=True)
            code = 0
        except SystemExit as exc:
            code = exit_code(exc)
        except BaseException:
            sys.excepthook(*sys.exc_info())
            code = 1
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


print(json.dumps({"ready": True}), flush=True)
for line in sys.stdin:
    req = json.loads(line)
    pid = os.fork()
    if pid == 0:
        child(req)
    deadline = time.monotonic() + req["timeout"]
    timed_out = False
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
            timed_out = True
            break
        time.sleep(0.005)
    print(json.dumps({"returncode": os.waitstatus_to_exitcode(status), "timed_out": timed_out}),
          flush=True)
"""


class CliProcesses:
    """One warmed interpreter that runs each command in a forked child (see the module's
    docstring); `run` answers as ``subprocess.run(capture_output=True, text=True)`` does."""

    def __init__(self) -> None:
        self._tmp = tempfile.TemporaryDirectory(prefix="cli_process_")
        self._server = subprocess.Popen(
            [sys.executable, "-c", _SERVER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            cwd=self._tmp.name,
        )
        self._count = 0
        self._answer()  # the imports done: the first command's timeout is its own

    def _answer(self) -> dict:
        assert self._server.stdout is not None
        line = self._server.stdout.readline()
        if not line:
            raise RuntimeError(f"the command-line server exited ({self._server.wait()})")
        return json.loads(line)

    def run(
        self,
        args: list[str] | tuple[str, ...],
        cwd: Path,
        timeout: float,
        module: str = "machine_sim.cli",
    ) -> subprocess.CompletedProcess[str]:
        """``python -m module *args`` in ``cwd``, killed after ``timeout`` s (then
        `subprocess.TimeoutExpired`, as `subprocess.run` raises)."""
        self._count += 1
        out = Path(self._tmp.name) / f"{self._count}.out"
        err = Path(self._tmp.name) / f"{self._count}.err"
        request = {
            "module": module,
            "args": list(args),
            "cwd": str(cwd),
            "timeout": timeout,
            "stdout": str(out),
            "stderr": str(err),
        }
        assert self._server.stdin is not None
        self._server.stdin.write(json.dumps(request) + "\n")
        self._server.stdin.flush()
        answer = self._answer()
        stdout = out.read_text() if out.exists() else ""
        stderr = err.read_text() if err.exists() else ""
        cmd = [sys.executable, "-m", module, *args]
        if answer["timed_out"]:
            raise subprocess.TimeoutExpired(cmd, timeout, output=stdout, stderr=stderr)
        return subprocess.CompletedProcess(cmd, answer["returncode"], stdout, stderr)

    def close(self) -> None:
        if self._server.stdin is not None:
            self._server.stdin.close()
        self._server.wait(timeout=30)
        if self._server.stdout is not None:
            self._server.stdout.close()
        self._tmp.cleanup()
