"""Where trials run: in this process, in a local process pool, or on a Dask cluster.

One worker set-up for all of them (:func:`_in_one_blas_thread`, :func:`_worker_init`):

* every job runs BLAS on one thread (:func:`netfeat._linalg.blas_threads`): the pool already
  uses every core, and the case study's matrices are small (see :mod:`netfeat._linalg`);
* a local worker ignores Ctrl-C (the collecting process handles it) and watches its parent:
  when the parent dies (SIGKILL gives it no chance to stop the pool) the worker exits instead of
  waiting for work forever.

:func:`run_local` and :func:`run_dask` yield ``(index, value, error)`` as jobs finish: ``error``
is the exception a job or its worker raised (``value`` is then None).  In this process
(``workers = 1``) a job's exception propagates.  :func:`run_all` collects every result in order.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Iterator, Sequence

from .._linalg import blas_threads
from ..errors import InputError

__all__ = ["run_local", "run_all", "run_dask", "dask_client"]

Outcome = tuple[int, Any, "BaseException | None"]


def _in_one_blas_thread(fn: Callable[[Any], Any], arg: Any) -> Any:
    with blas_threads(1):
        return fn(arg)


def _watch_parent(ppid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != ppid:  # re-parented: the parent died
            os._exit(0)


def _worker_init(ppid: int) -> None:
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is handled by the collecting process
    threading.Thread(target=_watch_parent, args=(ppid,), daemon=True).start()


def run_local(fn: Callable[[Any], Any], args: Sequence[Any], workers: int) -> Iterator[Outcome]:
    """Run ``fn(arg)`` for every arg, in ``workers`` spawned processes (in this one for 1).

    ``fn`` must be a module-level function (it is pickled).  Interrupting the consumer (Ctrl-C,
    or closing the generator) drops queued jobs and stops running workers.
    """
    if workers <= 1 or len(args) <= 1:
        for i, arg in enumerate(args):
            yield i, _in_one_blas_thread(fn, arg), None
        return
    import multiprocessing as mp

    pool = ProcessPoolExecutor(max_workers=min(workers, len(args)), mp_context=mp.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))
    try:
        futures = {pool.submit(_in_one_blas_thread, fn, arg): i for i, arg in enumerate(args)}
        for fut in as_completed(futures):
            i = futures.pop(fut)
            try:
                yield i, fut.result(), None
            except Exception as exc:  # the job raised, the worker died (BrokenProcessPool), or unpickling failed
                yield i, None, exc
    except BaseException:
        # Python 3.11 has no public way to stop busy workers; terminate them through the pool.
        for p in list(getattr(pool, "_processes", {}).values()):
            p.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def run_all(fn: Callable[[Any], Any], args: Sequence[Any], workers: int) -> list[Any]:
    """``[fn(arg) for arg in args]`` through :func:`run_local`: results in the order of ``args``; the
    first job that fails raises its exception (the jobs still queued are dropped)."""
    out: list[Any] = [None] * len(args)
    for i, value, error in run_local(fn, args, workers):
        if error is not None:
            raise error
        out[i] = value
    return out


def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError("Sweeps on a Dask cluster need dask.distributed: pip install 'netfeat[distributed]'.") from None
    return distributed


def dask_client(address: str):
    """A ``dask.distributed.Client`` of the scheduler at ``address`` (``tcp://HOST:PORT``)."""
    distributed = _distributed()
    try:
        return distributed.Client(address, timeout=30)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"Cannot connect to the Dask scheduler '{address}': {exc}.") from None


def run_dask(fn: Callable[[Any], Any], args: Sequence[Any], client, keys: Sequence[str]) -> Iterator[Outcome]:
    """Run ``fn(arg)`` for every arg on the cluster of ``client``; ``keys[i]`` names job i.

    Each key gets a random suffix, so a result is never taken from Dask's cache.  Jobs not
    collected when the consumer stops are cancelled.
    """
    distributed = _distributed()
    futures = {client.submit(_in_one_blas_thread, fn, arg, key=f"{key}-{os.urandom(4).hex()}"): i
               for i, (arg, key) in enumerate(zip(args, keys))}
    try:
        for fut in distributed.as_completed(list(futures)):
            i = futures.pop(fut)
            try:
                value, error = fut.result(), None
            except Exception as exc:  # KilledWorker, a lost connection, a worker without netfeat
                value, error = None, exc
            fut.release()
            yield i, value, error
    finally:
        if futures:
            client.cancel(list(futures))
