"""The Ray executor (flythrough/run/ray.py) on real Ray: a two-node cluster made the way Ray's own tests make one
(``ray.cluster_utils.Cluster``: a head and a second node, one CPU each, on 127.0.0.1), local instances that the
command line starts itself, and Ray Client. Every result must equal one local render byte for byte.

These tests talk to loopback only: every Ray process they start runs with flythrough's own settings
(:func:`flythrough.run.ray_cluster.on_this_machine`: no usage report, no cloud-metadata probe, node address 127.0.0.1)
in a private ``RAY_TMPDIR`` (so no other Ray instance on this machine is joined). Every wait is bounded, and no
test leaves a Ray process behind: each command's processes are checked gone after its test, the cluster's
after the module (skipped with a reason when Ray is not installed)."""

from __future__ import annotations

import contextlib
import functools
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from cli_helpers import cli_command, frame_bytes, reference_frames, run_cli
from render_helpers import needs_gl

from flythrough.errors import InputError, RenderError

pytestmark = [*needs_gl, pytest.mark.slow, pytest.mark.xdist_group("ray")]  # one Ray instance at a time
COUNT = 36
#: The whole shot: the node-loss test needs a render long enough for the second node's actor to start.
LONG = 180
SIZE = (160, 120)
#: Seconds any one render here may take (a hang fails its test instead of blocking the suite).
RENDER_TIMEOUT = 240.0
#: Every node of the test cluster: one CPU, on loopback.
NODE = {"num_cpus": 1, "node_ip_address": "127.0.0.1"}


def _render_args(spec: Path, out_dir: Path, *extra: str, count: int = COUNT) -> list[str]:
    return ["render", str(spec), "-o", str(out_dir), "--size", f"{SIZE[0]}x{SIZE[1]}", "--frames", f"0:{count}",
            *extra]


def _first(reference: dict[str, bytes], count: int = COUNT) -> dict[str, bytes]:
    return {name: reference[name] for name in sorted(reference)[:count]}


def _rendered(stdout: str) -> int:
    match = re.search(r"(\d+) frame\(s\) rendered", stdout)
    assert match, stdout
    return int(match[1])


def _short_temp_dir() -> str:
    """A private Ray temp dir with a short path (Ray's socket paths must stay under 108 bytes)."""
    return tempfile.mkdtemp(prefix="ray", dir="/tmp")


def _ray_processes(temp_dir: str) -> list:
    """The live processes whose environment has RAY_TMPDIR=temp_dir: Ray's, and the commands started here."""
    import psutil

    found = []
    for process in psutil.process_iter():
        try:
            if process.pid != os.getpid() and process.environ().get("RAY_TMPDIR") == temp_dir:
                found.append(process)
        except (psutil.Error, OSError):
            continue
    return found


def _assert_none_left(temp_dir: str, timeout: float = 30.0) -> None:
    """Every process of ``temp_dir`` gone within ``timeout`` s; any left is killed (by pid) and the test fails."""
    import psutil

    deadline = time.monotonic() + timeout
    while (left := _ray_processes(temp_dir)) and time.monotonic() < deadline:
        time.sleep(0.5)
    names = []
    for process in left:
        with contextlib.suppress(psutil.Error):
            names.append((process.pid, process.name()))
            process.kill()
    assert not left, f"Ray processes left behind (killed now): {names}"


@pytest.fixture(scope="module")
def ray():
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'flythrough[ray]')")
    pytest.importorskip("psutil", reason="psutil (installed with Ray) finds the processes a test leaves")
    return ray


@pytest.fixture(scope="module")
def ray_env(ray) -> Iterator[str]:
    """This module's private RAY_TMPDIR, and Ray's authentication off (throw-away loopback clusters)."""
    temp_dir = _short_temp_dir()
    saved = {name: os.environ.get(name) for name in ("RAY_TMPDIR", "RAY_AUTH_MODE", "RAY_ADDRESS")}
    os.environ.update(RAY_TMPDIR=temp_dir, RAY_AUTH_MODE="disabled")
    os.environ.pop("RAY_ADDRESS", None)
    try:
        yield temp_dir
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
        shutil.rmtree(temp_dir, ignore_errors=True)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _has_grpc() -> bool:
    try:
        import grpc  # noqa: F401
    except ImportError:
        return False
    return True


