"""Finding, joining or starting the Ray cluster of ``render --executor ray``, and keeping Ray on this machine.

Ray's defaults reach beyond the machine: a head it starts runs a usage-stats module in its dashboard process
that, even with usage stats off, probes cloud-metadata endpoints (169.254.169.254, metadata.google.internal)
unless ``~/ray_bootstrap_config.yaml`` names the provider, and a head started the ``ray start`` way posts a
"usage disabled" report to usage-stats.ray.io; and Ray rewrites a loopback address (``127.0.0.1``) to the
host's routable address, found by a socket "connected" to 8.8.8.8. :func:`on_this_machine` turns each of these
off for the Ray processes started inside it (they inherit the environment): every Ray instance flythrough
starts, and the clusters its tests build, talk to loopback only.
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import shutil
import signal
import site
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType

from flythrough.errors import InputError, RenderError

INSTALL_HINT = "pip install 'flythrough[ray]'"
#: Seconds to wait for a cluster address to answer before it is an input error.
CONNECT_TIMEOUT = 10.0
#: Sessions Ray Client is asked for before the run gives up (see :func:`_init_client`).
CLIENT_TRIES = 3
#: What Ray's dashboard reads to learn the cloud provider instead of asking metadata endpoints.
BOOTSTRAP_CONFIG = "ray_bootstrap_config.yaml"


def import_ray() -> ModuleType:
    """The ray module, or an InputError that says how to install it."""
    try:
        import ray
    except ImportError:
        raise InputError(f"--executor ray needs Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


def _ray_address_file() -> Path:
    """Where ``ray start`` records the cluster it started (Ray's own rule: RAY_TMPDIR, TMPDIR, /tmp)."""
    base = os.environ.get("RAY_TMPDIR") or os.environ.get("TMPDIR") or "/tmp"
    return Path(base) / "ray" / "ray_current_cluster"


def resolve_address(address: str) -> tuple[str | None, str]:
    """The cluster address to join and where it came from; (None, why) when "auto" finds no cluster.

    "auto" is RAY_ADDRESS, else the cluster the last ``ray start`` on this machine recorded. Ray would also
    join any GCS process it finds running; flythrough does not (a stranger's instance is not "the" cluster).
    """
    if address != "auto":
        return address, "--address"
    if os.environ.get("RAY_ADDRESS"):
        return os.environ["RAY_ADDRESS"], "RAY_ADDRESS"
    recorded = _ray_address_file()
    with contextlib.suppress(OSError, UnicodeDecodeError):
        found = recorded.read_text().strip()
        if found:
            return found, str(recorded)
    return None, "no cluster found"


def _host_port(address: str, source: str) -> tuple[str, int]:
    """HOST and PORT of "HOST:PORT" or "ray://HOST:PORT" (IPv6 in brackets)."""
    rest = address.removeprefix("ray://")
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"{address} ({source}): expected HOST:PORT or ray://HOST:PORT")
    return host, int(port)


def is_loopback(host: str) -> bool:
    """Whether `host` names this machine's loopback interface."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _wait_for_answer(address: str, source: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Return once something accepts a TCP connection at `address`; an InputError after `timeout` s.

    Ray itself retries a dead address for minutes while it prints warnings; a cluster that is just starting
    gets the same `timeout` here.
    """
    host, port = _host_port(address, source)
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            with socket.create_connection((host, port), timeout=max(0.1, min(left, 2.0))):
                return
        except OSError:
            if left <= 0:
                raise InputError(f"no Ray cluster answers at {address} ({source}) after {timeout:g} s: start one "
                                 "(ray start --head) or give --address HOST:6379 or ray://HOST:10001") from None
            time.sleep(min(0.5, max(left, 0)))


def _state_dir() -> Path:
    """A private directory of this user for the bootstrap config (Ray's temp root, like Ray's own files)."""
    base = Path(os.environ.get("RAY_TMPDIR") or tempfile.gettempdir()) / f"flythrough-ray-{os.getuid()}"
    base.mkdir(mode=0o700, exist_ok=True)
    if base.is_symlink() or base.stat().st_uid != os.getuid():
        raise InputError(f"{base}: expected a directory of this user's (not a symlink) for Ray's bootstrap config")
    config = base / BOOTSTRAP_CONFIG
    if not config.is_file():
        partial = base / f".{BOOTSTRAP_CONFIG}.{os.getpid()}"
        partial.write_text("# written by flythrough: a local cluster, so Ray asks no cloud-metadata endpoint\n"
                           "provider:\n  type: local\n")
        partial.replace(config)
    return base


#: The environment of every Ray process started inside :func:`on_this_machine`, and why.
LOOPBACK_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",  # no usage report
    "RAY_USAGE_STATS_REPORT_URL": "http://127.0.0.1:9/",  # not even the "usage disabled" one of `ray start` heads
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",  # node address: loopback, never the 8.8.8.8 probe's routable one
}


@contextlib.contextmanager
def on_this_machine(ray: ModuleType) -> Iterator[None]:
    """Ray processes started inside keep to loopback: :data:`LOOPBACK_ENV`, and HOME a private directory holding
    a ``ray_bootstrap_config.yaml`` of a local provider, so the dashboard's usage module reads it instead of
    asking cloud-metadata endpoints (PYTHONUSERBASE keeps the user's site-packages where they were).
    The environment and Ray's already-imported switch are restored on the way out."""
    from ray._private import ray_constants

    env = dict(LOOPBACK_ENV, HOME=str(_state_dir()), PYTHONUSERBASE=os.environ.get("PYTHONUSERBASE")
               or site.getuserbase())
    saved = {name: os.environ.get(name) for name in env}
    cluster_switch = ray_constants.ENABLE_RAY_CLUSTER
    os.environ.update(env)
    ray_constants.ENABLE_RAY_CLUSTER = False  # read at import; this process imported Ray already
    try:
        yield
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = cluster_switch
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _check_client(address: str) -> None:
    if address.startswith("ray://"):
        try:
            import grpc  # noqa: F401
        except ImportError:
            raise InputError(f"--address {address}: Ray Client needs grpcio, which is not installed: "
                             f"{INSTALL_HINT} (or pip install 'ray[client]')") from None


