"""``washout-sim listen`` through the CLI: it keeps what it heard, whichever way it ends.

Ctrl-C, SIGTERM and SIGHUP end it as ``--count`` does, with every packet received under the
final name; a listen that heard nothing leaves an existing file as it was; a full disk
(``RLIMIT_FSIZE``, no root needed) is one line, exit 1, and nothing cut under the final
name; malformed packets are one line and a count, not a line each; bad options are exit 2.
Every child process is bounded by a timeout and killed if it outlives it.
"""

from __future__ import annotations

import csv
import os
import re
import resource
import signal
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, UdpChild, run_cli
from washout_sim.infra.output_path import partial_path_for

OLD = "an earlier recording that must survive\n"
HEADER = "arrival_s,seq,t,flags,l1,l2,l3,l4,l5,l6,x,y,z,roll,pitch,yaw"


def packet(seq: int) -> bytes:
    """A command packet as the README lays it out (``<4sHHId6d6d``), built here by hand."""
    lengths = [1.0 + seq * 1e-3 + i * 1e-4 for i in range(6)]
    pose = [0.01 * seq, 0.0, -0.9, 0.0, 0.001 * seq, 0.0]
    return struct.pack("<4sHHId6d6d", b"WSIM", 1, seq % 2, seq, seq / 120.0, *lengths, *pose)


class Listen(UdpChild):
    """``washout-sim listen`` on a free port of 127.0.0.1, in a child process."""

    def __init__(self, *extra: str, preexec_fn=None) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "washout_sim", "listen", "udp://127.0.0.1:0", *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
            text=True, env=env, cwd=ROOT, preexec_fn=preexec_fn,
        )  # fmt: skip
        line = self.proc.stderr.readline()
        m = re.search(r":(\d+)$", line.strip())
        assert m, line + self.finish(10)[2]
        self.port = int(m.group(1))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def heard(self, n: int) -> list[str]:
        """Wait until ``n`` packets were printed; returns the lines."""
        return [self.proc.stdout.readline() for _ in range(n)]

    def finish(self, timeout: float = 60.0) -> tuple[int, str, str]:
        return super().finish(timeout)


def rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        r = csv.DictReader(f)
        assert ",".join(r.fieldnames) == HEADER
        return list(r)


STOPS = [
    (signal.SIGINT, "stopped by the user"),
    (signal.SIGTERM, "stopped by SIGTERM"),
    (signal.SIGHUP, "stopped by SIGHUP"),
]


@pytest.mark.parametrize(("sig", "why"), STOPS, ids=["INT", "TERM", "HUP"])
def test_a_stop_keeps_every_packet_received_under_the_final_name(tmp_path, sig, why):
    out = tmp_path / "heard.csv"
    out.write_text(OLD)
    lis = Listen("-o", str(out))
    try:
        for k in range(25):
            lis.send(packet(k))
        lines = lis.heard(25)
        lis.proc.send_signal(sig)
    finally:
        code, _, err = lis.finish()
    assert code == 0, err
    assert all(line.startswith(f"seq {k} ") for k, line in enumerate(lines)), lines
    assert f"25 packets received ({why}" in err and "Traceback" not in err
    got = rows(out)
    assert [int(r["seq"]) for r in got] == list(range(25))
    for k, r in enumerate(got):
        want = struct.unpack("<4sHHId6d6d", packet(k))
        assert float(r["t"]) == want[4] and int(r["flags"]) == want[2]
        assert [float(r[f"l{i}"]) for i in range(1, 7)] == list(want[5:11])
        assert [float(r[a]) for a in ("x", "y", "z", "roll", "pitch", "yaw")] == list(want[11:])
    assert not partial_path_for(out).exists()


@pytest.mark.parametrize(("sig", "why"), STOPS, ids=["INT", "TERM", "HUP"])
def test_a_stop_before_any_packet_leaves_an_existing_file_as_it_was(tmp_path, sig, why):
    out = tmp_path / "heard.csv"
    out.write_text(OLD)
    lis = Listen("-o", str(out))
    try:
        lis.proc.send_signal(sig)
    finally:
        code, stdout, err = lis.finish()
    assert code == 0, err
    assert f"0 packets received ({why}" in err
    assert f"nothing received: {out} not written (the existing file is left as it was)" in err
    assert out.read_text() == OLD  # not replaced by a header alone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["heard.csv"]  # no partial left
    new = tmp_path / "new.csv"
    lis = Listen("-o", str(new), "--idle-timeout", "0.5")
    try:
        lis.proc.send_signal(sig)
    finally:
        code, stdout, err = lis.finish()
    assert code == 0 and not new.exists() and f"nothing received: {new} not written" in err