class RayCluster:
    """The module's cluster: head and second node, one CPU each, this process connected as a driver."""

    def __init__(self, ray, temp_dir: str) -> None:
        from ray import cloudpickle
        from ray.cluster_utils import Cluster

        from flythrough.run.ray_cluster import on_this_machine

        self.ray, self.temp_dir = ray, temp_dir
        self.client_port = _free_port() if _has_grpc() else None
        head = dict(NODE, include_dashboard=False)
        if self.client_port:
            head["ray_client_server_port"] = self.client_port
        with on_this_machine(ray):
            # enable_token_auth=False: Cluster would otherwise set RAY_AUTH_MODE=token in this process
            self.cluster = Cluster(initialize_head=True, head_node_args=head, enable_token_auth=False)
            self.second = self.cluster.add_node(**NODE)
            ray.init(address=self.cluster.address, log_to_driver=False, configure_logging=False)
        cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the test's actor classes travel by value

    @property
    def address(self) -> str:
        return self.cluster.address

    def replace_second(self) -> None:
        """A new second node, after a test removed it."""
        from flythrough.run.ray_cluster import on_this_machine

        with on_this_machine(self.ray):
            self.second = self.cluster.add_node(**NODE)
        self.cluster.wait_for_nodes()

    def actors(self, job_not: str | None = None) -> list[dict]:
        """The alive FrameActors of other jobs than this process's."""
        from ray._private.state import actors

        mine = self.ray.get_runtime_context().get_job_id()
        return [actor for actor in actors().values() if actor["JobID"] != mine and actor["State"] == "ALIVE"
                and "FrameActor" in actor["ActorClassName"]]

    def shutdown(self) -> None:
        self.ray.shutdown()
        self.cluster.shutdown()


@pytest.fixture(scope="module")
def cluster(ray, ray_env) -> Iterator[RayCluster]:
    made = RayCluster(ray, ray_env)
    try:
        yield made
    finally:
        made.shutdown()
        _assert_none_left(ray_env)


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory) -> dict[str, bytes]:
    """The local render of the whole shot: every test compares its frames with these."""
    out_dir = tmp_path_factory.mktemp("reference")
    return reference_frames(_render_args(spec, out_dir, count=LONG), out_dir, count=LONG, timeout=RENDER_TIMEOUT)[1]


@pytest.fixture
def command_env(ray_env) -> Iterator[dict[str, str]]:
    """The environment of a command a test starts: its own RAY_TMPDIR (a local instance it starts lives there),
    none of the HTTP proxies (flythrough sets its own); checked free of leftovers after the test."""
    temp_dir = _short_temp_dir()
    env = {name: value for name, value in os.environ.items() if "proxy" not in name.lower()}
    env.update(RAY_TMPDIR=temp_dir)
    try:
        yield env
    finally:
        _assert_none_left(temp_dir)
        shutil.rmtree(temp_dir, ignore_errors=True)


def _bounded(call: Callable[[], object], timeout: float = RENDER_TIMEOUT) -> object:
    """``call()`` in a thread, its result or its exception; a test failure if it has not returned in time."""
    outcome: dict[str, object] = {}

    def run() -> None:
        try:
            outcome["value"] = call()
        except BaseException as error:  # handed to the test
            outcome["error"] = error

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(timeout)
    assert not thread.is_alive(), f"did not return in {timeout} s"
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


def _render_with(executor, spec: Path, out_dir: Path):
    from flythrough.run.driver import RenderOptions, render_frames
    from flythrough.run.targets import Sampling, load_target

    target = load_target(str(spec), output=out_dir, sampling=Sampling(size=SIZE))
    options = RenderOptions(out_dir=out_dir, frames=f"0:{COUNT}", quiet=True, executor=executor)
    return _bounded(lambda: render_frames(target.scene, target.production, options))


# ---------------------------------------------------------------------------------------------------------------
# Without a cluster


def test_missing_ray_says_how_to_install(monkeypatch):
    from flythrough.run.ray_cluster import import_ray

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(InputError, match=r"pip install 'flythrough\[ray\]'"):
        import_ray()


