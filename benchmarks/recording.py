"""Logging cost per loop step: MCAP (everything ``fly`` writes) and Rerun (``save`` mode).

Both step a fresh motion loop over the recorded cues, untimed, and time only the
recording calls of each step with ``time.perf_counter_ns``:

* MCAP: :meth:`RunRecorder.write_block` with Rerun off, over blocks of ``BLOCK_S`` as
  ``fly`` writes them -- the five signal topics, the Foxglove pose, transform and scene
  topics, and events;
* Rerun: :meth:`RerunLogger.log_step` with the arguments :class:`RunRecorder` passes,
  into a temporary ``.rrd``.

The per-step figure is the sum of the step calls / steps, so the batched work (MCAP chunk
compression and writes, Rerun's ``send_columns`` every 120 steps) is amortised over the
steps; opening the files is a per-run cost and left out. Finishing the MCAP file (the
summary, ``fsync``, the rename: 15-50 ms once per run on the VM, whatever the length) is
reported on its own, ``mcap_close_ms``: over a 60 s flight it would add 2-7 us to each
step, over an hour nothing; Rerun's ``close`` (it waits for its encoding threads) stays
in its per-step figure.
Rerun encodes and writes in background threads: with two cores they compete with the
loop, and ``close`` waits for them.

The MCAP file layer is our own framing (:mod:`washout_sim.record._chunk`,
:mod:`washout_sim.record._mcap_file`) because the ``mcap`` package's ``Writer`` costs more:
:func:`bench_mcap_library` writes the same messages through both file layers and
:func:`library_cost_share` turns the difference into the share of ``fly`` and of a recorded
``replay`` the library would add.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from benchmarks.fixtures import SCENARIO, Cues, new_loop
from benchmarks.timing import Sizes, interleaved, median_of
from washout_sim.flight.runner import CUE_FIELDS
from washout_sim.platform.stage import OUTPUT
from washout_sim.record import RerunLogger
from washout_sim.record._chunk import OpenChunk
from washout_sim.record._mcap_file import McapFile
from washout_sim.record.contract import F_A, W_A
from washout_sim.record.run_recorder import RunRecorder
from washout_sim.run.loop import run_metadata
from washout_sim.run.runs import BLOCK_S

__all__ = ["bench_mcap", "bench_mcap_library", "bench_rerun", "library_cost_share"]


def _mcap_once(cues: Cues, n: int, wd: Path, tag: str, keep: bool = False) -> tuple[float, float]:
    """Seconds of the recording calls of ``n`` steps, and of ``close``."""
    loop = new_loop(cues.dt)
    meta = run_metadata(
        scenario=SCENARIO,
        scenario_file="",
        aircraft="737",
        rate_hz=1.0 / cues.dt,
        cueing=loop.cueing_params,
        geometry=loop.geometry,
        source="fly",
    )
    out = wd / f"mcap-{tag}.mcap"
    rec = RunRecorder(
        out,
        metadata=meta,
        attachments=[],
        geometry=loop.geometry,
        cueing=loop.cueing,
        platform_layout=OUTPUT,
        tilt_rate_limit_rad_s=loop.cueing_params.tilt_rate_limit_rad_s,
        rerun_mode="off",
        rrd_path=None,
        aircraft_fields=CUE_FIELDS,
        recording_name=SCENARIO,
    )
    rows = cues.rows[:n]
    t_all = np.round(np.arange(n) * cues.dt * 1e9).astype(np.int64)
    size = max(1, round(BLOCK_S / cues.dt))
    clock = time.perf_counter_ns
    total = 0
    for k0 in range(0, n, size):
        blk_rows = rows[k0 : k0 + size]
        blk = loop.run_block(blk_rows[:, F_A], blk_rows[:, W_A])
        t0 = clock()
        rec.write_block(t_all[k0 : k0 + size], blk_rows, blk)
        total += clock() - t0
    t0 = clock()
    rec.close()
    closing = clock() - t0
    if not keep:
        out.unlink()
    return total / 1e9, closing / 1e9


def _chunks_of(path: Path) -> tuple[list, list[list[tuple]]]:
    """A recording's schemas and channels, and its messages chunk by chunk, in file order."""
    defs, chunks = [], []
    with open(path, "rb") as f:
        for r in StreamReader(f, emit_chunks=True).records:
            if isinstance(r, Chunk):
                msgs = []
                for m in breakup_chunk(r):
                    if isinstance(m, Message):
                        msgs.append((m.channel_id, m.log_time, m.data, m.publish_time, m.sequence))
                    else:
                        defs.append(m)  # its schemas and channels ride in the chunks
                chunks.append(msgs)
    return defs, chunks


