"""Hardening, round two: everything flythrough reads from a directory someone else may have written is
untrusted input, and a native library never sees input that was not validated first.

One case per class of the second probe: writes through a symlink (``import -o``), state and frame reads that
followed links, blocked on FIFOs or grew with a sparse file's apparent size, claims that waited forever, the
draft cache trusted by name, meshes and point-cloud headers that crashed or exhausted native code, textures
that blocked or took GBs. Every case is bounded: in-process reads by an alarm (a hang is a failure naming the
case), memory by ``RLIMIT_AS`` in a fresh interpreter, native crashes by running the reader in a subprocess.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import struct
import subprocess
import sys
import textwrap
import threading
import time
import warnings
import zipfile
from pathlib import Path

import capture_helpers as C
import numpy as np
import pytest
import trimesh
from cli_helpers import run_cli
from factory import init_spec
from PIL import Image
from sandbox import clean_error, outside, snapshot

from flythrough.errors import InputError, SceneError, SceneWarning
from flythrough.output.files import npy_complete, png_complete
from flythrough.output.manifest import recorded_checksums
from flythrough.run.claims import FrameClaims, claimed_batches, process_start
from flythrough.safeio import open_regular, read_regular
from flythrough.scene import decimate as decimate_module
from flythrough.scene.load import scene_bounds, scene_meshes

#: Apparent size of the sparse files (no disk is used): far more than any limit or than memory allows.
SPARSE = 6 * 2**30


@contextlib.contextmanager
def deadline(seconds: float, what: str):
    """Fail with ``what`` when the block takes longer (a SIGALRM interrupts a blocking open or read)."""
    def expired(signum, frame):
        raise TimeoutError(f"{what}: still blocked after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _sparse(path: Path, head: bytes = b"", size: int = SPARSE) -> Path:
    with open(path, "wb") as handle:
        handle.write(head)
        handle.truncate(size)
    return path


def _plant(path: Path, kind: str) -> Path:
    """A hostile thing at ``path``: a symlink to /dev/zero, a FIFO, a directory, or a sparse 6 GB file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "link to /dev/zero":
        path.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    else:
        _sparse(path)
    return path


PLANTS = ["link to /dev/zero", "fifo", "directory", "sparse 6 GB"]


