"""`flythrough edit` in a real browser: Debian's headless Chromium loads the editor, the scene appears, the
server sees the client, and Ctrl-C stops it cleanly. Skips (with the reason) where no Chromium is installed.

``pytest --update-golden`` also writes the screenshot to docs/editor.png for docs/editor.md.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli_command, run_cli
from PIL import Image

from flythrough.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
FLAGS = ["--headless", "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--disable-gpu",
         "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--window-size=1400,860"]
#: The browser window's inner size (the screenshot's), the GUI panel taking about 330 pixels on the right.
WIDTH, HEIGHT = 1400, 717

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None or DRIVER is None,
                       reason="needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)"),
]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Server:
    """`flythrough edit` in a subprocess, its output collected line by line."""

    def __init__(self, *args: str) -> None:
        self.port = free_port()
        command = cli_command("edit", *args, "--no-browser", "--port", self.port)
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                        cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line.rstrip())

    def wait_for(self, text: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            if self.process.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the editor never said {text!r}; it said:\n" + "\n".join(self.lines))
            time.sleep(0.1)

    @property
    def url(self) -> str:
        """The address the editor printed, with its session token."""
        return f"http://127.0.0.1:{self.port}/?token={self.token}"

    @property
    def token(self) -> str:
        """The session token of the address the editor printed (without it the editor refuses the websocket)."""
        line = next(line for line in self.lines if "?token=" in line)
        return line.split("?token=", 1)[1].split()[0]

    def stop(self) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            code = self.process.wait(timeout=30)
        finally:
            if self.process.poll() is None:
                self.process.kill()
        self._reader.join(timeout=5)
        return code


@contextlib.contextmanager
def editing(*args: str) -> Iterator[Server]:
    """`flythrough edit ARGS` serving until the block ends, then stopped by Ctrl-C: it must exit 0."""
    server = Server(*args)
    try:
        server.wait_for("editing", timeout=60)
        yield server
    finally:
        code = server.stop()
    assert code == 0, "\n".join(server.lines)


@contextlib.contextmanager
def chromium():
    """A headless Chromium under WebDriver, every command bounded."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="flythrough-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    driver = webdriver.Chrome(options=options, service=Service(DRIVER))
    driver.command_executor.client_config.timeout = 180  # no WebDriver command may hang the suite
    driver.set_page_load_timeout(180)
    driver.set_script_timeout(180)  # software WebGL on a loaded machine keeps the page busy
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture
def browser():
    with chromium() as driver:
        yield driver


@pytest.fixture
def second_browser():
    with chromium() as driver:
        yield driver


def screenshot(driver) -> bytes:
    """A PNG of the page; software WebGL on a loaded machine can keep the renderer from answering for a while."""
    from selenium.common.exceptions import TimeoutException

    for _ in range(5):
        try:
            return driver.get_screenshot_as_png()
        except TimeoutException:
            time.sleep(2.0)
    return driver.get_screenshot_as_png()