def test_ray_flags_need_the_ray_executor(spec, tmp_path):
    done = run_cli(*_render_args(spec, tmp_path / "out", "--workers", "2"))
    assert done.returncode == 2
    assert "--workers only apply with --executor ray" in done.stderr


def test_ray_client_without_grpc_names_the_extra(ray, monkeypatch):
    from flythrough.run.ray_cluster import connect

    monkeypatch.setitem(sys.modules, "grpc", None)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    with pytest.raises(InputError, match=r"Ray Client needs grpcio.*pip install 'flythrough\[ray\]'"):
        connect(ray, "ray://127.0.0.1:10001")


class _FlakyClient:
    """A stand-in for the ray module whose Ray Client ``init`` fails its first `failures` calls the way Ray's
    does when its proxy loses the forked session server (ray-project/ray#63202)."""

    def __init__(self, failures: int) -> None:
        self.failures, self.calls, self.shutdowns = failures, 0, 0

    def init(self, address: str, log_to_driver: bool) -> None:
        self.calls += 1
        if self.calls <= self.failures:
            raise ConnectionAbortedError("Initialization failure from server:\nTraceback ...\nRuntimeError: "
                                         "Starting Ray client server failed.")

    def shutdown(self) -> None:
        self.shutdowns += 1


def test_ray_client_session_is_tried_again_when_its_server_dies(capsys):
    from flythrough.run.ray_cluster import CLIENT_TRIES, _init_client

    flaky = _FlakyClient(failures=CLIENT_TRIES - 1)
    _init_client(flaky, "ray://127.0.0.1:10001", verbose=False)
    assert (flaky.calls, flaky.shutdowns) == (CLIENT_TRIES, CLIENT_TRIES - 1)
    assert capsys.readouterr().err.count("trying again") == CLIENT_TRIES - 1
    broken = _FlakyClient(failures=CLIENT_TRIES)
    with pytest.raises(RenderError, match=rf"ray://127.0.0.1:10001: .* on each of {CLIENT_TRIES} tries, last: "
                                          r"RuntimeError: Starting Ray client server failed\."):
        _init_client(broken, "ray://127.0.0.1:10001", verbose=False)
    assert broken.calls == CLIENT_TRIES


class _SwallowingInit:
    """A stand-in for the ray module whose ``init`` installs Ray's SIGTERM handler (exit 15), as ``ray.init``
    does first, and then loses the SystemExit a SIGTERM raises, as Python does when it arrives in an at-fork
    callback (logging's, after each of the processes ``ray.init`` forks)."""

    def __init__(self) -> None:
        self.shutdowns = 0

    def is_initialized(self) -> bool:
        return False

    def init(self, **kwargs: object) -> None:
        from ray._private import utils

        utils.set_sigterm_handler(lambda signum, frame: sys.exit(signum))
        with contextlib.suppress(SystemExit):
            signal.raise_signal(signal.SIGTERM)

    def shutdown(self) -> None:
        self.shutdowns += 1


def test_a_sigterm_lost_inside_ray_init_still_stops_the_run(ray, monkeypatch, tmp_path):
    from flythrough.run.ray_cluster import connect

    class StoppedError(Exception):
        """What flythrough's own SIGTERM handler stands for here."""

    def stop(signum: int, frame: object) -> None:
        raise StoppedError

    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))  # no cluster recorded: a local instance is started
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    fake, previous = _SwallowingInit(), signal.signal(signal.SIGTERM, stop)
    try:
        with pytest.raises(StoppedError):
            connect(fake, "auto")
        assert signal.getsignal(signal.SIGTERM) is stop  # flythrough's handler back, not Ray's
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert fake.shutdowns == 1


def test_auto_finds_ray_address_then_the_last_ray_start(monkeypatch, tmp_path):
    from flythrough.run.ray_cluster import resolve_address

    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert resolve_address("auto") == (None, "no cluster found")
    (tmp_path / "ray").mkdir()
    (tmp_path / "ray" / "ray_current_cluster").write_text("127.0.0.1:6380\n")
    assert resolve_address("auto")[0] == "127.0.0.1:6380"
    monkeypatch.setenv("RAY_ADDRESS", "ray://127.0.0.1:10001")
    assert resolve_address("auto") == ("ray://127.0.0.1:10001", "RAY_ADDRESS")
    assert resolve_address("127.0.0.1:6379") == ("127.0.0.1:6379", "--address")


