"""`flythrough edit` in a real browser: Debian's headless Chromium loads the editor, the scene appears, the
server sees the client, and Ctrl-C stops it cleanly. Skips (with the reason) where no Chromium is installed.

``pytest --update-golden`` also writes the screenshot to docs/editor.png for the README.
"""

from __future__ import annotations

import io
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli_command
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


@pytest.fixture
def browser():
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


def click(driver, label: str) -> None:
    """Click the GUI button showing ``label``."""
    buttons = [b for b in driver.find_elements("tag name", "button") if b.text.strip() == label]
    assert buttons, f"no button {label!r}"
    driver.execute_script("arguments[0].click()", buttons[0])


def wait_for_text(driver, text: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in driver.find_element("tag name", "body").text:
        assert time.monotonic() < deadline, f"the page never showed {text!r}"
        time.sleep(0.2)


def test_the_editor_shows_the_scene_in_chromium_and_stops_on_ctrl_c(browser, tmp_path: Path,
                                                                   update_golden: bool) -> None:
    spec = tmp_path / "demo.toml"
    shutil.copyfile(ROOT / "scenes" / "demo" / "demo.toml", spec)
    server = Server(str(spec))
    try:
        server.wait_for("editing", timeout=60)
        browser.get(f"http://127.0.0.1:{server.port}/?token={server.token}")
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
        # a key at the browser's view, then Save: the file gets it, its comments kept
        click(browser, "Append key at view")
        wait_for_text(browser, "valid · 8 keys · 240 frames · 8 s at 30 fps · unsaved edits", timeout=120)
        click(browser, "Save")
        server.wait_for("saved", timeout=120)
    finally:
        code = server.stop()
    assert code == 0, "\n".join(server.lines)
    assert any("client" in line and "connected" in line for line in server.lines)
    assert "stopped; every edit is saved" in server.lines  # (viser may still print a shutdown warning after it)
    saved = load_spec(spec)
    assert len(saved.path.position.keys) == 8 and len(saved.path.look_at.keys) == 8
    original = (ROOT / "scenes" / "demo" / "demo.toml").read_text(encoding="utf-8")
    comments = [line for line in original.splitlines() if line.lstrip().startswith("#")]
    text = spec.read_text(encoding="utf-8")
    assert comments and all(line in text for line in comments)