def _register(w, defs: list) -> None:
    # ids come out as in the recording: both writers number them 1, 2, ... in this order
    for d in defs:
        if isinstance(d, Schema):
            w.register_schema(name=d.name, encoding=d.encoding, data=d.data)
        elif isinstance(d, Channel):
            w.register_channel(
                topic=d.topic,
                message_encoding=d.message_encoding,
                schema_id=d.schema_id,
                metadata=dict(d.metadata),
            )


def _library_layer_once(defs: list, chunks: list[list[tuple]], wd: Path) -> float:
    """The messages through ``mcap.writer.Writer``, a chunk closed where ours closed one."""
    out = wd / "library.mcap"
    clock = time.perf_counter_ns
    with open(out, "wb") as f:
        w = Writer(f, chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="", library="bench")
        _register(w, defs)
        add = w.add_message
        t0 = clock()
        for msgs in chunks:
            for m in msgs:
                add(*m)
            w.flush()
        w.finish()
        total = clock() - t0
    out.unlink()
    return total / 1e9


def _own_layer_once(defs: list, bodies: list[tuple], wd: Path) -> float:
    """The same chunks, framed (untimed), through our file layer."""
    out = wd / "own.mcap"
    clock = time.perf_counter_ns
    with open(out, "wb") as f:
        w = McapFile(f, compression="zstd")
        w.start(profile="", library="bench")
        _register(w, defs)
        t0 = clock()
        for body in bodies:
            w.write_chunk(*body)
            w.flush()
        w.finish()
        total = clock() - t0
    out.unlink()
    return total / 1e9


def bench_mcap_library(cues: Cues, sizes: Sizes, ours_us_per_step: float) -> dict[str, float]:
    """The MCAP file layer through ``mcap.writer.Writer`` against ours, per loop step.

    Both get the messages of one recording (written by :class:`RunRecorder`, read back
    untimed), chunk by chunk: ``Writer.add_message`` per message (the library path starts
    from the encoded payloads), our ``McapFile.write_chunk`` per chunk (its records framed
    untimed). Encoding is the same on both paths, so the library path would cost
    ``ours_us_per_step`` plus the difference of the two layers.

    Returns
    -------
    dict
        ``mcap_library_layer_us_per_step``, ``mcap_own_layer_us_per_step`` (medians, us),
        ``mcap_library_us_per_step`` (``ours_us_per_step`` + their difference) and
        ``mcap_library_vs_framing`` (that / ``ours_us_per_step``).
    """
    with tempfile.TemporaryDirectory(prefix="bench-record-") as d:
        wd = Path(d)
        _mcap_once(cues, cues.n, wd, "source", keep=True)
        defs, chunks = _chunks_of(wd / "mcap-source.mcap")
        bodies = []
        for msgs in chunks:
            chunk = OpenChunk()
            for cid, t, data, _, _ in msgs:
                chunk.add_message(cid, t, bytes(data))
            bodies.append(chunk.take())
        med = interleaved(
            {
                "library": lambda: _library_layer_once(defs, chunks, wd),
                "own": lambda: _own_layer_once(defs, bodies, wd),
            },
            repeats=sizes.repeats,
            warmup=1,
        )
    lib, own = (med[k] / cues.n * 1e6 for k in ("library", "own"))
    total = ours_us_per_step + lib - own
    return {
        "mcap_library_layer_us_per_step": lib,
        "mcap_own_layer_us_per_step": own,
        "mcap_library_us_per_step": total,
        "mcap_library_vs_framing": total / ours_us_per_step,
    }


