"""Taichi on the CPU in f64, through the package's own init, fresh for each test module.

Taichi keeps every field a Simulation allocates until the runtime is reset, and its CPU backend holds at
most 512 SNode trees a process (past that it writes out of bounds and crashes): the suite builds more
Simulations than that in one process, so each test module starts on a fresh runtime. Compiled kernels
come back from Taichi's offline cache on disk."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


def _fresh_runtime():
    import taichi as ti
    import taichi_fsi
    from taichi_fsi import runtime
    if runtime._initialised is not None:
        ti.reset()
        runtime._initialised = None
    taichi_fsi.init("cpu", "f64")


def pytest_configure(config):
    _fresh_runtime()


@pytest.fixture(autouse=True, scope="module")
def fresh_taichi_runtime():
    """A fresh Taichi runtime for each test module (see the module docstring)."""
    _fresh_runtime()
    yield


@pytest.fixture
def scene_path():
    return lambda name: SCENES / f"{name}.yaml"