def scene_drawn(driver, region: tuple[int, int]) -> np.ndarray | None:  # region: the 3-D view's size
    """The screenshot once the 3-D view (left of the GUI panel) shows many colours, else None."""
    image = np.asarray(Image.open(io.BytesIO(screenshot(driver))).convert("RGB"))
    view = image[: region[1], : region[0]]
    colours = len(np.unique(view.reshape(-1, 3) // 8, axis=0))
    return image if colours > 300 and view.std() > 20 else None


def hide_the_3d_view(driver) -> None:
    """Stop drawing the 3-D view for the panel steps: software WebGL on a loaded 2-core machine starves the page
    (measured: 17-51 s per WebDriver call with the view drawn, 2-3 s without). Tests that look at the view take
    their screenshot first."""
    driver.execute_script("document.querySelectorAll('canvas').forEach(c => c.parentElement.style.display = 'none')")


def click(driver, label: str) -> None:
    """Click the GUI button showing ``label``."""
    buttons = [b for b in driver.find_elements("tag name", "button") if b.text.strip() == label]
    assert buttons, f"no button {label!r}"
    driver.execute_script("arguments[0].click()", buttons[0])


def save(driver, server: Server) -> None:
    click(driver, "Save")
    server.wait_for("saved", timeout=120)


def wait_for_text(driver, text: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in driver.find_element("tag name", "body").text:
        assert time.monotonic() < deadline, f"the page never showed {text!r}"
        time.sleep(0.2)


def test_the_editor_shows_the_scene_in_chromium_and_stops_on_ctrl_c(browser, tmp_path: Path,
                                                                   update_golden: bool) -> None:
    spec = tmp_path / "demo.toml"
    shutil.copyfile(ROOT / "scenes" / "demo" / "demo.toml", spec)
    with editing(str(spec)) as server:
        browser.get(server.url)
        server.wait_for("connected", timeout=120)
        wait_for_text(browser, "valid · 7 keys · 240 frames", timeout=120)  # the GUI came over the websocket
        # software WebGL on a loaded 2-core machine is slow: wait for the canvas, then screenshot sparingly
        deadline = time.monotonic() + 120
        while not browser.execute_script("return document.querySelector('canvas') !== null"):
            assert time.monotonic() < deadline, "no WebGL canvas appeared"
            time.sleep(0.5)
        time.sleep(5.0)  # the meshes, lines and labels arrive after the GUI
        browser.execute_script(  # the client's "software WebGL" notice is not the editor's
            "document.querySelectorAll('.mantine-Notification-root, .mantine-Notifications-notification')"
            ".forEach(e => e.remove())")
        image = None
        deadline = time.monotonic() + 240
        while image is None and time.monotonic() < deadline:
            image = scene_drawn(browser, (WIDTH - 400, HEIGHT))
            time.sleep(0 if image is not None else 3.0)
        path = tmp_path / "editor.png"
        if image is None:
            path.write_bytes(screenshot(browser))
        assert image is not None, f"the 3-D view stayed blank (see {path})"
        Image.fromarray(image).save(path)
        if update_golden:
            shutil.copyfile(path, ROOT / "docs" / "editor.png")
        assert "Connected" in browser.find_element("tag name", "body").text
        hide_the_3d_view(browser)
        # a key at the browser's view, then Save: the file gets it, its comments kept
        click(browser, "Append key at view")
        wait_for_text(browser, "valid · 8 keys · 240 frames · 8 s at 30 fps · unsaved edits", timeout=120)
        save(browser, server)
    assert any("client" in line and "connected" in line for line in server.lines)
    assert "stopped; every edit is saved" in server.lines  # (viser may still print a shutdown warning after it)
    saved = load_spec(spec)
    assert len(saved.path.position.keys) == 8 and len(saved.path.look_at.keys) == 8
    original = (ROOT / "scenes" / "demo" / "demo.toml").read_text(encoding="utf-8")
    comments = [line for line in original.splitlines() if line.lstrip().startswith("#")]
    text = spec.read_text(encoding="utf-8")
    assert comments and all(line in text for line in comments)


def field(driver, label: str):
    """The input of the GUI field labelled ``label`` (a vector's first coordinate)."""
    element = driver.execute_script(
        "const l = Array.from(document.querySelectorAll('label')).find(l => l.textContent.trim() === arguments[0]);"
        "return l ? document.getElementById(l.htmlFor) : null;", label)
    assert element is not None, f"no field {label!r}"
    return element


def type_into(driver, label: str, value: float) -> None:
    """Type a number into a field as a user does: select what is there, type, Enter."""
    from selenium.webdriver.common.keys import Keys

    element = field(driver, label)
    element.click()
    element.send_keys(Keys.CONTROL, "a")
    element.send_keys(str(value), Keys.ENTER)


def wait_for_value(driver, label: str, value: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while field(driver, label).get_attribute("value") != value:
        assert time.monotonic() < deadline, (f"{label!r} shows {field(driver, label).get_attribute('value')!r}, "
                                             f"never {value!r}")
        time.sleep(0.3)


def choose(driver, label: str, option: str) -> None:
    """Pick ``option`` of the dropdown labelled ``label``."""
    field(driver, label).click()
    deadline = time.monotonic() + 30
    while True:
        options = [o for o in driver.find_elements("css selector", "[role=option]") if o.text.strip() == option]
        if options:
            options[0].click()
            return
        assert time.monotonic() < deadline, f"{label!r} never offered {option!r}"
        time.sleep(0.3)


def wait_for_image(driver, width: int, timeout: float = 240.0) -> None:
    """Wait until the panel shows an image ``width`` pixels wide (flythrough's rendered frame)."""
    deadline = time.monotonic() + timeout
    script = "return Array.from(document.querySelectorAll('img')).map(i => i.naturalWidth)"
    while width not in driver.execute_script(script):
        assert time.monotonic() < deadline, f"no {width}-pixel image appeared: {driver.execute_script(script)}"
        time.sleep(1.0)


def test_key_time_and_fov_undo_redo_render_and_save_with_two_browsers(browser, second_browser,
                                                                       tmp_path: Path) -> None:
    """The chase shot (a moving car): key 1's time and fov changed in the panel, undone, redone, the frame
    rendered by flythrough shown in the panel, a key appended that a second browser sees, then saved."""
    spec = tmp_path / "chase.toml"
    text = (ROOT / "scenes" / "chase" / "chase.toml").read_text(encoding="utf-8")
    spec.write_text(text.replace('dir = "../../renders/chase"', 'dir = "renders"'), encoding="utf-8")
    with editing(str(spec)) as server:
        browser.get(server.url)
        wait_for_text(browser, "valid · 4 keys · 192 frames", timeout=180)
        hide_the_3d_view(browser)
        second_browser.get(server.url)
        wait_for_text(second_browser, "valid · 4 keys · 192 frames", timeout=180)
        hide_the_3d_view(second_browser)
        choose(browser, "selected key", "1")
        wait_for_value(browser, "time (s)", "3")
        type_into(browser, "time (s)", 2.5)
        wait_for_text(browser, "unsaved edits")
        type_into(browser, "fov (deg)", 40)
        click(browser, "Undo")
        wait_for_value(browser, "fov (deg)", "55")  # the fov edit taken back, the time kept
        assert field(browser, "time (s)").get_attribute("value") == "2.5"
        click(browser, "Redo")
        wait_for_value(browser, "fov (deg)", "40")
        click(browser, "Render this frame")
        wait_for_image(browser, 480)  # the draft size of 640x360
        wait_for_text(browser, "frame 0 at 480x270, rendered in")
        click(browser, "Append key at view")
        wait_for_text(browser, "valid · 5 keys", timeout=120)
        wait_for_text(second_browser, "valid · 5 keys", timeout=120)  # the second browser sees the new key
        save(browser, server)
    assert sum("connected" in line for line in server.lines) >= 2
    saved = load_spec(spec)  # it validates
    assert saved.path.position.times[:3] == [0.0, 2.5, 5.5] and len(saved.path.position.keys) == 5
    assert saved.path.fov.keys[:4] == [55.0, 40.0, 55.0, 55.0]
    assert "# A chase shot" in spec.read_text(encoding="utf-8")  # comments kept


def test_a_path_made_from_scratch_on_a_mesh_in_the_browser_alone(browser, tmp_path: Path) -> None:
    """From the automatic orbit of a mesh: an open path of 2 s at 12 fps, key 1 at 0.4 s with fov, roll and a
    focus pulled from key 1 to key 3, every interval eased; a real frame and a draft video, then saved."""
    import imageio.v2 as imageio

    mesh = tmp_path / "suzanne.ply"
    shutil.copyfile(ROOT / "scenes" / "orbit" / "suzanne.ply", mesh)
    with editing(str(mesh)) as server:
        browser.get(server.url)
        wait_for_text(browser, "valid · 8 keys · 180 frames · 6 s at 30 fps · not saved yet", timeout=180)
        hide_the_3d_view(browser)
        browser.execute_script("arguments[0].click()", field(browser, "closed"))
        wait_for_text(browser, "valid · 8 keys · 180 frames")  # an open path now: it ends at key 7
        type_into(browser, "duration (s)", 2)
        wait_for_text(browser, "60 frames · 2 s at 30 fps")
        type_into(browser, "fps", 12)
        wait_for_text(browser, "24 frames · 2 s at 12 fps")
        choose(browser, "selected key", "1")
        type_into(browser, "time (s)", 0.4)
        wait_for_value(browser, "time (s)", "0.4")
        for label, value in (("fov (deg)", 35), ("roll (deg)", 10), ("focus distance", 3)):
            type_into(browser, label, value)
            wait_for_value(browser, label, str(value))
            time.sleep(2.0)  # the redraw after the edit writes every field back
        choose(browser, "selected key", "3")
        type_into(browser, "focus distance", 6)
        wait_for_value(browser, "focus distance", "6")
        choose(browser, "timing", "ease-in-out")
        wait_for_text(browser, "eased ease-in-out (the shot's timing)")
        click(browser, "Render this frame")
        wait_for_image(browser, 480)  # the draft size of 1280x720
        click(browser, "Render a draft video")
        wait_for_text(browser, "draft video written", timeout=300)
        save(browser, server)
    spec = tmp_path / "suzanne.toml"
    checked = run_cli("validate", spec)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    saved = load_spec(spec)
    path = saved.path
    assert not path.closed and path.timing == "ease-in-out"
    assert (saved.output.duration, saved.output.fps, len(path.position.keys)) == (2.0, 12.0, 8)
    assert path.position.times[:2] == [0.0, 0.4] and path.position.times[-1] == 2.0
    assert path.fov.keys[:3] == [50.0, 35.0, 50.0] and path.roll.keys[:3] == [0.0, 10.0, 0.0]
    assert path.focus.keys[1] == 3.0 and path.focus.keys[3] == 6.0
    with imageio.get_reader(tmp_path / "renders" / "suzanne" / "draft.mp4", "ffmpeg") as reader:
        assert sum(1 for _ in reader) == 24
