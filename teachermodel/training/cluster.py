"""Ray as the engine beyond one machine: batches of robustness runs as Ray tasks.

Needs the optional extra (``pip install teachermodel[ray]``).  :func:`connect` joins or starts
a cluster for the length of a ``with`` block; :func:`map_batches` runs one Ray task per batch
(the same function as a local run, `teachermodel.training.batches.train_batch`, in the same JAX
engine) and yields the results as they finish.  A task whose worker dies is run again by Ray
(``max_retries`` = :data:`MAX_RETRIES`); a batch's result depends only on the batch, so a
retried batch gives what the first try would have.
"""

from __future__ import annotations

import contextlib
import os
import warnings

from teachermodel.errors import StudyError

__all__ = ["MAX_RETRIES", "connect", "map_batches", "require"]

MAX_RETRIES = 3
"""How often Ray runs a batch again when its worker is lost."""


def require():
    """The ``ray`` module; `StudyError` (one line) when the ``ray`` extra is not installed."""
    try:
        import ray
    except ImportError:
        raise StudyError("--ray needs Ray: pip install 'teachermodel[ray]'") from None
    return ray


@contextlib.contextmanager
def connect(address: str):
    """A Ray cluster for the ``with`` block.

    ``"local"``: a throw-away local cluster with one CPU per core (shut down at the end);
    ``"auto"`` or ``"HOST:PORT"``/``"ray://…"``: join an existing cluster (the driver
    disconnects at the end, the cluster stays).  When Ray is already initialised in this
    process (a notebook, the tests) that connection is used and left open.
    """
    ray = require()
    if ray.is_initialized():
        yield ray
        return
    try:
        with warnings.catch_warnings():
            # JAX warns of Ray forking its raylet from this (multithreaded) process; the raylet
            # execs at once and runs no JAX
            warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
            if address == "local":
                ray.init(num_cpus=os.cpu_count() or 1, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as err:
        raise StudyError(
            f"--ray {address}: cannot connect ({' '.join(str(err).split())})"
        ) from None
    try:
        yield ray
    finally:
        ray.shutdown()


def _worker(fn, task, batch, cache_dir):
    """What a Ray task runs: the worker process's JAX settings (64 bits, the compilation
    cache) first, then ``fn(task, batch)``."""
    from teachermodel import runtime

    runtime.configure(compilation_cache=False if cache_dir is None else cache_dir)
    return fn(task, batch)


def map_batches(fn, task, batches: dict, *, cache_dir=None, max_retries: int = MAX_RETRIES):
    """Yield ``(name, fn(task, batch))`` for every ``name, batch`` of ``batches``, each a Ray
    task of one CPU, in the order they finish (call inside :func:`connect`).

    ``task`` (the engine's tables) is put in the object store once; ``cache_dir``: the JAX
    compilation cache of the workers (``None``: none).
    """
    ray = require()
    remote = ray.remote(num_cpus=1, max_retries=max_retries)(_worker)
    shared = ray.put(task)
    pending = {remote.remote(fn, shared, batch, cache_dir): name for name, batch in batches.items()}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                yield pending.pop(ref), ray.get(ref)
    finally:
        for ref in pending:  # interrupted: stop what has not finished
            ray.cancel(ref, force=True)
