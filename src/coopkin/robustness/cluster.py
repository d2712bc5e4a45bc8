"""Ray for the trials: a local instance on loopback started here, or an existing cluster by address;
trials mapped over it in order, each retried once if its worker dies, each bounded in time.

A local instance binds loopback only: Ray resolves ``_node_ip_address="127.0.0.1"`` to the machine's
routable address unless its single-machine mode is on, so that mode is set before Ray starts (its
GCS, raylet, agents and workers then all listen on 127.0.0.1); the dashboard is off."""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from ..errors import ConfigError

log = logging.getLogger(__name__)
#: One thread per trial in every worker (bitwise-identical results whatever the worker count).
ONE_THREAD = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                "NUMBA_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")}
LOCAL_IP = "127.0.0.1"
#: Object store of a local instance [bytes]: trials exchange only small rows.
OBJECT_STORE_BYTES = 200 * 2**20
#: Niceness of a local instance's workers: Ray's default (15) lets every other job on the machine
#: run first, so that on a shared machine the trials wait for the rest (0: the trials are the job).
WORKER_NICENESS = 0


@contextmanager
def one_thread() -> Iterator[None]:
    """Run this process's trials as a Ray worker does, on one thread, and restore the process after:
    :data:`ONE_THREAD` set for the libraries that read it when they load (Open3D's OpenMP, loaded by
    the first trial with the camera; not numba's: numba refuses a changed value once its threads
    run) and numba's threads masked to one, so that a replay
    here is bit for bit the run's trial (a multi-threaded ICP sums in another order, and the grasp
    planned from it differs in its last digits)."""
    names = [k for k in ONE_THREAD if k != "NUMBA_NUM_THREADS"]
    saved = {k: os.environ.get(k) for k in names}
    os.environ.update({k: ONE_THREAD[k] for k in names})
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(threads)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _ray():
    import ray

    return ray


def _check_address(address: str, timeout_s: float) -> None:
    """Refuse an address whose GCS port does not answer (Ray itself would retry for minutes)."""
    if address == "auto":
        return
    host, sep, port = address.rpartition(":")
    if address.startswith("ray://") or not sep or not port.isdigit():
        raise ConfigError(f"--ray-address must be HOST:PORT of a Ray cluster's GCS (or 'auto'), "
                          f"got {address!r}")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ConfigError(f"cannot reach the Ray cluster at {address}: {exc}") from None


@contextmanager
def ray_session(workers: int | None = None, address: str | None = None,
                connect_timeout_s: float = 10.0) -> Iterator[int]:
    """Connect to the cluster at ``address``, or start a local loopback instance with ``workers``
    CPUs; yields the number of trials to run at once. A local instance is shut down on exit."""
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if address is None:
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    else:
        _check_address(address, connect_timeout_s)
    ray = _ray()
    if ray.is_initialized():
        yield workers or int(ray.cluster_resources().get("CPU", 1))
        return
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                          "logging_level": logging.WARNING, "runtime_env": {"env_vars": ONE_THREAD}}
    t0 = time.perf_counter()
    if address is None:
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER = False  # if Ray was imported before the variable was set
        n = workers or os.cpu_count() or 1
        ray.init(num_cpus=n, _node_ip_address=LOCAL_IP, object_store_memory=OBJECT_STORE_BYTES,
                 _system_config={"worker_niceness": WORKER_NICENESS}, **kw)
        node_ip = ray.util.get_node_ip_address()
        if node_ip != LOCAL_IP:
            ray.shutdown()
            raise ConfigError(f"Ray started on {node_ip}, not on loopback: refusing to run")
    else:
        try:
            ray.init(address=address, **kw)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ConfigError(f"cannot connect to the Ray cluster at {address}: {exc}") from None
        n = workers or int(ray.cluster_resources().get("CPU", 1))
    log.info("Ray %s with %d worker(s) up in %.1f s", "local (127.0.0.1)" if address is None else address,
             n, time.perf_counter() - t0)
    try:
        yield n
    finally:
        ray.shutdown()


def _call(fn: Callable[..., dict], args: tuple) -> dict:
    return fn(*args)


def map_trials(fn: Callable[..., dict], calls: Sequence[tuple], concurrency: int, hard_limit_s: float,
               on_result: Callable[[int, dict], None] | None = None) -> list[dict]:
    """``[fn(*args) for args in calls]`` on Ray, at most ``concurrency`` at once, in order.

    One more call per worker waits queued in Ray, so that a worker that finishes starts its next
    call at once instead of idling while this process sees the result and submits another (13 ms a
    trial, measured). A worker that dies is replaced and its call retried once; a call that fails
    again, raises, or runs past ``hard_limit_s`` (then it is cancelled; a queued call's clock starts
    when a running one ends) gives ``{"status": "failed"|"timeout", "message"}``."""
    ray = _ray()
    remote = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=False)(_call)
    results: list[dict | None] = [None] * len(calls)
    running: dict[Any, tuple[int, float]] = {}  # call index, start [s, monotonic]
    queued: dict[Any, int] = {}  # submitted behind the running ones, oldest first
    nxt = 0

    def finish(i: int, row: dict) -> None:
        results[i] = row
        if on_result is not None:
            on_result(i, row)

    while nxt < len(calls) or running or queued:
        while queued and len(running) < concurrency:  # a worker is free: the oldest queued call starts
            ref = next(iter(queued))
            running[ref] = (queued.pop(ref), time.monotonic())
        while nxt < len(calls) and len(running) + len(queued) < 2 * concurrency:
            ref = remote.remote(fn, calls[nxt])
            if len(running) < concurrency:
                running[ref] = (nxt, time.monotonic())
            else:
                queued[ref] = nxt
            nxt += 1
        done, _ = ray.wait([*running, *queued], num_returns=1, timeout=1.0)
        for ref in done:
            i = running.pop(ref)[0] if ref in running else queued.pop(ref)
            try:
                finish(i, ray.get(ref))
            except Exception as exc:  # a worker that died twice, or an error outside the trial
                finish(i, {"status": "failed", "message": f"{type(exc).__name__}: {str(exc)[:300]}"})
        now = time.monotonic()
        for ref, (i, t) in list(running.items()):
            if now - t > hard_limit_s:
                ray.cancel(ref, force=True)
                running.pop(ref)
                finish(i, {"status": "timeout", "message": f"cancelled after {hard_limit_s:.0f} s"})
    return [r if r is not None else {"status": "failed", "message": "no result"} for r in results]
