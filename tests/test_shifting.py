"""Particle shifting (METHOD.md 3): classes, normals and shifts on known layouts."""
import numpy as np
import pytest

from taichi_fsi.config import build_scene
from taichi_fsi.fluid import FluidSolver
from taichi_fsi.geometry import fluid_layout, wall_layout
from taichi_fsi.shifting import ShiftClass

DX = 0.01


def _block(nx=20, ny=10, scheme="paper", perturb=None):
    raw = {"name": "t", "domain": {"min": [-0.1, -0.1], "max": [0.3, 0.3]}, "resolution": {"dx": DX},
           "time": {"end": 1.0}, "gravity": [0.0, 0.0],
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [nx * DX, ny * DX]}}, "initial_pressure": "zero"}},
           "shifting": {"scheme": scheme}}
    cfg = build_scene(raw)
    fl = fluid_layout(cfg)
    if perturb is not None:
        fl.x = perturb(fl.x.copy())
    f = FluidSolver(cfg, fl, wall_layout(cfg))
    f.shift.classify()
    inv = f._ordered()
    get = lambda fld: fld.to_numpy()[:f.n][inv]
    return f, {"x": get(f.x), "cls": get(f.shift.cls), "n": get(f.shift.normal), "dr": get(f.shift.dr)}


def _grid(x):
    return np.round(x[:, 0] / DX - 0.5).astype(int), np.round(x[:, 1] / DX - 0.5).astype(int)


def test_block_outer_row_is_free_surface_next_row_near_surface_rest_interior():
    _, d = _block()
    ix, iy = _grid(d["x"])
    ring = np.minimum.reduce([ix, iy, 19 - ix, 9 - iy])
    assert np.all(d["cls"][ring == 0] == ShiftClass.FREE_SURFACE)
    assert np.all(d["cls"][ring == 1] == ShiftClass.NEAR_SURFACE)
    assert np.all(d["cls"][ring >= 2] == ShiftClass.INTERIOR)


@pytest.mark.parametrize("side, outward", [("left", (-1, 0)), ("right", (1, 0)), ("bottom", (0, -1)), ("top", (0, 1))])
def test_free_surface_normals_point_outward_within_a_few_degrees(side, outward):
    _, d = _block()
    ix, iy = _grid(d["x"])
    sel = {"left": (ix == 0) & (iy > 1) & (iy < 8), "right": (ix == 19) & (iy > 1) & (iy < 8),
           "bottom": (iy == 0) & (ix > 1) & (ix < 18), "top": (iy == 9) & (ix > 1) & (ix < 18)}[side]
    cosang = d["n"][sel] @ np.asarray(outward, float)
    assert np.all(cosang > np.cos(np.radians(3)))


def test_a_lone_particle_is_splashed_and_does_not_move():
    _, d = _block(nx=1, ny=1)
    assert d["cls"][0] == ShiftClass.SPLASHED
    assert np.all(d["dr"][0] == 0)


def test_a_uniform_lattice_is_not_shifted_inside():
    _, d = _block(nx=16, ny=16)
    ix, iy = _grid(d["x"])
    inner = np.minimum.reduce([ix, iy, 15 - ix, 15 - iy]) >= 3
    assert np.abs(d["dr"][inner]).max() < 1e-12


@pytest.mark.parametrize("scheme", ["paper", "fickian"])
def test_a_displaced_particle_is_shifted_back_towards_its_lattice_site(scheme):
    k = 16 * 8 + 8  # an interior particle of a 16 x 16 block

    def displace(x):
        x[k] += np.array([0.2, -0.1]) * DX
        return x
    _, d = _block(nx=16, ny=16, scheme=scheme, perturb=displace)
    site = (np.array([8, 8]) + 0.5) * DX
    i = int(np.argmin(np.linalg.norm(d["x"] - (site + np.array([0.2, -0.1]) * DX), axis=1)))
    off = d["x"][i] - site
    assert d["dr"][i] @ off < -0.5 * np.linalg.norm(d["dr"][i]) * np.linalg.norm(off)  # points back
    assert 0 < np.linalg.norm(d["dr"][i]) <= np.linalg.norm(off)  # and does not overshoot


def test_a_randomly_perturbed_lattice_moves_towards_uniform():
    rng = np.random.default_rng(4)
    f, d = _block(nx=16, ny=16, perturb=lambda x: x + 0.15 * DX * rng.uniform(-1, 1, x.shape))
    before = _spread(d["x"])
    spreads = []
    for _ in range(20):
        f.shift.apply()
        spreads.append(_spread(f.x.to_numpy()[:f.n]))
    assert spreads[-1] < 0.6 * before, (before, spreads)
    assert np.all(np.diff(spreads) < 1e-12)  # monotonically more uniform


def _spread(x):
    """Standard deviation of nearest-neighbour distances of the particles away from the block's
    edges (0 for a perfect lattice)."""
    dd = np.linalg.norm(x[:, None] - x[None], axis=-1)
    np.fill_diagonal(dd, np.inf)
    lo, hi = x.min(axis=0) + 3 * DX, x.max(axis=0) - 3 * DX
    inner = np.all((x > lo) & (x < hi), axis=1)
    return dd.min(axis=1)[inner].std()


def test_free_surface_particles_never_move_along_their_normal():
    rng = np.random.default_rng(5)
    _, d = _block(perturb=lambda x: x + 0.1 * DX * rng.uniform(-1, 1, x.shape))
    fs = (d["cls"] == ShiftClass.FREE_SURFACE) | (d["cls"] == ShiftClass.NEAR_SURFACE)
    along = np.abs(np.einsum("ij,ij->i", d["dr"][fs], d["n"][fs]))
    assert along.max() < 1e-12 * DX + 1e-15
    assert np.abs(d["dr"][fs]).max() > 0  # they do move tangentially
