"""`mjslip view` in a real X window: Xvfb (the distribution's ``xvfb`` package, with
``x11-apps`` for xwd and ImageMagick for convert; ``.ci/run`` installs them when Xvfb is
missing), the viewer started on it, screenshots of the root window read back.

Checked: the viewer opens running (the picture changes between two screenshots) on a
camera tracking the car (the car's body blue at the window's centre, in both), with the
video's scene (the sky above, traffic on ``s-road-traffic``). Nothing is skipped: without
Xvfb the test fails, naming what to install.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import time

import imageio.v3 as iio
import numpy as np
import pytest

pytestmark = pytest.mark.slow  # the viewer in a real X window

WIDTH, HEIGHT = 1024, 768  # the screen is the viewer's window size (it opens at 0, 0)
TIMEOUT_S = 180.0


def _stop(proc: subprocess.Popen) -> None:
    """End a process this test started (SIGTERM, then SIGKILL after 15 s)."""
    proc.terminate()
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} is not on PATH: apt-get install -y xvfb x11-apps imagemagick "
                    "(.ci/run installs them when Xvfb is missing)")
    return path


@pytest.fixture
def display():
    xvfb = _tool("Xvfb")
    read, write = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0",
                               f"{WIDTH}x{HEIGHT}x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    os.close(write)
    number = b""
    with os.fdopen(read, "rb") as pipe:
        while not number.endswith(b"\n"):
            chunk = pipe.read(1)
            if not chunk:
                break
            number += chunk
    assert number.strip(), "Xvfb did not report its display number"
    try:
        yield f":{number.decode().strip()}"
    finally:
        _stop(server)


def _screenshot(display: str) -> np.ndarray:
    xwd = subprocess.run([_tool("xwd"), "-root", "-silent", "-display", display],
                         capture_output=True, check=True, timeout=30).stdout
    png = subprocess.run([_tool("convert"), "xwd:-", "png24:-"], input=xwd,
                         capture_output=True, check=True, timeout=30).stdout
    image = iio.imread(io.BytesIO(png), extension=".png")
    if image.ndim == 2:  # an all-black screen may come back grey
        image = np.repeat(image[..., None], 3, axis=2)
    return image[..., :3]


def _car_pixels(image: np.ndarray) -> np.ndarray:
    """The car's body blue (rgba 0.2 0.3 0.6, lit), not the paler sky."""
    rgb = image.astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return (b > r + 50) & (b > g + 25) & (r < 80)


def _centre(mask: np.ndarray) -> np.ndarray:
    return mask[HEIGHT // 4: 3 * HEIGHT // 4, WIDTH // 4: 3 * WIDTH // 4]


def _watch(display: str, args: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Start ``mjslip view ARGS`` on the display; two screenshots 3 s apart, the first once
    the car is at the centre."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "WAYLAND_DISPLAY")}
    env["DISPLAY"] = display
    viewer = subprocess.Popen([sys.executable, "-m", "mjslip.cli", "view", *args],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        first = None
        while time.monotonic() < deadline:
            assert viewer.poll() is None, viewer.communicate()[1].decode()[-2000:]
            shot = _screenshot(display)
            if _centre(_car_pixels(shot)).sum() > 2000:
                first = shot
                break
            time.sleep(1.0)
        assert first is not None, "the car never appeared at the window's centre"
        time.sleep(3.0)
        second = _screenshot(display)
        assert viewer.poll() is None, viewer.communicate()[1].decode()[-2000:]
    finally:
        _stop(viewer)
    return first, second


def _assert_tracking_a_running_car_with_traffic(first: np.ndarray, second: np.ndarray):
    for shot in (first, second):
        car = _car_pixels(shot)
        assert _centre(car).sum() > 2000, "the car is not at the window's centre"
        assert car.mean() < 0.2  # the car, not the whole window
        rows = np.nonzero(car.any(axis=1))[0]
        assert HEIGHT // 4 < rows.mean() < 3 * HEIGHT // 4
        # The sky at the top (the skybox's gradient blue), not black.
        top = shot[:HEIGHT // 8].reshape(-1, 3).astype(int)
        assert np.median(top[:, 2]) > 180 and np.median(top[:, 0]) > 90
    # Running, not paused: the scene moves past the tracking camera (the slabs, the lane
    # dashes, the traffic ahead) while the car stays centred.
    assert np.mean(np.abs(first.astype(int) - second.astype(int))) > 1.0
    # The traffic vehicle ahead: its red body.
    red = (second[..., 0] > 120) & (second[..., 1] < 90) & (second[..., 2] < 90)
    assert red.sum() > 200, "no traffic vehicle in view"


def test_view_opens_running_on_a_camera_tracking_the_car(display):
    # The first traffic vehicle 40 m ahead: in view from the start, and still ahead (the car
    # passes it about 5 s in) when the second screenshot is taken.
    _assert_tracking_a_running_car_with_traffic(
        *_watch(display, ["s-road-traffic", "--set", "traffic.0.start_s_m=40"]))


def test_view_plays_back_a_saved_run(display, tmp_path):
    run_dir = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "mjslip.cli", "run", "s-road-traffic",
                           "--set", "traffic.0.start_s_m=40", "--set", "duration_s=20",
                           "--no-plots", "--out", str(run_dir)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    _assert_tracking_a_running_car_with_traffic(*_watch(display, [str(run_dir)]))