@pytest.mark.parametrize("address", ["127.0.0.1:{port}", "ray://127.0.0.1:{port}"])
def test_an_address_where_nothing_answers_is_an_input_error(ray, ray_env, spec, tmp_path, command_env, monkeypatch,
                                                            address):
    """Given up after 10 s (Ray alone retries for minutes), timed in this process so that the command's own
    start on a loaded machine does not count; the command line exits 2 with the address, and writes nothing."""
    from flythrough.run.ray_cluster import connect

    address = address.format(port=_free_port())  # closed again: nothing listens there
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    start = time.monotonic()
    with pytest.raises(InputError, match=rf"no Ray cluster answers at {re.escape(address)} \(--address\) after 10 s"):
        _bounded(lambda: connect(ray, address), timeout=30)
    assert 10.0 <= time.monotonic() - start <= 12.0
    done = run_cli(*_render_args(spec, tmp_path / "out", "--executor", "ray", "--address", address), timeout=90,
                   env=command_env)
    assert done.returncode == 2, done.stderr
    assert f"no Ray cluster answers at {address} (--address)" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not list((tmp_path / "out").glob("frame_*.png"))


# ---------------------------------------------------------------------------------------------------------------
# On the cluster, this process as the driver


def test_the_cluster_keeps_to_loopback(cluster):
    nodes = [node for node in cluster.ray.nodes() if node["Alive"]]
    assert len(nodes) == 2
    assert {node["NodeManagerAddress"] for node in nodes} == {"127.0.0.1"}
    assert cluster.address.startswith("127.0.0.1:")


def test_every_process_of_the_cluster_runs_with_the_loopback_settings(cluster):
    """Ray's effective settings, read from the environment of each of the cluster's processes (both raylets, the
    GCS, the workers): usage stats off, the "usage disabled" report aimed at loopback, a HOME whose
    ray_bootstrap_config.yaml names a local provider (so the usage module asks no cloud-metadata endpoint), the
    routable-address look-up off; and no dashboard, only the usage module's API server, on loopback."""
    import urllib.parse

    import psutil
    import yaml

    from flythrough.run.ray_cluster import is_loopback

    processes = _ray_processes(cluster.temp_dir)
    names, commands = [], []
    for process in processes:
        with contextlib.suppress(psutil.Error):
            env, name, command = process.environ(), process.name(), " ".join(process.cmdline())
            names.append(name)
            commands.append(command)
            assert env.get("RAY_USAGE_STATS_ENABLED") == "0", (name, command)
            assert env.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER") == "0", (name, command)
            assert is_loopback(urllib.parse.urlsplit(env["RAY_USAGE_STATS_REPORT_URL"]).hostname), (name, command)
            config = yaml.safe_load((Path(env["HOME"]) / "ray_bootstrap_config.yaml").read_text())
            assert config["provider"]["type"] == "local", (name, command)
    assert names.count("raylet") == 2 and names.count("gcs_server") == 1, names
    # include_dashboard=False: Ray still starts its API server on the head, for the usage module alone
    dashboards = [command.split() for command in commands if "dashboard/dashboard.py" in command]
    assert len(dashboards) <= 1, dashboards
    for command in dashboards:
        assert {"--modules-to-load=UsageStatsHead", "--disable-frontend", "--host=127.0.0.1"} <= set(command), command