def _limited(code: str, *, memory: int = 1536 * 2**20, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter under an address-space limit of ``memory`` bytes (``ulimit -v``)."""
    prelude = f"import resource; resource.setrlimit(resource.RLIMIT_AS, ({memory}, {memory}))\n"
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout)


# --- the one reader -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", PLANTS)
def test_the_untrusted_reader_refuses_without_blocking_or_reading(tmp_path, kind):
    path = _plant(tmp_path / "state.json", kind)
    expected = "too large" if kind.startswith("sparse") else "symbolic link" if kind.startswith("link") \
        else "not a regular file"
    with deadline(10, kind), pytest.raises(InputError, match=expected):
        read_regular(path, "state", limit=2**20)
    with pytest.raises(FileNotFoundError):
        read_regular(tmp_path / "absent", "state", limit=10)
    (tmp_path / "fine").write_bytes(b"12345")
    assert read_regular(tmp_path / "fine", limit=5) == b"12345"
    with open_regular(tmp_path / "fine", limit=5) as handle:
        assert handle.read() == b"12345"


# --- 1. writes through a symlink ---------------------------------------------------------------------------


@pytest.mark.parametrize("overwrite", [True, False], ids=["to a file, with --overwrite", "dangling"])
def test_import_never_writes_through_a_symlink(tmp_path, overwrite):
    cameras = C.write_transforms(tmp_path / "transforms.json", C.capture(12))
    victim = tmp_path / "victim.txt"
    if overwrite:
        victim.write_text("precious")
    link = tmp_path / "shot.toml"
    link.symlink_to(victim)
    before = snapshot(tmp_path)
    result = run_cli("import", cameras, "-o", link, "--builtin", "shapes", *(["--overwrite"] if overwrite else []))
    clean_error(result, 2, "symbolic link")
    assert snapshot(tmp_path) == before
    assert not overwrite or victim.read_text() == "precious"
    assert overwrite or not victim.exists()


# --- 2. reads that follow links, block or exhaust memory ----------------------------------------------------


@pytest.mark.parametrize("kind", PLANTS)
def test_the_dataset_state_is_read_as_untrusted_input(tmp_path, kind):
    from flythrough.output.directory import RenderDirectory
    from flythrough.run.dataset import _read_state

    _plant(tmp_path / ".flythrough" / "dataset.json", kind)
    with deadline(10, kind), pytest.raises(InputError, match=r"dataset state .*dataset\.json"):
        _read_state(RenderDirectory(tmp_path))


@pytest.mark.parametrize("kind", PLANTS)
def test_a_pass_file_that_is_not_a_whole_npy_is_not_complete(tmp_path, kind):
    path = _plant(tmp_path / "normals" / "frame_00000.npy", kind)
    with deadline(10, kind):
        assert not npy_complete(path, (24, 32))
    whole = tmp_path / "whole.npy"
    np.save(whole, np.zeros((24, 32, 3), np.float32))
    assert npy_complete(whole, (24, 32))
    whole.write_bytes(whole.read_bytes()[:-1])  # cut short: the header promises more
    assert not npy_complete(whole, (24, 32))


def test_a_sparse_progress_log_is_refused_in_bounded_memory(tmp_path):
    (tmp_path / ".flythrough").mkdir()
    _sparse(tmp_path / ".flythrough" / "progress-all.jsonl")
    result = _limited(f"""
        from flythrough.errors import InputError
        from flythrough.output.manifest import recorded_checksums
        try:
            recorded_checksums({str(tmp_path)!r}, "a" * 64)
        except InputError as error:
            print("refused:", error)
        """)
    assert result.returncode == 0 and "refused:" in result.stdout and "too large" in result.stdout, result.stderr
    os.mkfifo(tmp_path / ".flythrough" / "progress-0-of-2.jsonl")  # and a FIFO is never opened
    (tmp_path / ".flythrough" / "progress-all.jsonl").unlink()
    with deadline(10, "a FIFO as a progress log"):
        assert recorded_checksums(tmp_path, "a" * 64) == {}


def test_a_sparse_frame_is_not_read_whole_by_resume(tmp_path):
    frame = tmp_path / "frame_000000.png"
    Image.new("RGB", (16, 16)).save(frame)
    _sparse(frame, frame.read_bytes())
    result = _limited(f"""
        from flythrough.output.files import png_complete, sha256_file
        print(png_complete({str(frame)!r}, 16, 16), sha256_file({str(frame)!r}, 2**20))
        """)
    assert result.returncode == 0 and result.stdout.split() == ["False", "None"], result.stderr[-2000:]
    with deadline(10, "a FIFO as a frame"):
        os.mkfifo(tmp_path / "fifo.png")
        assert not png_complete(tmp_path / "fifo.png", 16, 16)


def _png_with_huge_chunk(path: Path) -> Path:
    """A 16x16 PNG whose first chunk after IHDR declares 2 GB of text (a sparse file holds them): Pillow reads a
    chunk whole while it opens the image."""
    Image.new("RGB", (16, 16)).save(path)
    data = path.read_bytes()
    ihdr_end = 8 + 8 + 13 + 4
    length = 2**31 - 1
    _sparse(path, data[:ihdr_end] + struct.pack(">I", length) + b"tEXt", size=ihdr_end + 8 + length + 64)
    return path


@pytest.mark.parametrize("command", ["video", "sheet"])
def test_a_frame_larger_than_its_size_allows_is_a_clean_error_in_bounded_memory(tmp_path, command):
    frames = tmp_path / "frames"
    frames.mkdir()
    Image.new("RGB", (16, 16)).save(frames / "frame_000000.png")
    _png_with_huge_chunk(frames / "frame_000001.png")
    output = tmp_path / ("v.mp4" if command == "video" else "s.png")
    result = _limited(f"""
        import sys
        from flythrough.cli import main
        sys.exit(main([{command!r}, {str(frames)!r}, "-o", {str(output)!r}]))
        """, memory=1024 * 2**20)
    clean_error(result, 2, "frame_000001.png", "too large")
    assert not output.exists()


# --- 4. claims that wait forever -----------------------------------------------------------------------------


def test_a_claim_naming_a_live_pid_without_its_start_time_is_stale(tmp_path):
    with FrameClaims(tmp_path) as claims:
        path = tmp_path / "claims" / "3.claim"
        path.write_text(json.dumps({"host": claims.host, "pid": 1, "time": time.time()}))  # pid 1 lives
        assert claims.stale(3) and claims.acquire(3)


def test_a_claim_of_a_reused_pid_is_stale_and_ones_own_live_claim_is_not(tmp_path):
    with FrameClaims(tmp_path) as claims:
        path = tmp_path / "claims" / "4.claim"
        path.write_text(json.dumps({"host": claims.host, "pid": os.getpid(), "start": "1", "boot": claims.boot}))
        assert claims.stale(4)  # this very pid, but another process's start: a restart in place
        assert claims.acquire(4)
        assert not claims.stale(4)  # now it is this process's own
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
        try:
            path = tmp_path / "claims" / "5.claim"
            path.write_text(json.dumps({"host": claims.host, "pid": child.pid, "start": process_start(child.pid),
                                        "boot": claims.boot}))
            assert not claims.stale(5)  # a live claimant of this host, refreshed
        finally:
            child.kill()
            child.wait()
        assert claims.stale(5)


def test_a_claim_from_the_future_goes_stale_on_this_processs_clock(tmp_path):
    with FrameClaims(tmp_path, stale_after=0.5) as claims:
        path = tmp_path / "claims" / "1.claim"
        path.write_text(json.dumps({"host": "elsewhere", "pid": 7, "start": "1"}))
        future = time.time() + 10 * 365 * 86400
        os.utime(path, (future, future))
        assert not claims.acquire(1)  # first seen now
        time.sleep(0.7)
        assert claims.acquire(1)  # its mtime never changed while watched


@pytest.mark.parametrize("kind", ["fifo", "directory", "link to /dev/zero"])
def test_a_claim_that_is_not_a_regular_file_is_an_error_naming_it(tmp_path, kind):
    with FrameClaims(tmp_path) as claims:
        _plant(tmp_path / "claims" / "2.claim", kind)
        with deadline(10, kind), pytest.raises(InputError, match=r"frame claim .*2\.claim"):
            claims.acquire(2)


def test_a_waiting_claimant_says_what_it_waits_for(tmp_path):
    notes = []
    with FrameClaims(tmp_path) as claims:
        path = tmp_path / "claims" / "0.claim"
        path.write_text(json.dumps({"host": "elsewhere", "pid": 7, "start": "1"}))
        finished = []

        def finish():  # the other process finishes the frame meanwhile
            finished.append(True)
            path.unlink()

        timer = threading.Timer(0.6, finish)
        timer.start()
        batches = claimed_batches([0], claims, done=lambda index: bool(finished), poll=0.05, report=notes.append,
                                  note_every=0.1)
        with deadline(20, "waiting for a claim"):
            assert [list(batch) for batch in batches] == [[]]
        timer.join()
    assert notes and "waiting" in notes[0] and "0 (host elsewhere, pid 7)" in notes[0], notes


# --- 5. the decimation cache ---------------------------------------------------------------------------------


def _scan() -> trimesh.Scene:
    sphere = trimesh.creation.icosphere(subdivisions=4)  # 5120 triangles
    return trimesh.Scene({"scan": sphere})


def _decimate(cache: Path) -> tuple[dict, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with deadline(60, "decimation"):
            result = decimate_module.decimate(_scan(), max_triangles=1000, content="c" * 64, cache_dir=cache,
                                              name="scan")
    return result, [str(w.message) for w in caught if issubclass(w.category, SceneWarning)]


def _rewrite_cache(path: Path, change) -> None:
    """Load a cache, let ``change`` edit its arrays (a dict), write it back as numpy writes it."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    path.unlink()
    np.savez(path, **arrays)


def _with_digest(arrays: dict) -> None:
    """Recompute the stored digest, as a writer who knows the format would (only the range checks remain)."""
    meta = json.loads(str(arrays["meta"]))
    results = {name: {k.split("/", 1)[1]: arrays[k] for k in arrays if k.startswith(f"{i}/")}
               for i, name in enumerate(meta["names"])}
    meta["digest"] = decimate_module._digest(meta["key"], results)
    arrays["meta"] = np.array(json.dumps(meta))


def _far(arrays):
    arrays["0/vertices"] = arrays["0/vertices"] + 1e3  # another mesh entirely
    _with_digest(arrays)


def _nan(arrays):
    arrays["0/vertices"][0] = np.nan
    _with_digest(arrays)


def _index(arrays):
    arrays["0/faces"][0, 0] = 10**6
    _with_digest(arrays)


def _shape(arrays):
    arrays["0/vertices"] = arrays["0/vertices"][:, :2].copy()
    _with_digest(arrays)


def _nudged(arrays):
    arrays["0/vertices"][0] += 0.01  # inside the bounds, but not what was stored


CACHE_CASES = {
    "another mesh entirely": (_far, "outside the bounds"),
    "NaN vertices": (_nan, "non-finite"),
    "a face index out of range": (_index, "face indices"),
    "the wrong shape": (_shape, "expected 3 columns"),
    "content not matching its digest": (_nudged, "digest"),
}


@pytest.mark.parametrize("case", list(CACHE_CASES))
def test_a_tampered_cache_is_discarded_and_rebuilt_with_a_note(tmp_path, case):
    change, reason = CACHE_CASES[case]
    cache = tmp_path / ".flythrough"
    first, notes = _decimate(cache)
    assert notes == []
    [path] = cache.glob("decimated-*.npz")
    _, notes = _decimate(cache)
    assert notes == []  # a whole cache is read back quietly
    _rewrite_cache(path, change)
    again, notes = _decimate(cache)
    assert len(notes) == 1 and "discarded" in notes[0] and reason in notes[0], notes
    np.testing.assert_array_equal(again["scan"].vertices, first["scan"].vertices)  # rebuilt, not the planted one


@pytest.mark.parametrize("kind", ["fifo", "directory", "link to /dev/zero", "zip bomb"])
def test_a_cache_name_taken_by_something_else_never_blocks_or_breaks_the_draft(tmp_path, kind):
    cache = tmp_path / ".flythrough"
    first, _ = _decimate(cache)
    [path] = cache.glob("decimated-*.npz")
    path.unlink()
    if kind == "zip bomb":
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("meta.npy", b"\0" * (64 * 2**20))  # 64 MB of zeros in a few dozen KB
    else:
        _plant(path, kind)
    result, notes = _decimate(cache)
    np.testing.assert_array_equal(result["scan"].vertices, first["scan"].vertices)
    assert notes and all("draft cache" in note for note in notes), notes
    assert os.path.lexists(path)


# --- 6, 14, 17. meshes validated before native code, one verdict for every command ---------------------------


def _obj(path: Path, vertices, faces) -> Path:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices] + [f"f {a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("scale", [1e90, 1e100, 1e150, 1e13])
def test_a_mesh_with_huge_coordinates_is_refused_before_the_collision_engine(tmp_path, scale):
    mesh = _obj(tmp_path / "huge.obj", [[scale, 0, 0], [0, scale, 0], [0, 0, scale]], [[1, 2, 3]])
    spec = init_spec(tmp_path)
    spec.write_text(spec.read_text().replace('builtin = "shapes"', f"mesh = {str(mesh)!r}"))
    for command in (("validate", spec), ("init", mesh, "-o", tmp_path / "other.toml")):
        result = run_cli(*command)
        assert result.returncode != -signal.SIGSEGV, result.stderr
        clean_error(result, 2, "huge.obj", "mesh coordinates must lie within")


def test_face_indices_outside_the_vertices_are_refused(tmp_path):
    path = tmp_path / "bad.ply"
    trimesh.Trimesh([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False).export(path)
    data = path.read_bytes()
    header, body = data.split(b"end_header\n", 1)
    body = body[: 3 * 12] + bytes([3]) + struct.pack("<iii", 0, 1, 7)  # binary faces: uchar count, int32 indices
    path.write_bytes(header + b"end_header\n" + body)
    with pytest.raises(SceneError, match=r"face indices in \[0, 7\] but 3 vertices"):
        scene_bounds(path)


def _scan_with_nan(path: Path) -> Path:
    box = trimesh.creation.box()
    vertices = np.vstack([box.vertices, [[np.nan, 0, 0], [np.inf, 1, 1]]])
    faces = np.vstack([box.faces, [[0, 8, 1], [1, 9, 2], [3, 3, 4]]])  # two faces on bad vertices, a degenerate
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return path


def test_bad_vertices_are_dropped_once_at_load_for_every_command(tmp_path):
    mesh = _scan_with_nan(tmp_path / "scan.ply")
    for process in (False, True):
        with pytest.warns(SceneWarning, match=r"2 of 15 faces has NaN or infinite .*dropped"):
            loaded = scene_meshes(mesh, process=process)
        vertices = np.concatenate([g.vertices for g in loaded.geometry.values()])
        assert np.isfinite(vertices).all() and sum(len(g.faces) for g in loaded.geometry.values()) == 12
    made = run_cli("init", mesh, "-o", tmp_path / "shot.toml")
    assert made.returncode == 0 and "dropped" in made.stderr, made.stderr
    for command in (("validate", tmp_path / "shot.toml"), ("preview", tmp_path / "shot.toml", "-o",
                                                             tmp_path / "p.png")):
        result = run_cli(*command)
        assert result.returncode == 0 and "Traceback" not in result.stderr, (command, result.stderr[-2000:])


_FUZZ = """
import sys, warnings
import numpy as np
from hypothesis import given, settings, HealthCheck, strategies as st
from flythrough.errors import SceneError
from flythrough.scene.load import scene_meshes
from flythrough.checks.geometry import scene_geometry
from flythrough.checks.collide import Collider

warnings.simplefilter("ignore")
special = st.sampled_from([0.0, 1.0, -1.0, 1e-300, 5e-324, 1e12, -1e12, 1.1e12, 1e90, 1e100, 1e150, 1e308,
                           float("nan"), float("inf"), float("-inf")])
coordinate = st.one_of(st.floats(-10, 10), special)
vertices = st.lists(st.tuples(coordinate, coordinate, coordinate), min_size=1, max_size=8)

@settings(max_examples=int(sys.argv[2]), deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
@given(vertices, st.lists(st.tuples(*[st.integers(-2, 9)] * 3), min_size=1, max_size=8))
def run(vertex_list, face_list):
    path = sys.argv[1]
    with open(path, "w") as handle:
        handle.write("\\n".join(f"v {x!r} {y!r} {z!r}" for x, y, z in vertex_list) + "\\n")
        handle.write("\\n".join(f"f {a} {b} {c}" for a, b, c in face_list) + "\\n")
    print(repr((vertex_list, face_list)), flush=True)  # the last line names a crash's mesh
    try:
        geometry = scene_geometry(scene_meshes(path, process=False))
    except SceneError:
        return
    collider = Collider(geometry)
    points = np.array([[0.0, 0, 0], [1, 2, 3], [-5, 0.5, 7]])
    collider.measure(points)
    collider.inside(points)
    collider.blocked(points[:1], points[1:2])

run()
print("done", flush=True)
"""


def test_the_mesh_reader_and_collision_engine_survive_random_hostile_meshes(tmp_path):
    """Random small OBJ meshes (NaN, inf, huge, tiny, degenerate, out-of-range indices), deterministic, in a
    subprocess so a native crash is this test's failure, naming the mesh, not the death of the test run."""
    result = subprocess.run([sys.executable, "-c", _FUZZ, str(tmp_path / "fuzz.obj"), "150"], capture_output=True,
                            text=True, timeout=240)
    last = result.stdout.strip().splitlines()[-2:] if result.stdout.strip() else []
    assert result.returncode == 0 and last[-1:] == ["done"], (result.returncode, last, result.stderr[-3000:])


# --- 7. hostile point-cloud headers --------------------------------------------------------------------------


def _las(path: Path) -> Path:
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    las = laspy.LasData(header)
    rng = np.random.default_rng(0)
    las.x, las.y, las.z = rng.random(100), rng.random(100), rng.random(100)
    las.write(path)
    return path


def _laz_chunk_table(path: Path) -> None:
    """Overwrite a LAZ's chunk table (the number of chunks) with 0xff bytes."""
    data = bytearray(path.read_bytes())
    to_points = struct.unpack_from("<I", data, 96)[0]
    table = struct.unpack_from("<q", data, to_points)[0]
    data[table + 4 : table + 8] = b"\xff" * 4
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("case", ["4294967295 VLRs", "LAZ chunk table 0xff", "a billion points"])
def test_a_point_cloud_header_promising_more_than_its_file_is_refused(tmp_path, case):
    pytest.importorskip("laspy")
    if case == "LAZ chunk table 0xff":
        pytest.importorskip("lazrs")
        path = _las(tmp_path / "cloud.laz")
        _laz_chunk_table(path)
    else:
        path = _las(tmp_path / "cloud.las")
        data = bytearray(path.read_bytes())
        if case == "4294967295 VLRs":
            data[100:104] = struct.pack("<I", 2**32 - 1)
        else:
            data[107:111] = struct.pack("<I", 10**9)
        path.write_bytes(bytes(data))
    spec = init_spec(tmp_path)
    spec.write_text(spec.read_text().replace('builtin = "shapes"', f"mesh = {str(path)!r}"))
    started = time.monotonic()
    result = run_cli("validate", spec, timeout=60)
    clean_error(result, 2, path.name, "not a readable LAS/LAZ file")
    assert time.monotonic() - started < 30


def test_a_ply_header_promising_more_than_its_file_is_refused(tmp_path):
    path = tmp_path / "liar.ply"
    trimesh.creation.box().export(path)
    data = path.read_bytes().replace(b"element vertex 8", b"element vertex 900000000000")
    path.write_bytes(data)
    with pytest.raises(SceneError, match="declares 900000000000 vertex records"):
        scene_bounds(path)


# --- 15. textures --------------------------------------------------------------------------------------------


def _textured_gltf(folder: Path) -> tuple[Path, Path]:
    box = trimesh.creation.box()
    uv = np.random.default_rng(0).random((len(box.vertices), 2))
    box.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (4, 4)))
    files = trimesh.Scene(box).export(file_type="gltf")
    for name, data in files.items():
        (folder / name).write_bytes(data)
    gltf = json.loads(files["model.gltf"])
    [image] = gltf["images"]  # trimesh embeds it in a buffer view; a scan names a file beside it instead
    texture = folder / "texture.png"
    Image.new("RGB", (4, 4)).save(texture)
    gltf["images"] = [{"uri": texture.name, "mimeType": image["mimeType"]}]
    (folder / "model.gltf").write_text(json.dumps(gltf))
    return folder / "model.gltf", texture


