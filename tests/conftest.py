"""One ti.init per test session (f64 on the CPU), through the package's own init."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


def pytest_configure(config):
    import taichi_fsi
    taichi_fsi.init("cpu", "f64")


@pytest.fixture
def scene_path():
    return lambda name: SCENES / f"{name}.yaml"