def test_ray_render_equals_a_local_render_with_actors_on_both_nodes(cluster, spec, reference, tmp_path):
    from flythrough.run.ray import FrameActor, RayExecutor, RayOptions

    class Where(FrameActor):
        """Says on which node each actor started and each frame was rendered (node ids, in files of the
        test); renders only once actors on two nodes have started (frames go to started actors only, and a
        fast first actor could render all of them while the other starts), or after 120 s."""

        log: Path

        def start(self, job_box):
            where = super().start(job_box)
            with open(self.log.with_suffix(".started"), "a") as log:
                log.write(where[0] + "\n")
            return where

        def render(self, index):
            import ray

            started, deadline = self.log.with_suffix(".started"), time.monotonic() + 120
            while len(set(started.read_text().split())) < 2 and time.monotonic() < deadline:
                time.sleep(0.05)
            with open(self.log, "a") as log:
                log.write(ray.get_runtime_context().get_node_id() + "\n")
            return super().render(index)

    Where.log = tmp_path / "nodes.log"
    result = _render_with(RayExecutor(RayOptions(workers=2), actor=Where), spec, tmp_path / "out")
    assert sorted(result.rendered) == list(range(COUNT))
    assert frame_bytes(tmp_path / "out") == _first(reference)
    assert len(set(Where.log.read_text().split())) == 2  # both nodes rendered


@pytest.mark.parametrize("lens", ["equirectangular", "fisheye"])
def test_a_ray_render_of_a_panorama_equals_a_local_one(cluster, tmp_path, lens):
    """The lens travels with the job: each actor builds the frame's plan and resamples as this process does."""
    import numpy as np
    from PIL import Image
    from render_helpers import render_poses

    from flythrough.animation.lens import Lens
    from flythrough.run.ray import RayExecutor, RayOptions
    from flythrough.scene.scene import load_scene

    scene = load_scene(None, "shapes")
    poses = np.repeat(np.eye(4)[None], 3, axis=0)
    poses[:, :3, 3] = [[0.0, 1.0, 4.0 + 0.5 * i] for i in range(3)]
    frames = {}
    for name, executor in (("local", None), ("ray", RayExecutor(RayOptions(workers=2)))):
        _bounded(functools.partial(render_poses, scene, poses, 90.0, width=64, height=32, out_dir=tmp_path / name,
                                   quiet=True, lens=Lens(lens), executor=executor))
        frames[name] = frame_bytes(tmp_path / name)
    assert len(frames["local"]) == 3 and frames["ray"] == frames["local"]
    with Image.open(tmp_path / "ray" / "frame_000000.png") as image:
        assert np.asarray(image).std() > 10  # the shapes, not a blank frame


def test_a_ray_render_with_a_look_equals_a_local_one(cluster, tmp_path):
    """The look's post pass runs in each actor's own context (eye-dome, the environment behind, the tone curve
    after four supersamples' average): the same bytes as this process's."""
    import numpy as np
    from render_helpers import look_at, render_poses

    from flythrough.run.ray import RayExecutor, RayOptions
    from flythrough.scene.scene import load_scene
    from flythrough.spec.look import Look

    look = Look(preset="outdoor", eye_dome=True, environment="studio", background="environment")
    scene = load_scene(None, "shapes", look=look)
    poses = np.stack([look_at(np.array([3.0 - i, 2.0, 4.0]), np.array([0.0, 0.5, 0.0])) for i in range(3)])
    frames = {}
    for name, executor in (("local", None), ("ray", RayExecutor(RayOptions(workers=2)))):
        _bounded(functools.partial(render_poses, scene, poses, 50.0, width=64, height=48, out_dir=tmp_path / name,
                                   quiet=True, ssaa=2, executor=executor))
        frames[name] = frame_bytes(tmp_path / name)
    assert len(frames["local"]) == 3 and frames["ray"] == frames["local"]


def test_a_killed_ray_actor_is_replaced(cluster, spec, reference, tmp_path):
    from flythrough.run.ray import FrameActor, RayExecutor, RayOptions

    class DiesOnce(FrameActor):
        """Kills its own process (SIGKILL) the first time it is handed frame 5."""

        marker: Path

        def render(self, index):
            if index == 5 and not self.marker.exists():
                self.marker.write_text(str(os.getpid()))
                os.kill(os.getpid(), signal.SIGKILL)
            return super().render(index)

    DiesOnce.marker = tmp_path / "killed"
    result = _render_with(RayExecutor(RayOptions(workers=2), actor=DiesOnce), spec, tmp_path / "out")
    assert DiesOnce.marker.exists()  # an actor really died
    assert sorted(result.rendered) == list(range(COUNT))  # every frame written exactly once
    assert frame_bytes(tmp_path / "out") == _first(reference)