def test_count_and_idle_timeout_end_it_with_the_file_complete(tmp_path):
    out = tmp_path / "heard.csv"
    lis = Listen("-o", str(out), "--count", "7", "-q")
    try:
        for k in range(10):
            lis.send(packet(k))
    finally:
        code, stdout, err = lis.finish()
    assert code == 0, err
    assert stdout == "" and "7 packets received (--count 7 reached)" in err
    assert [int(r["seq"]) for r in rows(out)] == list(range(7))
    lis = Listen("-o", str(out), "--idle-timeout", "0.3", "-q")
    try:
        for k in range(3):
            lis.send(packet(k))
    finally:
        code, stdout, err = lis.finish()
    assert code == 0 and "3 packets received (nothing more for --idle-timeout 0.3 s)" in err
    assert [int(r["seq"]) for r in rows(out)] == [0, 1, 2]


def test_malformed_packets_are_one_line_and_a_count(tmp_path):
    out = tmp_path / "heard.csv"
    lis = Listen("-o", str(out), "--count", "5", "-q")
    try:
        for k in range(5):
            for j in range(10):
                lis.send(b"garbage %d" % j if j % 2 else packet(k)[:-1])
            lis.send(packet(k))
    finally:
        code, _, err = lis.finish()
    assert code == 0, err
    bad = [ln for ln in err.splitlines() if "malformed packet" in ln]
    assert len(bad) == 2, err  # the first, at once; the count at the end
    assert bad[0].startswith("malformed packet (") and "further ones are only counted" in bad[0]
    assert bad[1].startswith("50 malformed packets dropped (the first: ")
    assert [int(r["seq"]) for r in rows(out)] == list(range(5))


def test_the_reader_of_stdout_leaving_ends_it_with_the_file_kept(tmp_path):
    out = tmp_path / "heard.csv"
    lis = Listen("-o", str(out))
    try:
        lis.send(packet(0))
        assert lis.heard(1)[0].startswith("seq 0 ")
        lis.proc.stdout.close()  # `listen | head -1`: the reader is gone
        for k in range(1, 6):
            lis.send(packet(k))
        lis.proc.stdout = None
        _, err = lis.proc.communicate(timeout=60)
    finally:
        lis.sock.close()
        if lis.proc.poll() is None:
            lis.proc.kill()
            lis.proc.wait()
    assert lis.proc.returncode == 0, err
    assert "(stdout closed)" in err and "Traceback" not in err and "Exception" not in err
    seqs = [int(r["seq"]) for r in rows(out)]
    assert seqs[:2] == [0, 1] and seqs == list(range(len(seqs)))  # the one it stopped on too


def _small_files(limit: int):
    """In the child: files at most ``limit`` bytes (``ulimit -f``); SIGXFSZ ignored, so a
    write beyond it fails with EFBIG instead of killing the process."""

    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    return apply


def test_a_full_disk_is_one_line_exit_1_and_nothing_cut_under_the_final_name(tmp_path):
    out = tmp_path / "heard.csv"
    out.write_text(OLD)
    lis = Listen("-o", str(out), "-q", preexec_fn=_small_files(4096))
    try:
        for k in range(200):
            lis.send(packet(k))
            if k % 10 == 3:
                lis.send(b"not a packet")
    finally:
        code, _, err = lis.finish()
    assert code == 1, err
    ours = [ln for ln in err.splitlines() if ln.startswith("washout-sim:")]
    part = partial_path_for(out)
    assert len(ours) == 1 and ours[0].startswith(f"washout-sim: error: {out}: disk full"), err
    assert str(part) in ours[0] and "Traceback" not in err
    assert len([ln for ln in err.splitlines() if "malformed packet" in ln]) <= 2, err
    assert out.read_text() == OLD  # untouched
    # the partial file is kept: the rows that fitted, the last one perhaps cut
    text = part.read_text()
    assert 0 < len(text) <= 4096
    lines = text.split("\n")
    assert lines[0] == HEADER
    seqs = [int(ln.split(",")[1]) for ln in lines[1:-1]]
    assert seqs and seqs[0] == 0 and seqs == sorted(set(seqs))  # whole rows, in order


@pytest.mark.parametrize(
    ("args", "key"),
    [
        (["--count", "0"], "--count"),
        (["--count", "-1"], "--count"),
        (["--count", "two"], "--count"),
        (["--idle-timeout", "-5"], "--idle-timeout"),
        (["--idle-timeout", "nan"], "--idle-timeout"),
        (["--idle-timeout", "inf"], "--idle-timeout"),
        (["--idle-timeout", "0"], "--idle-timeout"),
    ],
)
def test_bad_count_and_idle_timeout_are_one_line_and_exit_2(tmp_path, args, key):
    out = tmp_path / "heard.csv"
    out.write_text(OLD)
    res = run_cli("listen", "udp://127.0.0.1:0", "-o", str(out), *args, timeout=60)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in res.stderr, res.stderr
    assert "listening" not in res.stderr  # refused before binding anything
    assert out.read_text() == OLD and sorted(p.name for p in tmp_path.iterdir()) == ["heard.csv"]
