"""Where a sweep's points run: any ``concurrent.futures.Executor``, and the ones the command opens.

The executor is anything with ``submit(fn, *args) -> Future``: a local
``ProcessPoolExecutor``, the in-process ``InProcessExecutor``, Dask's
``Client.get_executor(pure=False)``, or a user's own.  ``open_executor`` is
the one ``--jobs`` / ``--executor`` name (distributed is optional and imported
only for a Dask executor).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
from collections.abc import Callable, Iterator
from typing import Any

from mj_teleop import interrupts
from mj_teleop.errors import DependencyNotInstalled, SceneError
from mj_teleop.sweep.table import EXTRA

__all__ = ["InProcessExecutor", "check_executor_address", "open_executor"]


class InProcessExecutor(cf.Executor):
    """Runs each call at ``submit``, in this process (``--jobs 1``)."""

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        """Call ``fn(*args, **kwargs)`` now; return a done Future with its result or its
        exception (a KeyboardInterrupt is raised, not delivered)."""
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            if isinstance(exc, KeyboardInterrupt):
                raise
            f.set_exception(exc)
        return f


def check_executor_address(address: str | None) -> None:
    """Refuse an ``--executor`` value that is not one of the accepted forms (exit 2)."""
    if address is None or address == "dask-local":
        return
    for prefix in ("dask://", "tcp://", "tls://"):
        if address.startswith(prefix) and len(address) > len(prefix):
            return
    raise SceneError(f"--executor {address!r}: expected dask://HOST:PORT, tcp://HOST:PORT "
                     "(an existing Dask scheduler) or dask-local (a LocalCluster)")


def _require_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise DependencyNotInstalled(
            f"the Dask executor needs distributed, which is not installed: {EXTRA}") from None
    return distributed


@contextlib.contextmanager
def open_executor(jobs: int | None = None, address: str | None = None,
                  log: Callable[[str], None] | None = None) -> Iterator[tuple[cf.Executor, str]]:
    """The executor for ``--jobs`` / ``--executor``, and a label; shut down on exit.

    ``address`` None: a ``ProcessPoolExecutor`` of ``jobs`` workers (default
    the CPU count), or ``InProcessExecutor`` for ``jobs == 1``.
    ``dask://HOST:PORT`` / ``tcp://...``: ``distributed.Client(address).get_executor``.
    ``dask-local``: a ``LocalCluster`` of ``jobs`` single-thread workers.
    """
    check_executor_address(address)
    n = jobs or os.cpu_count() or 1
    if address is None and n == 1:
        yield InProcessExecutor(), "in-process"
    elif address is None:
        with _process_pool(n) as opened:
            yield opened
    else:
        with _dask_executor(address, n, log) as opened:
            yield opened


class _SignalSafePool(cf.ProcessPoolExecutor):
    """A ``ProcessPoolExecutor`` whose ``submit`` holds SIGINT and SIGTERM back until it
    returns (main thread only): ``submit`` may start a worker, and a signal between the
    worker's start and the pool's record of it left a worker nobody killed, waiting
    forever on its queue and keeping the forkserver (and the command's stderr) open."""

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        with interrupts.held():
            return super().submit(fn, *args, **kwargs)


@contextlib.contextmanager
def _process_pool(n: int) -> Iterator[tuple[cf.Executor, str]]:
    """A ``ProcessPoolExecutor`` of ``n`` workers; an error or an interrupt in the ``with``
    kills its workers rather than waiting for the points they run."""
    import multiprocessing as mp

    # forkserver: the workers never inherit this process's threads (a Dask
    # client's, a GL context's) as fork would; it is Python 3.14's default.
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("forkserver" if "forkserver" in methods else None)
    before = set(mp.active_children())
    ex = _SignalSafePool(max_workers=n, mp_context=ctx)
    try:
        yield ex, f"{n} processes"
    except BaseException:  # an error or an interrupt: stop the running points now
        _stop_workers(ex, before)
        raise
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _dask_executor(address: str, n: int,
                   log: Callable[[str], None] | None) -> Iterator[tuple[cf.Executor, str]]:
    """A Dask client's executor: of a ``LocalCluster`` of ``n`` workers (``dask-local``),
    or of the scheduler at ``address``."""
    distributed = _require_distributed()
    with contextlib.ExitStack() as stack:
        if address == "dask-local":
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True))
            client = stack.enter_context(distributed.Client(cluster))
            if log is not None:
                log(f"dask-local: {n} workers, dashboard {client.dashboard_link}")
            label = f"dask-local, {n} workers"
        else:
            addr = "tcp://" + address[len("dask://"):] if address.startswith("dask://") \
                else address
            try:
                client = stack.enter_context(distributed.Client(addr, timeout=10))
            except OSError as exc:
                raise SceneError(f"--executor {address}: cannot reach a Dask scheduler at "
                                 f"{addr}: {exc}") from None
            label = f"dask {addr}"
        ex = client.get_executor(pure=False)  # every point runs; Dask never deduplicates
        try:
            yield ex, label
        finally:
            ex.shutdown(wait=False)


def _stop_workers(ex: cf.ProcessPoolExecutor, before: set = frozenset()) -> None:
    """Kill a pool's worker processes (their points are abandoned): an interrupted sweep
    stops within a second instead of waiting for the points that are running.  Every
    child process started since the pool was made (not in ``before``) is one of its
    workers, also one the pool had not recorded yet."""
    import multiprocessing as mp

    kill = getattr(ex, "kill_workers", None)  # Python 3.14
    if kill is not None:
        kill()
    else:
        for proc in list((getattr(ex, "_processes", None) or {}).values()):
            with contextlib.suppress(Exception):
                proc.kill()
    for proc in mp.active_children():
        if proc not in before:
            with contextlib.suppress(Exception):
                proc.kill()
