"""A local Rerun web viewer + gRPC server, run as a ``rerun`` CLI subprocess.

The SDK's in-process web server binds every interface; the CLI honours ``--bind``, so both the
gRPC proxy and the web viewer listen on 127.0.0.1 only.

The server never outlives the process that started it, whatever signal ends that process
(SIGKILL included): on Linux it is started through a small trampoline that asks the kernel to
send it SIGTERM when its parent dies (``PR_SET_PDEATHSIG``, kept across ``exec``), then
execs the ``rerun`` CLI. The kernel counts the thread that started it as the parent, so start
servers from a thread that lives as long as the process (the main thread).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

from ..infra.closing import ClosesOnExit

__all__ = ["RerunWebServer", "rerun_executable", "has_display"]

HOST = "127.0.0.1"


def has_display() -> bool:
    """True if a native window can be opened (``$DISPLAY`` or ``$WAYLAND_DISPLAY`` set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rerun_executable() -> str:
    """Path of the ``rerun`` CLI of the installed rerun-sdk.

    Honours ``$RERUN_CLI_PATH`` like ``python -m rerun_cli``; then the binary shipped in the
    ``rerun_cli`` package; then ``rerun`` next to the interpreter or on ``$PATH``.
    """
    if os.environ.get("RERUN_CLI_PATH"):
        return os.environ["RERUN_CLI_PATH"]
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin:
        exe = Path(spec.origin).with_name("rerun")
        if exe.is_file():
            return str(exe)
    for cand in (Path(sys.executable).with_name("rerun"), shutil.which("rerun")):
        if cand and Path(cand).is_file():
            return str(cand)
    raise RuntimeError("rerun CLI not found: is rerun-sdk installed in this environment?")


#: Run as ``python -c TRAMPOLINE PARENT_PID EXE ARGS...``: die with the parent, then exec.
_TRAMPOLINE = (
    "import ctypes, os, signal, sys\n"
    "ctypes.CDLL(None).prctl(1, signal.SIGTERM)\n"  # 1 = PR_SET_PDEATHSIG
    "if os.getppid() != int(sys.argv[1]):\n"  # the parent died before prctl took effect
    "    sys.exit(1)\n"
    "os.execv(sys.argv[2], sys.argv[2:])\n"
)


def _tied_to_this_process(cmd: list[str]) -> list[str]:
    """``cmd`` wrapped so that it gets SIGTERM when this process ends (Linux only)."""
    if not sys.platform.startswith("linux"):
        return cmd
    return [sys.executable, "-I", "-S", "-c", _TRAMPOLINE, str(os.getpid()), *cmd]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def _port_open(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((HOST, port)) == 0


class RerunWebServer(ClosesOnExit):
    """``rerun --serve-web`` on 127.0.0.1: gRPC proxy for the SDK plus the web viewer.

    Parameters
    ----------
    files : sequence of path-like, optional
        Recordings (.rrd) the server loads and serves; none for a live proxy the SDK logs to.
    startup_timeout_s : float, optional

    Attributes
    ----------
    grpc_url : str
        ``rerun+http://127.0.0.1:<port>/proxy``: what ``RecordingStream.connect_grpc`` takes.
    url : str
        Web viewer address (open it in a browser).

    Raises
    ------
    RuntimeError
        If the server does not come up.
    """

    def __init__(self, files: Sequence[str | os.PathLike] = (), *, startup_timeout_s: float = 30.0):
        self.grpc_port = _free_port()
        self.web_port = _free_port()
        while self.web_port == self.grpc_port:
            self.web_port = _free_port()
        self.grpc_url = f"rerun+http://{HOST}:{self.grpc_port}/proxy"
        self.url = f"http://{HOST}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"
        cmd = [
            rerun_executable(),
            "--serve-web",
            "--bind",
            HOST,
            "--port",
            str(self.grpc_port),
            "--web-viewer-port",
            str(self.web_port),
            *[str(Path(f)) for f in files],
        ]
        # A file, not a pipe: a chatty server must never block on a full pipe.
        self._log = tempfile.TemporaryFile()
        env = dict(os.environ, RERUN_APP_ONLY="true")
        self._proc: subprocess.Popen | None = subprocess.Popen(
            _tied_to_this_process(cmd),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
        )
        deadline = time.monotonic() + startup_timeout_s
        while not (_port_open(self.grpc_port) and _port_open(self.web_port)):
            if self._proc.poll() is not None:
                log = self.log()
                self._proc = None
                self._log.close()
                raise RuntimeError(f"rerun server exited at startup:\n{log}")
            if time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"rerun server not up after {startup_timeout_s} s")
            time.sleep(0.05)

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def log(self) -> str:
        """What the server printed so far."""
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def wait(self, timeout_s: float | None = None) -> None:
        """Block until the server exits, ``timeout_s`` passes, or Ctrl-C (swallowed)."""
        if self._proc is None:
            return
        try:
            self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pass
        except KeyboardInterrupt:
            pass

    def close(self) -> None:
        """Stop the server (terminate, then kill after 5 s). Idempotent."""
        proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self._log.close()