def test_a_frame_that_always_fails_is_reported_by_index(cluster, spec, reference, tmp_path):
    from flythrough.run.ray import FrameActor, RayExecutor, RayOptions

    class AlwaysFailsOn3(FrameActor):
        def render(self, index):
            if index == 3:
                raise ValueError("frame 3 cannot be drawn")
            return super().render(index)

    with pytest.raises(RenderError, match=r"1 frame\(s\) failed on 3 tries each: 3;"):
        _render_with(RayExecutor(RayOptions(workers=2), actor=AlwaysFailsOn3), spec, tmp_path / "out")
    written = frame_bytes(tmp_path / "out")
    assert sorted(written) == sorted(name for name in _first(reference) if name != "frame_000003.png")
    assert all(written[name] == reference[name] for name in written)


# ---------------------------------------------------------------------------------------------------------------
# On the cluster, the command line as the driver


def _start(spec: Path, out_dir: Path, env: dict, *extra: str, count: int = COUNT) -> subprocess.Popen:
    command = cli_command(*_render_args(spec, out_dir, "--executor", "ray", *extra, count=count))
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(condition: Callable[[], bool], child: subprocess.Popen, what: str, timeout: float = 180.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert child.poll() is None, f"the render ended before {what}: {child.communicate()}"
        assert time.monotonic() < deadline, f"no {what} in {timeout} s"
        time.sleep(0.02)


def test_losing_a_node_mid_render_ends_the_run_at_its_last_frame(cluster, spec, reference, tmp_path, command_env):
    """The second node is killed (every process of it) while its actor renders a frame: that frame is requeued
    at once, the head's actor renders the rest, and the driver exits 0 right after the last frame, although
    the lost actor's restart can never be placed (its node's CPU is gone, the head's is held)."""
    import psutil

    out_dir = tmp_path / "out"
    child = _start(spec, out_dir, command_env, "--address", cluster.address, "--workers", "2", count=LONG)
    node, removed = cluster.second.node_id, False

    def rendering_on_the_second_node() -> bool:
        """An actor of the render on the second node is in a render call (Ray names its process after it)."""
        for actor in cluster.actors():
            if actor["Address"]["NodeID"] == node:
                with contextlib.suppress(psutil.Error):
                    return "FrameActor.render" in " ".join(psutil.Process(actor["Pid"]).cmdline())
        return False

    try:
        _wait_for(rendering_on_the_second_node, child, "frame on the second node")
        cluster.cluster.remove_node(cluster.second, allow_graceful=False)
        removed = True
        out, err = child.communicate(timeout=RENDER_TIMEOUT)
        ended = time.time()
    finally:
        if child.poll() is None:
            child.kill()
        if removed:
            cluster.replace_second()
    assert child.returncode == 0, err
    assert _rendered(out) == LONG  # every frame once
    assert frame_bytes(out_dir) == reference
    last = max(path.stat().st_mtime for path in out_dir.glob("frame_*.png"))
    assert ended - last < 30.0
    lost = [line for line in err.splitlines() if "lost" in line]
    assert len(lost) == 1 and re.fullmatch(rf"render: Ray actor \d on node 127\.0\.0\.1 \({node[:8]}\) lost "
                                           r"\(\w+\): frame \d+ requeued", lost[0]), err
    assert "Raylet" not in out + err and "Traceback" not in err  # no log dump of the lost node


def test_more_workers_than_cpus_finishes(cluster, spec, reference, tmp_path, command_env):
    done = subprocess.run(cli_command(*_render_args(spec, tmp_path / "out", "--executor", "ray", "--address",
                                                    cluster.address, "--workers", "3", count=12)),
                          capture_output=True, text=True, env=command_env, timeout=RENDER_TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert "--workers 3, but the Ray cluster has 2 free CPU(s): 1 actor(s) wait to be placed" in done.stderr
    assert frame_bytes(tmp_path / "out") == _first(reference, 12)
    assert "constructor arguments" not in done.stderr and "Traceback" not in done.stderr


def test_a_shared_cluster_gets_one_actor_per_free_cpu(cluster, spec, reference, tmp_path, command_env):
    """Another job holds one of the two CPUs: the default is one actor, and the run ends without it."""
    ray = cluster.ray

    @ray.remote(num_cpus=1)
    class Holder:
        def ready(self) -> bool:
            return True

    holder = Holder.remote()
    try:
        assert ray.get(holder.ready.remote(), timeout=120)
        done = subprocess.run(cli_command(*_render_args(spec, tmp_path / "out", "--executor", "ray", "--address",
                                                        cluster.address, count=12)),
                              capture_output=True, text=True, env=command_env, timeout=RENDER_TIMEOUT)
    finally:
        ray.kill(holder)
    assert done.returncode == 0, done.stderr
    assert "wait to be placed" not in done.stderr, done.stderr  # one actor, placed at once
    assert frame_bytes(tmp_path / "out") == _first(reference, 12)


@pytest.mark.skipif(not _has_grpc(), reason="Ray Client needs grpcio (pip install 'flythrough[ray]')")
def test_ray_client_render_equals_a_local_render(cluster, spec, reference, tmp_path, command_env):
    address = f"ray://127.0.0.1:{cluster.client_port}"
    done = subprocess.run(cli_command(*_render_args(spec, tmp_path / "out", "--executor", "ray", "--address",
                                                    address, "--workers", "2")),
                          capture_output=True, text=True, env=command_env, timeout=RENDER_TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert frame_bytes(tmp_path / "out") == _first(reference)


def _stop_with_sigterm(child: subprocess.Popen, condition: Callable[[], bool], what: str) -> None:
    """SIGTERM to `child` once `condition` holds; it must exit 143 with flythrough's message, no traceback."""
    try:
        _wait_for(condition, child, what)
        child.send_signal(signal.SIGTERM)
        _, err = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 143, err
    assert "interrupted (SIGTERM)" in err and "Traceback" not in err


@pytest.mark.parametrize("phase", ["starting", "rendering"])
def test_sigterm_while_ray_waits_exits_143(cluster, spec, tmp_path, command_env, phase):
    """SIGTERM while the driver waits in ray.wait, for its actors to start or for frames: exit 143 with
    flythrough's message (Ray turns the handler's exception into a plain KeyboardInterrupt), the frames
    written so far whole."""
    from flythrough.output.files import png_complete

    out_dir = tmp_path / "out"
    child = _start(spec, out_dir, command_env, "--address", cluster.address, "--workers", "2", "--quiet",
                   count=180)
    if phase == "starting":
        _stop_with_sigterm(child, lambda: bool(cluster.actors()), "actor")
    else:
        _stop_with_sigterm(child, lambda: len(list(out_dir.glob("frame_*.png"))) >= 3, "third frame")
    frames = sorted(out_dir.glob("frame_*.png"))
    assert len(frames) < 180 and all(png_complete(path, *SIZE) for path in frames)


# ---------------------------------------------------------------------------------------------------------------
# A local instance the command line starts itself


def _children_named(pid: int, name: str) -> bool:
    import psutil

    try:
        return any(name in child.name() for child in psutil.Process(pid).children(recursive=True))
    except psutil.Error:
        return False


def test_sigterm_while_ray_starts_exits_143(ray_env, spec, tmp_path, command_env):
    """SIGTERM while ray.init starts a local instance (its GCS is up): exit 143 with the message, not Ray's own
    handler's silent exit 15, and nothing of the instance left (checked by the fixture)."""
    child = _start(spec, tmp_path / "out", command_env, "--quiet")
    _stop_with_sigterm(child, lambda: _children_named(child.pid, "gcs_server"), "GCS")


def test_a_local_instance_leaves_no_session_folder_behind(ray_env, spec, reference, tmp_path, command_env):
    """The instance the command line starts keeps its logs and sockets in a session folder under Ray's temp root
    (RAY_TMPDIR here); the run removes it, and the session_latest link, when it ends."""
    done = run_cli(*_render_args(spec, tmp_path / "out", "--executor", "ray", "--quiet", count=6), env=command_env,
                   timeout=RENDER_TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert frame_bytes(tmp_path / "out") == _first(reference, 6)
    _assert_none_left(command_env["RAY_TMPDIR"])
    left = [p.name for p in Path(command_env["RAY_TMPDIR"]).rglob("session_*")]
    assert left == [], f"left in Ray's temp root: {left}"


_ADDRESS = re.compile(r'inet_addr\("([^"]+)"\)|inet_pton\(AF_INET6, "([^"]+)"')


def _outside_loopback(trace: str) -> list[str]:
    """The syscalls of an strace log that address a socket outside the loopback range."""
    import ipaddress

    found = []
    for line in trace.splitlines():
        for match in _ADDRESS.finditer(line):
            address = ipaddress.ip_address(match[1] or match[2])
            mapped = getattr(address, "ipv4_mapped", None)
            if not (mapped or address).is_loopback and not (mapped or address).is_unspecified:
                found.append(line.strip())
    return found


def test_the_trace_check_finds_what_leaves_loopback():
    """The check of the next test on lines as strace 6 prints them: a metadata probe, a DNS query and an IPv6
    connection are found; loopback (also IPv4-mapped), the unspecified address and Unix sockets are not."""
    trace = "\n".join([
        '12 connect(5, {sa_family=AF_INET, sin_port=htons(80), sin_addr=inet_addr("169.254.169.254")}, 16) = -1',
        '13 sendto(6, "\\x12\\x34", 40, MSG_NOSIGNAL, {sa_family=AF_INET, sin_port=htons(53), '
        'sin_addr=inet_addr("10.1.2.3")}, 16) = 40',
        '14 connect(7, {sa_family=AF_INET6, sin6_port=htons(443), sin6_flowinfo=htonl(0), '
        'inet_pton(AF_INET6, "2001:db8::1", &sin6_addr), sin6_scope_id=0}, 28) = -1',
        '15 connect(8, {sa_family=AF_INET, sin_port=htons(6379), sin_addr=inet_addr("127.0.0.1")}, 16) = 0',
        '16 connect(9, {sa_family=AF_INET6, sin6_port=htons(6379), sin6_flowinfo=htonl(0), '
        'inet_pton(AF_INET6, "::ffff:127.0.0.1", &sin6_addr), sin6_scope_id=0}, 28) = 0',
        '17 connect(10, {sa_family=AF_INET, sin_port=htons(0), sin_addr=inet_addr("0.0.0.0")}, 16) = 0',
        '18 connect(11, {sa_family=AF_UNIX, sun_path="/tmp/ray/session/sockets/raylet"}, 110) = 0',
    ])
    assert [line.split()[0] for line in _outside_loopback(trace)] == ["12", "13", "14"]


@pytest.mark.skipif(not (shutil.which("strace") and shutil.which("unshare") and shutil.which("ip")),
                    reason="needs strace, unshare and ip (a network namespace of its own)")
def test_a_local_render_opens_no_socket_beyond_loopback(ray_env, spec, reference, tmp_path, command_env):
    """The command line starts its own Ray instance (--address auto, no cluster) under strace, in a network
    namespace of its own that has a routable-looking address and a default route but no way out: every
    connect and send of every process of it goes to loopback (no usage report, no cloud-metadata probe, no
    look-up of the host's routable address), and the frames equal a local render."""
    trace = tmp_path / "trace"
    setup = "ip link set lo up && ip addr add 192.0.2.1/32 dev lo && ip route add default dev lo"
    command = " ".join(f"'{part}'" for part in cli_command(*_render_args(
        spec, tmp_path / "out", "--executor", "ray", "--workers", "2", "--quiet", count=12)))
    script = f"{setup} && exec strace -f --seccomp-bpf -qq -e trace=connect,sendto,sendmsg -o '{trace}' {command}"
    if subprocess.run(["unshare", "-n", "true"], capture_output=True, timeout=30).returncode != 0:
        pytest.skip("cannot make a network namespace here (unshare -n needs root)")
    done = subprocess.run(["unshare", "-n", "sh", "-c", script], capture_output=True, text=True, env=command_env,
                          timeout=RENDER_TIMEOUT * 2)
    assert done.returncode == 0, done.stderr
    assert frame_bytes(tmp_path / "out") == _first(reference, 12)
    text = trace.read_text()
    assert "127.0.0.1" in text  # the trace saw Ray's own loopback traffic
    assert _outside_loopback(text) == []
