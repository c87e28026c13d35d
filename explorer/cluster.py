"""Independent chunks of work on a Dask distributed cluster, for ``swg run`` and ``swg mc``.

    with Pool(scheduler="tcp://HOST:8786") as pool:          # or Pool(local_workers=2)
        pool.register(BackendPlugin())                         # once per worker: caches, backends
        for item, done in pool.imap_unordered(fn, items, args=(payload,), resources=...):
            ...                                                # done.result, done.worker, done.seconds

``fn(item, *args)`` runs on a worker (a module-level function, importable there); the client gets the
results as they complete, in any order, with a bounded number of tasks in flight (twice the workers'
threads by default). Each task has an explicit key unique to this run, so a task whose worker died is
rerun elsewhere by the scheduler (``distributed.scheduler.allowed-failures`` times, 3 by default) and a
task that raises is retried ``retries`` times; after that the run stops with :class:`TaskError`.

:class:`BackendPlugin` is the per-worker part: on each worker (also one that joins or is restarted
later) it points ``SWG_CACHE_DIR`` at a directory of that worker's own and keeps one backend per
(spec, precision), created on first use, so kernels compile or load once per worker process. Task
functions get it through :func:`worker_backend`.

This module imports Dask; nothing else in ``explorer`` imports it unless a cluster is asked for.
"""
from __future__ import annotations

import contextlib
import logging
import os
import re
import signal
import socket
import sys
import threading
import time
import uuid
from collections import Counter
from dataclasses import dataclass

import distributed
from distributed import Client, LocalCluster, WorkerPlugin, as_completed, get_worker

CONNECT_TIMEOUT_S = 5.0      # an unreachable scheduler is reported after this long
WAIT_WORKERS_S = 30.0        # a reachable scheduler with no worker is reported after this long
# --local-cluster workers (no dashboard to show them): no statistical profiler (a thread sampling the
# task's stack every 10 ms), the event loop's tick and the memory monitor every second instead of every
# 20 ms and 100 ms (each wake-up takes the GIL from the task's thread), and no MALLOC_TRIM_THRESHOLD_
# (glibc then returns NumPy's large temporaries to the system after every use). With Dask's defaults a
# NumPy-reference run on one local worker took 40-55 % longer than in a plain process on the 2-core
# development machine, with these 12-15 % (README: the same for `dask worker`).
LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                       "distributed.admin.tick.interval": "1s",
                       "distributed.worker.memory.monitor-interval": "1s",
                       "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
