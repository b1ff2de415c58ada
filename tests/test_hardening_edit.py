"""The editor's network surface: only the browser holding the printed address gets the page and the websocket
(no web page of another site, no other local user), and an address it cannot serve on is a clean exit 2."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import tomllib
from cli_helpers import cli_command, run_cli

from flythrough.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("viser")
from websockets.exceptions import InvalidStatus  # noqa: E402  (viser brings websockets)
from websockets.sync.client import connect  # noqa: E402


@pytest.fixture(scope="module")
def editor():
    """A running editor of the demo spec: (its printed address, its port); stopped (and waited for) after."""
    process = subprocess.Popen(cli_command("edit", "scenes/demo/demo.toml", "--no-browser", "--port", "0"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                               env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        line, deadline = "", time.monotonic() + 120
        while "editing" not in line and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                pytest.fail(f"the editor ended: {process.stderr.read()}")
        url = line.split(" at ", 1)[1].split()[0]
        yield url, int(url.split(":")[2].split("/")[0])
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate()


def fetch(url: str) -> tuple[int, dict[str, str]]:
    try:
        with urllib.request.urlopen(url, timeout=30) as response:
            return response.status, dict(response.headers)
    except urllib.error.HTTPError as error:
        return error.code, dict(error.headers)


def handshake(port: int, origin: str | None, cookie: str | None) -> int:
    """The HTTP status the editor answers a viser websocket handshake with (101: accepted)."""
    headers = {"Cookie": cookie} if cookie else {}
    try:
        with connect(f"ws://localhost:{port}", origin=origin, additional_headers=headers,
                     subprotocols=["viser-v1.1.1"], open_timeout=30):
            return 101
    except InvalidStatus as refused:
        return refused.response.status_code


def test_the_page_needs_the_printed_token_and_gives_it_back_as_a_strict_cookie(editor):
    url, port = editor
    assert "?token=" in url and len(url.split("?token=")[1]) >= 20
    assert fetch(f"http://localhost:{port}/")[0] == 403
    assert fetch(f"http://localhost:{port}/?token=guessed")[0] == 403
    status, headers = fetch(url)
    assert status == 200
    assert "HttpOnly" in headers["Set-Cookie"] and "SameSite=Strict" in headers["Set-Cookie"]


def test_the_websocket_needs_the_editors_own_origin_and_the_sessions_cookie(editor):
    url, port = editor
    cookie = fetch(url)[1]["Set-Cookie"].split(";")[0]
    own = f"http://localhost:{port}"
    assert handshake(port, "https://evil.example", cookie) == 403  # a page of another site (hijacking)
    assert handshake(port, "null", cookie) == 403  # a sandboxed frame or a file:// page
    assert handshake(port, own, None) == 403  # another local user: no token
    assert handshake(port, own, cookie.split("=")[0] + "=wrong") == 403
    assert handshake(port, None, cookie) == 403  # no Origin at all (not a browser)
    assert handshake(port, own, cookie) == 101  # the user's own tab


@pytest.mark.parametrize(("args", "message"), [
    (["--host", "999.1.1.1"], "cannot serve the editor on 999.1.1.1:8080: "),
    (["--host", "no-such-host.invalid"], "cannot serve the editor on no-such-host.invalid:8080: "),
    (["--port", "70000"], "cannot serve the editor on 127.0.0.1:70000: a port is a number from 0 to 65535"),
    ("in use", "the port is in use (pick another with --port)"),
])
def test_an_address_the_editor_cannot_serve_on_is_exit_2_at_once(args, message):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        if args == "in use":
            args = ["--port", str(taken.getsockname()[1])]
        started = time.monotonic()
        result = run_cli("edit", "scenes/demo/demo.toml", "--no-browser", *args, cwd=ROOT, timeout=60)
        took = time.monotonic() - started
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    assert result.stdout == "" and took < 30


def test_a_mesh_given_through_a_link_gets_its_spec_beside_the_link(tmp_path):
    import trimesh

    from flythrough.edit import EditSession

    (tmp_path / "theirs").mkdir()
    (tmp_path / "mine").mkdir()
    trimesh.creation.box().export(tmp_path / "theirs" / "real.glb")
    link = tmp_path / "mine" / "LINK.glb"
    link.symlink_to(tmp_path / "theirs" / "real.glb")
    session = EditSession.from_mesh(link)
    assert session.path == tmp_path / "mine" / "LINK.toml"
    session.save()
    assert sorted(p.name for p in (tmp_path / "theirs").iterdir()) == ["real.glb"]  # nothing beside the target
    assert (tmp_path / "mine" / "LINK.toml").is_file()
    assert tomllib.loads((tmp_path / "mine" / "LINK.toml").read_text())["scene"]["mesh"] == "LINK.glb"
    assert load_spec(tmp_path / "mine" / "LINK.toml").scene.mesh == (tmp_path / "theirs" / "real.glb").resolve()


def test_a_spec_saved_elsewhere_names_the_link_relative_to_itself(tmp_path):
    import trimesh

    from flythrough.edit import EditSession

    (tmp_path / "theirs").mkdir()
    (tmp_path / "mine").mkdir()
    trimesh.creation.box().export(tmp_path / "theirs" / "real.glb")
    (tmp_path / "mine" / "LINK.glb").symlink_to(tmp_path / "theirs" / "real.glb")
    session = EditSession.from_mesh(tmp_path / "mine" / "LINK.glb", tmp_path / "shots" / "a.toml")
    saved = session.save()
    assert tomllib.loads(saved.read_text())["scene"]["mesh"] == "../mine/LINK.glb"
    assert load_spec(saved).scene.mesh == session.shot().scene.mesh == (tmp_path / "theirs" / "real.glb").resolve()
