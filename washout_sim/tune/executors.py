"""Where trials run: a local process pool, or the workers of a Dask cluster.

Each worker receives the library (the flown cues, the platform, the start parameters and
the constraints) once -- through the pool's initializer, or scattered to every Dask worker
-- and then only trials' parameter values: one trial per pool task, a contiguous share of
the batch per Dask task (:func:`split_batch`). :meth:`Executor.map` returns the results in
the order of its input, so the driver tells Optuna the same thing whatever ran the trials.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from washout_sim.cueing.classical import WashoutParams
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.run_failed import RunFailed
from washout_sim.tune.library import Library, TrialResult, evaluate

__all__ = [
    "Context",
    "usable_cores",
    "check_workers",
    "CONNECT_TIMEOUT_S",
    "run_trial",
    "run_trials",
    "split_batch",
    "LocalExecutor",
    "LOCAL_CLUSTER_CONFIG",
    "DaskExecutor",
    "executor",
]


@dataclass(frozen=True, eq=False)
class Context:
    """Everything a worker needs besides a trial's values."""

    library: Library
    start: WashoutParams
    constraints: object  # washout_sim.tune.space.Constraints


def usable_cores() -> int:
    """The cores this process may run on (``os.sched_getaffinity``), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def check_workers(workers: int, *, force: bool = False) -> None:
    """Refuse more local worker processes than usable cores, unless ``force``.

    More processes than cores run no trial faster: they share the cores, each holding a
    copy of the library.

    Raises
    ------
    ConfigError
        ``workers`` < 1, or above :func:`usable_cores` without ``force``.
    """
    if workers < 1:
        raise ConfigError(f"must be >= 1, got {workers}", key="--workers")
    cores = usable_cores()
    if workers > cores and not force:
        raise ConfigError(
            f"{workers} is more than the {cores} usable core(s) (os.sched_getaffinity): "
            "the trials would share them and run no faster; --force-workers to start them anyway",
            key="--workers",
        )


def run_trial(ctx: Context, values: dict[str, float]) -> TrialResult:
    """One trial: the start parameters with ``values`` applied, over the library."""
    from washout_sim.tune.space import apply_params

    return evaluate(ctx.library, apply_params(ctx.start, values), ctx.constraints)


def run_trials(ctx: Context, batch: list[dict[str, float]]) -> list[TrialResult]:
    """Several trials, in order: what one Dask task runs (:meth:`DaskExecutor.map`)."""
    return [run_trial(ctx, values) for values in batch]


def split_batch(batch: list, parts: int) -> list[list]:
    """``batch`` in at most ``parts`` contiguous pieces, their sizes differing by at most 1.

    Parameters
    ----------
    batch : list
    parts : int
        Pieces wanted (at least 1; no piece is empty, so fewer when ``batch`` is shorter).

    Returns
    -------
    list of list
        The pieces in order: joined, they are ``batch``.
    """
    if not batch:
        return []
    parts = max(1, min(parts, len(batch)))
    size, extra = divmod(len(batch), parts)
    out, lo = [], 0
    for i in range(parts):
        hi = lo + size + (i < extra)
        out.append(batch[lo:hi])
        lo = hi
    return out


_CTX: Context | None = None  # a pool worker's library, set once by its initializer

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _die_with_parent(parent: int) -> None:
    """End this process when ``parent`` ends, however it ends (SIGKILL included).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` has the kernel kill this process when the
    thread that forked it ends (a fork-context pool forks its workers from the thread that
    first submits to it: the driver's main thread). A parent that ended before the call
    left this process to init already: the check after it catches that.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"prctl(PR_SET_PDEATHSIG): {os.strerror(err)}")
    if os.getppid() != parent:
        os._exit(1)


def _init_worker(ctx: Context, parent: int) -> None:
    global _CTX
    _die_with_parent(parent)  # first: no orphan, even if the rest fails
    _CTX = ctx
    # Ctrl-C reaches the whole process group: the driver alone handles it (it stops the
    # pool), a worker finishes its trial instead of printing a traceback. SIGTERM stays
    # at its default: the pool ends the workers of a broken pool with it
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool_trial(values: dict[str, float]) -> TrialResult:
    assert _CTX is not None, "pool worker without its library"
    return run_trial(_CTX, values)


class LocalExecutor:
    """Trials in this process (``workers == 1``) or in a pool of ``workers`` processes.

    The pool's workers end with this process, whatever ends it (:func:`_die_with_parent`).
    """

    def __init__(self, ctx: Context, workers: int) -> None:
        self.ctx, self.workers = ctx, workers
        self.pool = None
        if workers > 1:
            # fork: the workers start with the compiled kernels loaded; the library goes
            # through the initializer once per worker, not with every trial
            mp = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
            self.pool = ProcessPoolExecutor(
                max_workers=workers,
                mp_context=mp,
                initializer=_init_worker,
                initargs=(ctx, os.getpid()),
            )

    @property
    def label(self) -> str:
        """What runs the trials, for the terminal."""
        return f"{self.workers} local process(es)"

    def map(self, batch: list[dict[str, float]]) -> list[TrialResult]:
        """Run a batch of trials; results in input order."""
        if self.pool is None:
            return [run_trial(self.ctx, v) for v in batch]
        try:
            return list(self.pool.map(_pool_trial, batch))
        except BrokenProcessPool:
            raise RunFailed(
                "a worker process of the pool ended (killed?); the study is kept up to the "
                "last batch told: run the same command again to resume"
            ) from None

    def close(self) -> None:
        """Stop the pool's workers."""
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


#: Dask settings of the ``LocalCluster`` that ``--dask local`` starts, applied while it
#: starts its workers. Dask's nanny starts a worker with ``MALLOC_TRIM_THRESHOLD_=65536``
#: (to hand freed memory back to the OS at once); setting it also freezes glibc's mmap
#: threshold at 128 KiB, so every array of a trial above that is a fresh ``mmap``, zeroed
#: page by page: measured on the benchmark's 60 s flight, about 4,400 page faults and
#: 15-20 ms of system time per trial, for about 65 ms of user time. Without it, glibc's
#: adaptive thresholds still left one of two workers at about 1,900 faults per trial
#: (trials run in a worker thread, on a thread arena). Fixed thresholds of 32 MiB (mmap)
#: and 64 MiB (trim) give both workers a few faults per trial, as in a pool worker; a
#: trial's memory is flat, so a worker keeps at most that much freed memory (a value set
#: in the environment still wins). The statistical profiler (a thread that takes the GIL
#: every 10 ms to sample the worker's stack) is off: nothing here reads it. The cluster's
#: own housekeeping runs less often (event-loop tick 20 ms -> 1 s, system monitor 0.5 ->
#: 5 s, memory monitor 0.1 -> 1 s, work stealing 0.1 -> 1 s): idle, a cluster of two
#: workers took 0.11 of a core (scheduler and nannies 0.06, each worker 0.025), taken
#: from the trials while they run; with these settings 0.02.
LOCAL_CLUSTER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": 32 * 2**20,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 64 * 2**20,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing-interval": "1s",
}


#: Seconds to reach a Dask scheduler (``Client(timeout=)``): an address nothing answers
#: on is an error this soon, before the study directory is made.
CONNECT_TIMEOUT_S = 2.5
#: Seconds to hand the library to every worker (``Client.scatter``): megabytes of cues.
SCATTER_TIMEOUT_S = 30.0


class DaskExecutor:
    """Trials on a Dask distributed cluster: an existing scheduler, or a ``LocalCluster``.

    Parameters
    ----------
    ctx : Context or None
        None: :meth:`send` gives it later (a scheduler is reached before any file is made).
    address : str
        ``"local"`` starts a ``LocalCluster`` of ``workers`` processes (one thread each) on
        the loopback interface; anything else is a scheduler address (``tcp://host:8786``).
    workers : int
        Workers of the local cluster.

    Notes
    -----
    Workers of an existing cluster run as their ``dask worker`` command started them. Its
    nanny sets ``MALLOC_TRIM_THRESHOLD_=65536`` unless the environment has it, which costs
    a trial about a quarter more CPU time (:data:`LOCAL_CLUSTER_CONFIG`); start them with
    ``MALLOC_TRIM_THRESHOLD_=67108864 MALLOC_MMAP_THRESHOLD_=33554432
    DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False dask worker ...`` to give them the
    local cluster's malloc thresholds and no profiler (the README's tune section).
    """

    def __init__(self, ctx: Context | None, address: str, workers: int) -> None:
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError(
                "needs Dask: pip install 'washout-sim[cluster]'", key="--dask"
            ) from None
        self.cluster = None
        if address == "local":
            import dask

            environ = dict(os.environ)  # the nanny sets its pre-spawn variables here too
            try:
                with dask.config.set(LOCAL_CLUSTER_CONFIG):
                    self.cluster = LocalCluster(
                        n_workers=workers,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                    )
            finally:
                os.environ.clear()
                os.environ.update(environ)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f"cannot reach the scheduler: {exc}", key="--dask") from None
        self.address = address
        self.ctx_future = None
        if ctx is not None:
            self.send(ctx)

    def send(self, ctx: Context) -> None:
        """Give every worker the library, once; each task then refers to it by key."""
        self.ctx_future = self.client.scatter(ctx, broadcast=True, timeout=SCATTER_TIMEOUT_S)

    @property
    def label(self) -> str:
        """What runs the trials, for the terminal."""
        n = len(self.client.scheduler_info().get("workers", {}))
        where = "a local Dask cluster" if self.cluster is not None else self.address
        return f"{n} Dask worker(s) on {where}"

    def map(self, batch: list[dict[str, float]]) -> list[TrialResult]:
        """Run a batch of trials; results in input order.

        One task per worker thread, each a contiguous share of the batch
        (:func:`split_batch`), each addressed to its own thread's worker (another may take
        it if that one is gone): a task costs the client, the scheduler and the worker a
        few milliseconds of CPU, taken from the trials on a machine that runs both
        (measured on the benchmark's batch of 16 trials on a local cluster of 2: the
        client and the scheduler used about 45 ms a batch with a task per trial, 15 ms
        with a task per worker). Left to itself, the local cluster's scheduler put both
        tasks of a batch on one worker, one after the other, whenever this process (the
        scheduler's too) had been busy just before, as the driver is between batches.
        """
        if self.ctx_future is None:
            raise RuntimeError("DaskExecutor.map before send(ctx)")
        slots = [w for w, n in sorted(self.client.nthreads().items()) for _ in range(n)]
        if not slots:  # no worker yet: one task, for the first that joins
            parts, where = [batch], [None]
        else:
            parts = split_batch(batch, len(slots))
            where = [[w] for w in slots[: len(parts)]]
        futures = [
            self.client.submit(
                run_trials, self.ctx_future, part, pure=False, workers=w,
                allow_other_workers=w is not None,
            )
            for part, w in zip(parts, where, strict=True)
        ]  # fmt: skip
        return [r for part in self.client.gather(futures) for r in part]

    def close(self) -> None:
        """Leave the scheduler (and stop the local cluster)."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def executor(ctx: Context, *, workers: int, dask: str | None):
    """The executor the command line asks for."""
    if dask is not None:
        return DaskExecutor(ctx, dask, workers)
    return LocalExecutor(ctx, workers)