def test_a_texture_that_is_a_fifo_is_skipped_without_blocking(tmp_path):
    gltf, texture = _textured_gltf(tmp_path)
    texture.unlink()
    os.mkfifo(texture)
    with deadline(30, "a FIFO as a texture"), pytest.warns(SceneWarning, match="not a regular file"):
        bounds = scene_bounds(gltf)
    np.testing.assert_allclose(bounds, [[-0.5] * 3, [0.5] * 3])


def test_a_texture_past_the_pixel_limit_is_skipped_naming_it(tmp_path):
    gltf, texture = _textured_gltf(tmp_path)
    Image.new("1", (15_000, 11_000)).save(texture)  # 165 Mpx, a few KB on disk
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded = scene_meshes(gltf, process=False)
    messages = [str(w.message) for w in caught]
    assert any("15000x11000 pixels" in m and "skipped" in m for m in messages), messages
    assert not any(issubclass(w.category, Image.DecompressionBombWarning) for w in caught), messages
    for geometry in loaded.geometry.values():
        assert getattr(geometry.visual.material, "baseColorTexture", None) is None


def test_nothing_outside_the_output_directory_changes_when_a_state_file_is_hostile(tmp_path):
    """The sandbox rule of the first round, for the new readers: refusing touches nothing."""
    out = tmp_path / "out"
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (out / ".flythrough").mkdir(parents=True)
    (out / ".flythrough" / "dataset.json").symlink_to(victim)
    before = snapshot(tmp_path)
    from flythrough.output.directory import RenderDirectory
    from flythrough.run.dataset import _read_state

    with pytest.raises(InputError, match="symbolic link"):
        _read_state(RenderDirectory(out))
    assert outside(before, snapshot(tmp_path), "out") == {}
