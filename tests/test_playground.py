"""The interactive playground opens a real window (under Xvfb), steps the scene and draws it."""
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import SCENES

pytestmark = pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb not installed (.ci/run installs it)")


@pytest.fixture
def display():
    disp = f":{90 + os.getpid() % 50}"
    proc = subprocess.Popen(["Xvfb", disp, "-screen", "0", "1280x800x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    yield disp
    proc.terminate()
    proc.wait(timeout=10)


def test_playground_runs_frames_and_its_screenshot_shows_the_moving_plate(tmp_path, display):
    import imageio.v3 as iio
    shot = tmp_path / "pg.png"
    env = dict(os.environ, DISPLAY=display)
    r = subprocess.run([sys.executable, "-m", "taichi_fsi", "playground", str(SCENES / "oscillating_plate.yaml"),
                        "--set", "resolution.dx=0.004", "--frames", "15", "--screenshot", str(shot)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    img = iio.imread(shot)[..., :3].astype(int)
    h, w, _ = img.shape
    assert (w, h) == (960, 640)
    # the plate spans x in [-0.008, 0.2]: its pixels are coloured, and above it is the background
    from taichi_fsi.config import load_scene
    cfg, _ = load_scene(SCENES / "oscillating_plate.yaml")
    (x0, y0), (x1, y1) = cfg.domain.min, cfg.domain.max
    scale = min(w / (x1 - x0), h / (y1 - y0))
    col = lambda x: int((x - x0) * scale)
    row = lambda y: h - 1 - int((y - y0) * scale)
    coloured_px = np.abs(img - 255).sum(axis=2) > 60
    assert coloured_px[row(0.0) - 3:row(0.0) + 4, col(0.1) - 3:col(0.1) + 4].mean() > 0.5  # particles
    assert np.all(img[row(0.04), col(0.05)] >= 250)  # background
    # the tip has moved up from the lattice: its upper edge stands above the initial top y = 0.01
    coloured = np.flatnonzero(coloured_px[:, col(0.19) - 3:col(0.19) + 4].any(axis=1))
    assert coloured.size and coloured.min() < row(0.0105)