def library_cost_share(figures: dict[str, float]) -> dict[str, float]:
    """What writing through ``mcap.writer.Writer`` would add to ``fly`` and to a recorded
    ``replay``, as a share of their time: (library - ours) per step x steps / run time.

    The criterion of issue 15: the own framing is kept only while this is above 0.10.
    """
    need = ("mcap_us_per_step", "mcap_library_us_per_step", "fly_s", "fly_steps")
    if not all(k in figures for k in need):
        return {}
    extra_s = (figures["mcap_library_us_per_step"] - figures["mcap_us_per_step"]) / 1e6
    out = {"mcap_library_extra_vs_fly": extra_s * figures["fly_steps"] / figures["fly_s"]}
    if "replay_mcap_steps_per_s" in figures:
        out["mcap_library_extra_vs_replay"] = extra_s * figures["replay_mcap_steps_per_s"]
    return out


def _rerun_once(cues: Cues, n: int, wd: Path, tag: str) -> float:
    loop = new_loop(cues.dt)
    g = loop.geometry
    rrd = wd / f"rerun-{tag}.rrd"
    logger = RerunLogger(
        "save",
        rrd_path=rrd,
        recording_name=SCENARIO,
        geometry={
            "base_joints_B": np.asarray(g.base_joints_m, dtype=float),
            "platform_joints_P": np.asarray(g.platform_joints_m, dtype=float),
            "pilot_head_P": np.asarray(g.pilot_head_m, dtype=float),
            "min_length": g.min_length_m,
            "max_length": g.max_length_m,
            "tilt_rate_limit_rad_s": math.radians(loop.cueing_params.tilt.rate_limit_deg_s),
        },
    )
    rows, step, log = cues.rows, loop.step, logger.log_step
    clock = time.perf_counter_ns
    total = 0
    for k in range(n):
        row = rows[k]
        wo, po = step(row[F_A], row[W_A])
        t_ns = round(k * cues.dt * 1e9)
        t0 = clock()
        log(
            t_ns,
            f_aircraft=row[F_A],
            w_aircraft=row[W_A],
            f_cab=po.cab_specific_force,
            w_cab=po.cab_angular_velocity,
            tilt=wo.tilt,
            tilt_rate=wo.tilt_rate,
            lengths=po.length,
            p_BP_B=po.position,
            attitude=po.attitude,
            legs_top_B=po.legs_top_B,
        )
        total += clock() - t0
    t0 = clock()
    logger.close()
    total += clock() - t0
    if not rrd.stat().st_size > 0:
        raise RuntimeError(f"{rrd} is empty")
    rrd.unlink()
    return total / 1e9


def _bench(once, cues: Cues, sizes: Sizes, key: str) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="bench-record-") as d:
        wd = Path(d)
        once(cues, min(cues.n, sizes.warmup_steps), wd, "warm")
        count = [0]

        def timed() -> float:
            count[0] += 1
            return once(cues, cues.n, wd, str(count[0]))

        s, _ = median_of(timed, repeats=sizes.repeats, warmup=0)
    return {key: s / cues.n * 1e6}


def bench_mcap(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """MCAP recording per loop step and the finishing of the file, per run.

    Returns
    -------
    dict
        ``mcap_us_per_step``: the :meth:`RunRecorder.write_block` calls per step (chunk
        compression and writes included), microseconds; ``mcap_close_ms``: ``close`` (the
        last chunk, the summary, ``fsync`` and the rename), once per run, ms;
        ``mcap_run_us_per_step``: both over the flight's steps (what the figure was up to
        issue 30). Medians.
    """
    with tempfile.TemporaryDirectory(prefix="bench-record-") as d:
        wd = Path(d)
        _mcap_once(cues, min(cues.n, sizes.warmup_steps), wd, "warm")
        count = [0]

        def timed() -> tuple[float, float]:
            count[0] += 1
            return _mcap_once(cues, cues.n, wd, str(count[0]))

        med = interleaved({"mcap": timed}, repeats=sizes.repeats, warmup=0)["mcap"]
    steps_s, close_s = med
    return {
        "mcap_us_per_step": steps_s / cues.n * 1e6,
        "mcap_close_ms": close_s * 1e3,
        "mcap_run_us_per_step": (steps_s + close_s) / cues.n * 1e6,
    }


def bench_rerun(cues: Cues, sizes: Sizes) -> dict[str, float]:
    """``rerun_us_per_step``: Rerun ``save`` logging per loop step, microseconds (median)."""
    return _bench(_rerun_once, cues, sizes, "rerun_us_per_step")
