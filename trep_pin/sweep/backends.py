"""Where the points run: local worker processes or a Ray cluster.

A backend is any object with ``slots``, ``submit``, ``wait``, ``result``,
``cancel`` and ``close`` (see :class:`LocalBackend`); :func:`make_backend`
makes the built-in ones by name.  One whose ``batches`` is true is given
tasks of several points by default (each a batch run in lockstep, see
:func:`~trep_pin.sweep.worker.run_batch`); the others one point a task.
"""

from __future__ import annotations

import os
import signal
import threading
import time

from ..exceptions import TrepPinError
from .worker import run_point


def _worker_init(driver: int) -> None:
    """Leave Ctrl-C, SIGTERM and SIGHUP to the driver (it stops the sweep cleanly and
    waits for the runs going on); exit when it dies."""
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):  # a scheduler signals the whole group
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)

    def watch():  # a killed driver would leave its workers waiting forever
        while os.getppid() == driver:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="trep-pin-driver-watch", daemon=True).start()


class LocalBackend:
    """Worker processes on this machine (``ProcessPoolExecutor``, "spawn" context).

    The backend interface, which :class:`RayBackend` shares: ``slots`` (runs
    at a time), ``submit(task)`` -> a handle, ``wait(handles, timeout)`` ->
    the finished ones, ``result(handle)`` -> the row (raises the worker's
    exception), ``cancel(handles, force)`` (drop those not started; with
    ``force`` stop the running ones too) and ``close(abandon)``.

    Args:
        workers: Processes; default ``os.cpu_count()``.
    """

    batches = True  # tasks of several points (run_sweep's batch)

    def __init__(self, workers: int | None = None):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.slots = int(workers or os.cpu_count() or 1)
        # "spawn": fresh interpreters, nothing inherited from the driver's threads
        self._new_pool = lambda: ProcessPoolExecutor(
            self.slots,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )
        self._pool = self._new_pool()

    def __repr__(self) -> str:
        return f"local backend ({self.slots} worker process{'es' if self.slots > 1 else ''})"

    def submit(self, task: dict):
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self._pool.submit(run_point, task)
        except BrokenProcessPool:  # a worker died (killed by the OS, or by its code):
            # the tasks it held fail (reported, a rerun runs them); the next ones get a new pool
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            return self._pool.submit(run_point, task)

    def wait(self, handles: list, timeout: float) -> list:
        from concurrent.futures import FIRST_COMPLETED, wait

        return list(wait(handles, timeout, return_when=FIRST_COMPLETED).done)

    def result(self, handle) -> dict:
        return handle.result()

    def cancel(self, handles: list, force: bool = False) -> None:
        for h in handles:
            h.cancel()  # only those not started; running ones stop in close(abandon=True)

    def close(self, abandon: bool = False) -> None:
        if abandon:
            procs = getattr(self._pool, "_processes", None) or {}
            for proc in list(procs.values()):
                proc.kill()  # they ignore SIGTERM
        self._pool.shutdown(wait=not abandon, cancel_futures=True)


class RayBackend:
    """The same worker as Ray tasks of one CPU each, on a cluster or a local Ray.

    Every node needs trep-pin installed (``pip install 'trep-pin[ray]'``);
    the recipe's URDF and resolver file travel with each task, so the nodes
    need no copy of them.  A Ray the caller has initialised is used as it
    is, and left running.

    Args:
        address: ``ray.init`` address (``auto``, ``ray://head:10001``);
            default: start a local Ray on this machine.
        slots: Tasks in flight at a time; default: the cluster's CPUs.
    """

    batches = True  # a task carries a batch of points

    def __init__(self, address: str | None = None, slots: int | None = None):
        try:
            import ray
        except ImportError:
            raise TrepPinError(
                "--backend ray needs Ray: pip install 'trep-pin[ray]' (or pip install ray)"
            ) from None
        self._ray = ray
        self._owned = not ray.is_initialized()
        if self._owned:
            _check_reachable(address)
            try:
                ray.init(address=address, log_to_driver=False)
            except (ConnectionError, ValueError, RuntimeError, OSError) as exc:
                where = f"at {address}" if address else "on this machine"
                raise TrepPinError(
                    f"--ray-address: could not start or reach Ray {where}: "
                    f"{' '.join(str(exc).split())}",
                    field="ray_address",
                ) from None
        self._remote = ray.remote(num_cpus=1)(run_point)
        self.slots = int(slots or max(1, int(ray.cluster_resources().get("CPU", 1))))
        self.address = address or ("a local Ray" if self._owned else "the running Ray")

    def __repr__(self) -> str:
        return f"ray backend ({self.address}, {self.slots} tasks at a time)"

    def submit(self, task: dict):
        return self._remote.remote(task)

    def wait(self, handles: list, timeout: float) -> list:
        ready, rest = self._ray.wait(handles, num_returns=1, timeout=timeout)
        if ready and rest:
            more, _ = self._ray.wait(rest, num_returns=len(rest), timeout=0)
            ready += more
        return ready

    def result(self, handle) -> dict:
        return self._ray.get(handle)

    def cancel(self, handles: list, force: bool = False) -> None:
        if not force:
            return  # Ray cannot tell waiting tasks from running ones: let them finish
        for h in handles:
            try:
                self._ray.cancel(h, force=True)
            except Exception:  # noqa: BLE001 - finished or gone already
                pass

    def close(self, abandon: bool = False) -> None:
        if self._owned:
            self._ray.shutdown()


#: How long :func:`_check_reachable` waits for a Ray address to answer [s].
CONNECT_TIMEOUT = 10.0


def _check_reachable(address: str | None) -> None:
    """Refuse a ``host:port`` (or ``ray://host:port``) Ray address where nothing answers:
    Ray itself retries such an address for minutes, the sweep hanging meanwhile."""
    import socket

    host, _, port = (address or "").removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return  # "auto", "local", none: Ray finds its own
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT).close()
    except OSError as exc:
        raise TrepPinError(
            f"--ray-address: nothing answers at {address} "
            f"({exc.strerror or exc} within {CONNECT_TIMEOUT:g} s); start Ray there "
            "(ray start --head) or give its address",
            field="ray_address",
        ) from None


#: The local backend's processes, at most this many per CPU (or 64).
MAX_WORKERS_PER_CPU = 8


def make_backend(name: str, workers: int | None = None, ray_address: str | None = None):
    """A backend by name, ``local`` or ``ray``."""
    if ray_address is not None and name != "ray":
        raise TrepPinError("--ray-address is for --backend ray")
    if workers is not None and workers < 1:
        raise TrepPinError(f"--workers: expected at least 1, got {workers}")
    cpus = os.cpu_count() or 1
    if name == "local" and workers is not None and workers > max(MAX_WORKERS_PER_CPU * cpus, 64):
        raise TrepPinError(
            f"--workers: {workers} processes on a machine of {cpus} CPUs; expected at most "
            f"{max(MAX_WORKERS_PER_CPU * cpus, 64)} ({MAX_WORKERS_PER_CPU} per CPU, or 64)"
        )
    if name == "local":
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(ray_address, workers)
    raise TrepPinError(f"unknown backend {name!r}; expected 'local' or 'ray'")