MAX_LOCAL_WORKERS_PER_CPU = 4   # --local-cluster N above this many per CPU is refused; above 1 per CPU, a warning
ADDRESS = re.compile(r"^(tcp|tls|ws|wss|ucx)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


class ClusterError(ValueError):
    """A cluster that cannot be used (bad option value, unreachable scheduler, no workers, workers
    that cannot run the backend): one line for the user naming the option, exit code 2."""

    def __init__(self, option: str, rule: str):
        super().__init__(f"{option}: {rule}")
        self.option = option
        self.rule = rule


class TaskError(RuntimeError):
    """A task failed on the cluster after its retries, or the cluster went away mid-run (exit 1)."""


def cpus() -> int:
    """The CPUs this process may run on (its affinity mask; os.cpu_count() where there is none)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # pragma: no cover - not Linux
        return os.cpu_count() or 1


def check_address(address: str) -> str:
    """``address`` if it is SCHEME://HOST:PORT, else ClusterError naming --scheduler."""
    m = ADDRESS.match(address or "")
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise ClusterError("--scheduler", f"expected tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786 (got {address!r})")
    return address


def _why_unreachable(address: str) -> str:
    """A short reason from a plain TCP connection attempt (refused, unknown host), or ''."""
    m = ADDRESS.match(address)
    host, port = m.group(2).strip("[]"), int(m.group(3))
    try:
        with socket.create_connection((host, port), timeout=2.0):
            return ""
    except OSError as e:
        return e.strerror or str(e) or type(e).__name__


@dataclass
class Done:
    """What came back from one task: fn's result, the worker that computed it, its compute time."""
    result: object
    worker: str          # the worker's name (its address when it has none)
    address: str
    seconds: float


def _call(fn, item, *args):
    """The task: fn(item, *args) on a worker, with who ran it and how long it took."""
    t0 = time.perf_counter()
    result = fn(item, *args)
    seconds = time.perf_counter() - t0
    try:
        w = get_worker()
        name, address = str(w.name), w.address
    except ValueError:      # not on a worker (never in a cluster run)
        name = address = "local"
    return Done(result, name, address, seconds)


@contextlib.contextmanager
def _workers_ignore_sigint():
    """SIGINT ignored while the local workers are spawned, so that they inherit SIG_IGN (Python keeps
    an ignored SIGINT ignored): a terminal's Ctrl-C reaches the whole process group, and this process
    alone should see it (runner stops between chunks) rather than every worker dying with a traceback."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _quiet_logs() -> None:
    """Only CRITICAL log records of distributed (and tornado) from now on in this process."""
    for name in ("distributed", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


class Pool:
    """A client on a cluster: an existing scheduler (``scheduler=ADDRESS``) or a LocalCluster of
    ``local_workers`` processes of one thread each, started here and closed on exit."""

    def __init__(self, scheduler: str | None = None, local_workers: int | None = None,
                 connect_timeout: float = CONNECT_TIMEOUT_S, wait_workers: float = WAIT_WORKERS_S):
        if (scheduler is None) == (local_workers is None):
            raise ClusterError("--scheduler", "give either --scheduler ADDRESS or --local-cluster N")
        if scheduler is not None:
            check_address(scheduler)
        elif isinstance(local_workers, bool) or not isinstance(local_workers, int) or local_workers < 1:
            raise ClusterError("--local-cluster", f"must be a whole number ≥ 1 (got {local_workers!r})")
        elif local_workers > MAX_LOCAL_WORKERS_PER_CPU * cpus():
            raise ClusterError("--local-cluster", f"{local_workers} worker processes on {cpus()} CPUs: at most "
                               f"{MAX_LOCAL_WORKERS_PER_CPU * cpus()} ({MAX_LOCAL_WORKERS_PER_CPU} per CPU); more "
                               f"than {cpus()} gains no speed")
        self.scheduler = scheduler
        self.local_workers = local_workers
        self.connect_timeout = connect_timeout
        self.wait_workers = wait_workers
        self.cluster = None
        self.client = None
        self.counts = Counter()          # worker name → tasks it completed, over this pool's life

    # ----------------------------------------------------------------- connection
    def __enter__(self) -> "Pool":
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc):
        self.close()

    def _open(self) -> None:
        if self.local_workers is not None:
            if self.local_workers > cpus():
                print(f"swg: warning: --local-cluster: {self.local_workers} workers on {cpus()} CPU{'s' if cpus() != 1 else ''}; they take "
                      f"turns, so more than {cpus()} gains nothing", file=sys.stderr)
            import dask
            import warnings
            # the scheduler's HTTP server (health routes, no dashboard) binds :8787 or, when that is
            # taken (another Dask here), a free port with a four-line UserWarning: only the port is news
            with dask.config.set(LOCAL_WORKER_CONFIG), warnings.catch_warnings(), _workers_ignore_sigint():
                warnings.filterwarnings("ignore", message=r"Port \d+ is already in use", category=UserWarning)
                self.cluster = LocalCluster(n_workers=self.local_workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster, timeout=max(self.connect_timeout, 30.0))
            return
        try:
            self.client = Client(self.scheduler, timeout=self.connect_timeout)
        except OSError as e:
            why = _why_unreachable(self.scheduler)
            msg = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise ClusterError("--scheduler", f"cannot reach {self.scheduler}: {msg}"
                               + (f" ({why})" if why else "")) from None
        try:
            self.client.wait_for_workers(1, timeout=self.wait_workers)
        except (TimeoutError, distributed.TimeoutError, OSError):
            raise ClusterError("--scheduler", f"the scheduler at {self.scheduler} has no worker after "
                               f"{self.wait_workers:g} s (start one: dask worker {self.scheduler})") from None

    def close(self) -> None:
        if self.cluster is not None and self.client is not None:
            # the local workers' and nannies' logs quiet before the scheduler goes: a worker whose
            # heartbeat meets the closed scheduler logs an ERROR with a traceback (a race of the
            # shutdown, seen after a Ctrl-C), which is no news to the user
            for nanny in (False, True):
                try:
                    self.client.run(_quiet_logs, nanny=nanny)
                except Exception:       # noqa: BLE001 - a worker already gone
                    pass
        if self.client is not None:
            try:
                self.client.close(timeout=10)
            except Exception:           # noqa: BLE001 - closing a client that lost its scheduler
                pass
            self.client = None
        if self.cluster is not None:
            try:
                self.cluster.close(timeout=20)
            except Exception:           # noqa: BLE001
                pass
            self.cluster = None

    @property
    def address(self) -> str:
        return self.client.scheduler.address

    def workers(self) -> dict:
        """address → {name, host, nthreads, resources} of the workers connected now."""
        try:
            info = self.client.scheduler_info(n_workers=-1)["workers"]      # newer: 5 workers unless -1
        except TypeError:                                                    # older: every worker
            info = self.client.scheduler_info()["workers"]
        return {a: {"name": str(w.get("name", a)), "host": w.get("host", ""), "nthreads": w.get("nthreads", 1),
                    "resources": dict(w.get("resources") or {})} for a, w in info.items()}

    def register(self, plugin: WorkerPlugin) -> None:
        self.client.register_plugin(plugin)

    def on_each_worker(self, fn, *args, timeout: float = 300.0) -> dict:
        """address → fn(*args) run once on every worker connected now, as a task pinned to it (in the
        worker's task thread, where the real tasks run, not in its event loop)."""
        run_id = uuid.uuid4().hex[:10]
        futs = {a: self.client.submit(fn, *args, key=f"swg-probe-{run_id}-{i}", workers=[a],
                                      allow_other_workers=False, pure=False)
                for i, a in enumerate(sorted(self.workers()))}
        try:
            distributed.wait(list(futs.values()), timeout=timeout)
        except (TimeoutError, distributed.TimeoutError):
            pass
        out = {}
        for a, f in futs.items():
            if f.status == "finished":
                out[a] = f.result()
            elif f.status == "error":
                exc = f.exception()
                out[a] = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
            else:
                f.cancel()
                out[a] = {"error": f"did not answer in {timeout:g} s"}
        return out

    # ----------------------------------------------------------------- the work
    def imap_unordered(self, fn, items, args=(), *, in_flight: int | None = None, retries: int = 2,
                       resources: dict | None = None, prefix: str = "swg"):
        """Yield (item, Done) for fn(item, *args) over ``items``, as they complete; at most
        ``in_flight`` tasks submitted at once. Raises TaskError when a task fails for good."""
        items = list(items)
        if in_flight is None:
            threads = sum(w["nthreads"] for w in self.workers().values())
            in_flight = max(2, 2 * threads)
        run_id = uuid.uuid4().hex[:10]
        it = iter(items)
        item_of = {}
        ac = as_completed([], loop=self.client.loop)

        def submit_one() -> bool:
            try:
                item = next(it)
            except StopIteration:
                return False
            fut = self.client.submit(_call, fn, item, *args, key=f"{prefix}-{run_id}-{item}", pure=False,
                                     retries=retries, resources=resources)
            item_of[fut.key] = item
            ac.add(fut)
            return True

        for _ in range(in_flight):
            if not submit_one():
                break
        try:
            for fut in ac:
                item = item_of.pop(fut.key)
                if fut.status != "finished":
                    raise TaskError(self._failure(item, fut))
                done = fut.result()
                fut.release()
                del fut
                self.counts[done.worker] += 1
                submit_one()
                yield item, done
        finally:
            left = [f for f in ac.futures]
            if left:
                try:
                    self.client.cancel(left)
                except Exception:       # noqa: BLE001 - the scheduler may be gone
                    pass

    def _failure(self, item, fut) -> str:
        if fut.status == "cancelled":
            return f"task {item} was cancelled (lost the scheduler at {self.address}?)"
        try:
            exc = fut.exception(timeout=10)
        except Exception as e:          # noqa: BLE001
            exc = e
        msg = str(exc).splitlines()[0] if str(exc) else ""
        return f"task {item} failed on the cluster: {type(exc).__name__}: {msg}".rstrip(": ")


# --------------------------------------------------------------------- per-worker setup

def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "worker"


class BackendPlugin(WorkerPlugin):
    """On every worker: its own cache directory (``<cache>/workers/<worker name>``, exported as
    SWG_CACHE_DIR before any backend starts) and one backend per (spec, precision), created on first
    use and kept for the worker's life, so kernels compile or load once per worker process."""

    name = "swg-backends"
    idempotent = True            # registering it again (another run) keeps the workers' backends

    def setup(self, worker):
        from kernels.backends import cache_dir
        self._lock = threading.Lock()
        self._backends = {}
        if not os.environ.get("SWG_WORKER_CACHE_DIR"):
            try:
                d = os.path.join(cache_dir(), "workers", _slug(str(worker.name)))
                os.makedirs(d, exist_ok=True)
                os.environ["SWG_WORKER_CACHE_DIR"] = os.environ["SWG_CACHE_DIR"] = d
            except Exception:           # noqa: BLE001 - no writable cache: backends say so on first use
                pass

    def get(self, spec: str, precision: str):
        from kernels.backends import get_backend
        with self._lock:
            key = (spec, precision)
            if key not in self._backends:
                self._backends[key] = get_backend(spec, precision)
            return self._backends[key]


_LOCAL = {}
_LOCAL_LOCK = threading.Lock()


def worker_backend(spec: str, precision: str):
    """In a task: this worker's backend for (spec, precision), created once per worker; outside a
    worker, or without the plugin, one per process."""
    try:
        plugin = get_worker().plugins.get(BackendPlugin.name)
    except ValueError:
        plugin = None
    if plugin is not None:
        return plugin.get(spec, precision)
    from kernels.backends import get_backend
    with _LOCAL_LOCK:
        if (spec, precision) not in _LOCAL:
            _LOCAL[(spec, precision)] = get_backend(spec, precision)
        return _LOCAL[(spec, precision)]


def probe_backend(spec: str, precision: str) -> dict:
    """Run on each worker (Pool.on_each_worker) before the work: what it would run, or why it cannot."""
    from kernels import model as M
    from kernels.backends import BackendError
    from .version import __version__
    try:
        name = str(get_worker().name)
    except ValueError:
        name = "local"
    out = {"name": name,
           "host": socket.gethostname(), "pid": os.getpid(),
           "cuda_visible_devices": os.environ.get("CUDA_VISIBLE_DEVICES"),
           "explorer_version": __version__, "model_version": M.MODEL_VERSION}
    try:
        be = worker_backend(spec, precision)
    except BackendError as e:
        out["error"] = str(e)
        return out
    out.update(backend=be.name, device=str(be.device), precision=be.precision, describe=be.describe())
    return out


def is_cuda(device: str) -> bool:
    return str(device).startswith("cuda")