def _init_client(ray: ModuleType, address: str, verbose: bool) -> None:
    """``ray.init`` through Ray Client, tried :data:`CLIENT_TRIES` times: Ray's client proxy forks the
    server of each new session while its gRPC threads run, and the child sometimes dies at once
    ("Starting Ray client server failed", ray-project/ray#63202, often on a loaded head)."""
    for attempt in range(1, CLIENT_TRIES + 1):
        try:
            ray.init(address=address, log_to_driver=verbose)
            return
        except ConnectionAbortedError as error:
            with contextlib.suppress(Exception):
                ray.shutdown()
            reason = str(error).strip().splitlines()[-1]
            if attempt == CLIENT_TRIES:
                raise RenderError(f"--address {address}: Ray Client's server failed to start a session on each of "
                                  f"{CLIENT_TRIES} tries, last: {reason}") from None
            print(f"render: Ray Client's server failed to start a session ({reason}); trying again",
                  file=sys.stderr)


@contextlib.contextmanager
def _signals_recorded() -> Iterator[list[int]]:
    """The SIGINTs and SIGTERMs that arrive inside, recorded even when the exception their handler raises is
    lost: Python ignores an exception raised in an at-fork callback (logging's lock release runs after every
    fork, and ``ray.init`` forks a dozen processes), and the stop would be swallowed. ``ray.init`` installs its
    own SIGTERM handler (exit 15 at once), which is recorded too; every handler is put back on the way out."""
    from ray._private import utils

    arrived: list[int] = []

    def recorded(handler: object) -> Callable[[int, object], None]:
        def record(signum: int, frame: object) -> None:
            arrived.append(signum)
            if callable(handler):
                handler(signum, frame)

        return record

    if threading.current_thread() is not threading.main_thread():
        yield arrived  # handlers run in the main thread only
        return
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    set_sigterm_handler = utils.set_sigterm_handler
    utils.set_sigterm_handler = lambda handler: set_sigterm_handler(recorded(handler))
    for sig, handler in saved.items():
        signal.signal(sig, recorded(handler))
    try:
        yield arrived
    finally:
        utils.set_sigterm_handler = set_sigterm_handler
        for sig, handler in saved.items():
            if handler is not None:
                signal.signal(sig, handler)


def connect(ray: ModuleType, address: str = "auto", *, verbose: bool = False) -> tuple[bool, bool]:
    """Join the cluster `address` resolves to, or start a local instance (usage stats off, no dashboard, on
    loopback); (this call ran ray.init, it started the instance). Nothing when Ray is initialized already.

    A SIGINT or SIGTERM during ``ray.init`` (whose own SIGTERM handler exits 15 at once, or whose forks can
    swallow the handler's exception) stops what it started and is raised again once flythrough's handlers are
    back: exit 130 or 143 with the message, as in every other phase."""
    if ray.is_initialized():
        return False, False
    found, source = resolve_address(address)
    if found is not None:
        _check_client(found)  # before any connection: a missing package is known at once
        _wait_for_answer(found, source)
    kwargs = {"include_dashboard": False, "log_to_driver": verbose, "configure_logging": verbose}
    local = found is None or is_loopback(_host_port(found, source)[0])
    with _signals_recorded() as arrived:
        try:
            with on_this_machine(ray) if local else contextlib.nullcontext():
                if found is None:
                    ray.init(address="local", num_cpus=os.cpu_count() or 1, **kwargs)
                elif found.startswith("ray://"):
                    _init_client(ray, found, verbose)
                else:
                    ray.init(address=found, **kwargs)
        except (SystemExit, KeyboardInterrupt):  # a signal's: raised again below, from plain code
            if not arrived:
                raise
    if arrived:
        with contextlib.suppress(Exception):
            ray.shutdown()
        signal.raise_signal(arrived[0])  # flythrough's handler: exit 130 or 143 with its message
        sys.exit(128 + arrived[0])  # no handler of flythrough's that raises: as Ray would, with 128 + signal
    return True, found is None


def disconnect(ray: ModuleType, *, started: bool) -> None:
    """Leave the cluster; when this run started the instance (``started``), also remove the session folder
    Ray kept its logs and sockets in (``<temp>/ray/session_...``) and the ``session_latest`` link to it, so a
    render leaves nothing behind in the system's temp folder (a joined cluster's files are its own)."""
    session = None
    if started:
        with contextlib.suppress(Exception):
            from ray._private import worker

            session = Path(worker._global_node.get_session_dir_path())
    ray.shutdown()
    if session is None or not session.name.startswith("session_"):
        return
    latest = session.parent / "session_latest"
    with contextlib.suppress(OSError):
        if latest.is_symlink() and Path(os.readlink(latest)).name == session.name:
            latest.unlink()
    shutil.rmtree(session, ignore_errors=True)


def placeable_workers(ray: ModuleType, gpus_per_worker: float) -> int:
    """How many actors of one CPU (and `gpus_per_worker` GPUs) the cluster's free resources hold now."""
    free = ray.available_resources()
    count = int(free.get("CPU", 0) + 1e-9)
    if gpus_per_worker > 0:
        count = min(count, int(free.get("GPU", 0) / gpus_per_worker + 1e-9))
    return count
