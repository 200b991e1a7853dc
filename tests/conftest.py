"""Shared fixtures: every bundled scenario flown once through the CLI, recordings read back."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

# CI runs the property tests on a fixed sequence of examples, so a submission's result does
# not depend on luck; local runs keep exploring new examples (and the database replays
# any failure they found).
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = [
    "level-to-climb",
    "yaw-ramp",
    "coordinated-turn",
    "pull-up",
    "takeoff",
    "touchdown",
    "turbulence-cruise",
]


def run_cli(
    *args: str, cwd: Path | None = None, timeout: float = 600.0, env_extra: dict | None = None
):
    """Run ``python -m washout_sim ARGS`` in a subprocess (a real CLI run)."""
    env = dict(os.environ, **(env_extra or {}))
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "washout_sim", *args],
        cwd=cwd or ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        stdin=subprocess.DEVNULL,
    )


class UdpChild:
    """A ``washout-sim`` command in a child process that listens on ``self.port`` of
    127.0.0.1 (``live``, ``listen``): datagrams sent to it, then its end collected."""

    proc: subprocess.Popen
    port: int
    sock: socket.socket

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, ("127.0.0.1", self.port))

    def finish(self, timeout: float = 120.0) -> tuple[int, str, str]:
        """Close our socket, wait for the command; ``(returncode, stdout, stderr)``."""
        if hasattr(self, "sock"):
            self.sock.close()
        try:
            out, err = self.proc.communicate(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode, out, err


def heard_until_quiet(sock: socket.socket, quiet_s: float = 0.5) -> list[bytes]:
    """Every datagram waiting on ``sock`` and arriving until ``quiet_s`` passes without one
    (what a rig heard, read after the run)."""
    sock.settimeout(quiet_s)
    heard = []
    while True:
        try:
            heard.append(sock.recv(65535))
        except TimeoutError:
            return heard


@pytest.fixture(scope="session")
def flown(tmp_path_factory) -> dict[str, Path]:
    """Every bundled scenario flown once with the default options; name -> MCAP path.

    The default scenario also writes its Rerun .rrd (the quick-start path); the others fly
    with ``--rerun off`` to keep the suite fast.
    """
    d = tmp_path_factory.mktemp("flown")
    out = {}
    for name in SCENARIOS:
        extra = [] if name == "level-to-climb" else ["--rerun", "off"]
        res = run_cli("fly", name, "-o", str(d / f"{name}.mcap"), "-q", *extra, cwd=d)
        assert res.returncode == 0, (name, res.stdout, res.stderr)
        out[name] = d / f"{name}.mcap"
    return out
