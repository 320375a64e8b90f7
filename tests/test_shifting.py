"""Particle shifting (METHOD.md 3): classes, normals and shifts on known layouts."""
import numpy as np
import pytest

from taichi_fsi.config import build_scene
from taichi_fsi.fluid import FluidSolver
from taichi_fsi.geometry import fluid_layout, wall_layout
from taichi_fsi.fluid.shifting import ShiftClass

DX = 0.01


_SOLVERS = {}


def _block(nx=20, ny=10, scheme="paper", perturb=None):
    """An nx x ny lattice block of still water, no walls, no gravity (its layout moved by `perturb`),
    classified and shifted once. One FluidSolver per (nx, ny, scheme) for the whole module (each
    compiles its own kernels): a later call reloads the layout into it, as a fresh solver would."""
    raw = {"name": "t", "domain": {"min": [-0.1, -0.1], "max": [0.3, 0.3]}, "resolution": {"dx": DX},
           "time": {"end": 1.0}, "gravity": [0.0, 0.0],
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [nx * DX, ny * DX]}}, "initial_pressure": "zero"}},
           "shifting": {"scheme": scheme}}
    cfg = build_scene(raw)
    fl = fluid_layout(cfg)
    if perturb is not None:
        fl.x = perturb(fl.x.copy())
    key = (nx, ny, scheme)
    if key in _SOLVERS:
        f = _SOLVERS[key]
        f.restart(fl, wall_layout(cfg))
    else:
        f = _SOLVERS[key] = FluidSolver(cfg, fl, wall_layout(cfg))
    f.shift.classify()
    inv = f.ps.ordered()
    get = lambda fld: fld.to_numpy()[:f.n][inv]
    return f, {"x": get(f.ps.x), "cls": get(f.shift.cls), "n": get(f.shift.normal), "dr": get(f.shift.dr)}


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
        spreads.append(_spread(f.ps.x.to_numpy()[:f.n]))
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


# ---- ablation metrics (taichi_fsi/benchmarks/_surface_metrics.py), same for every scheme -----------
from taichi_fsi.benchmarks import _surface_metrics as sm  # noqa: E402


def test_pair_grid_finds_exactly_the_brute_force_pairs():
    x = np.random.default_rng(1).uniform(0, 0.2, (600, 2))
    i, j = sm._pairs(x, 0.024)
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    bi, bj = np.nonzero(np.triu(d < 0.024, 1))
    found = set(zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist()))
    assert len(found) == len(i) and found == set(zip(bi.tolist(), bj.tolist()))  # each pair once


def test_detached_counts_lone_particles_and_droplets_off_the_body_for_any_layout():
    h = 1.2 * DX
    x = np.stack(np.meshgrid(np.arange(20), np.arange(10)), -1).reshape(-1, 2) * DX
    assert sm.detached(x, h) == {"detached": 0, "detached_off_body": 0}
    lone = [[0.5, 0.5], [0.6, 0.1]]
    droplet = [[0.8, 0.8], [0.8 + DX, 0.8], [0.8, 0.8 + DX]]
    assert sm.detached(np.vstack([x, lone, droplet]), h) == {"detached": 2, "detached_off_body": 5}


def test_noise_about_the_moving_average_ignores_a_slow_drift_and_measures_white_noise():
    t = np.arange(0, 2.0, 1e-4)
    drift = 1000 + 50 * t + 20 * np.sin(2 * np.pi * t)  # slow against the 0.05 s window
    assert sm.noise_about_moving_average(t, drift)[0] < 0.1  # the window curvature of the sine: 0.06
    noise = np.random.default_rng(2).normal(0, 3.0, len(t))
    s, n = sm.noise_about_moving_average(t, drift + noise)
    assert abs(s - 3.0) < 0.1 and n > 0.9 * len(t)


def test_a_lattice_block_has_a_sharp_surface_and_a_ragged_one_does_not():
    f, d = _block()
    div_r = f.shift.div_r.to_numpy()[:f.n][f.ps.ordered()]  # the same div r as the fluid's eq. [21]
    sharp = sm.surface_sharpness(div_r, 1.4, 0.2)
    assert sharp["n_free_surface"] == 2 * (20 + 10) - 4 and sharp["surface_band_ratio"] == 0
    rng = np.random.default_rng(3)
    f, d = _block(perturb=lambda x: x + 0.3 * DX * rng.uniform(-1, 1, x.shape))
    div_r = f.shift.div_r.to_numpy()[:f.n][f.ps.ordered()]
    assert sm.surface_sharpness(div_r, 1.4, 0.2)["surface_band_ratio"] > 0


def test_the_surface_layer_of_a_lattice_block_is_one_row_thick_and_its_length_its_perimeter():
    """surface_thickness_rows: a 20 x 10 lattice block (no walls) has its outer row as surface (54
    particles) along a perimeter of ~2 (20 + 10) dx: one row. Two rows flagged: two. On a floor,
    the floor side is no free surface."""
    f, d = _block()
    x = f.ps.x.to_numpy()[:f.n][f.ps.ordered()]
    div_r = f.shift.div_r.to_numpy()[:f.n][f.ps.ordered()]
    h = f.ps.h
    length = sm.free_surface_length(x, np.zeros((0, 2)), DX, h)
    assert abs(length / (2 * (20 + 10) * DX) - 1.0) < 0.1, length / DX
    one = sm.surface_thickness_rows(x, np.zeros((0, 2)), div_r, 1.4, 0.2, DX, h)
    assert abs(one["surface_thickness_rows"] - 1.0) < 0.1, one
    lo, hi = x.min(axis=0), x.max(axis=0)
    edge = np.minimum(np.min(x - lo, axis=1), np.min(hi - x, axis=1))
    two = sm.surface_thickness_rows(x, np.zeros((0, 2)), np.where(edge < 1.5 * DX, 1.0, 2.0), 1.4, 0.2, DX, h)
    assert abs(two["surface_thickness_rows"] - 1.9) < 0.2, two  # 2 rows of a 20 x 10 block: 92 of ~60 dx
    # the same block standing on three rows of floor particles: only the top and the sides are surface
    fx = np.arange(lo[0] - 3 * DX, hi[0] + 3.5 * DX, DX)
    floor = np.array([(a, lo[1] - k * DX) for a in fx for k in (1, 2, 3)])
    on_floor = sm.free_surface_length(x, floor, DX, h)
    assert abs(on_floor / ((20 + 2 * 10) * DX) - 1.0) < 0.12, on_floor / DX


def test_shifter_classes_agree_with_the_fluid_solve_at_the_contact_lines_of_a_tank():
    """Dry wall particles (above the water line) are air for the fluid's div r; the Shifter must see
    the same div r, so the contact-line particle the pressure solve holds at P = 0 is free surface here
    too (with all walls counted it comes out near-surface and gets a full, normal shift)."""
    from taichi_fsi.fluid import PClass
    raw = {"name": "t", "domain": {"min": [-0.1, -0.1], "max": [0.3, 0.3]}, "resolution": {"dx": DX},
           "time": {"end": 1.0},
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [0.12, 0.08]}}}},
           "walls": {"tank": {"shape": {"box_outline": {"min": [0, 0], "max": [0.12, 0.16]}}, "open_top": True}},
           "shifting": {"scheme": "paper"}}
    cfg = build_scene(raw)
    f = FluidSolver(cfg, fluid_layout(cfg), wall_layout(cfg))
    f.surface.geometry(0.0)  # the fluid's div r and classes on the wet / dry verdict the Shifter reads
    f.shift.classify()
    inv = f.ps.ordered()
    fluid = f.ps.kind.to_numpy()[:f.n][inv] == 0
    cls = f.shift.cls.to_numpy()[:f.n][inv][fluid]
    x = f.ps.x.to_numpy()[:f.n][inv][fluid]
    surf = f.surface.cls.to_numpy()[:f.n][inv][fluid] == PClass.SURFACE
    np.testing.assert_allclose(f.shift.div_r.to_numpy()[:f.n][inv][fluid],
                               f.surface.div_r.to_numpy()[:f.n][inv][fluid], atol=1e-9)
    corner = (x[:, 1] > 0.07) & ((x[:, 0] < 0.01) | (x[:, 0] > 0.11))  # the two contact-line particles
    assert corner.sum() == 2 and np.all(surf[corner])
    assert np.all(cls[surf] == ShiftClass.FREE_SURFACE)
    assert np.all(cls[~surf] != ShiftClass.FREE_SURFACE)


@pytest.mark.parametrize("guard", [0.0, 1.0])
def test_the_wall_guard_keeps_a_shift_from_closing_the_gap_to_a_wall(guard):
    """A water block in a tank with its second column squeezed 0.4 dx towards the left wall: the
    first column, 1 dx from the wall row, is pushed towards the wall by the shift. With
    shifting.wall_guard = 1 (dx) no shifted particle may end closer than 1 dx to a wall particle;
    without the guard the first column does move closer (so the check can fail)."""
    raw = {"name": "t", "domain": {"min": [-0.1, -0.1], "max": [0.3, 0.3]}, "resolution": {"dx": DX},
           "time": {"end": 1.0}, "gravity": [0.0, 0.0],
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [0.1, 0.1]}}, "initial_pressure": "zero"}},
           "walls": {"tank": {"shape": {"box_outline": {"min": [0, 0], "max": [0.1, 0.2]}}, "open_top": True}},
           "shifting": {"scheme": "paper", "wall_guard": guard}}
    cfg = build_scene(raw)
    fl = fluid_layout(cfg)
    col1 = np.abs(fl.x[:, 0] - 1.5 * DX) < 1e-9
    fl.x[col1, 0] -= 0.4 * DX
    f = FluidSolver(cfg, fl, wall_layout(cfg))
    f.shift.classify()
    inv = f.ps.ordered()
    kind = f.ps.kind.to_numpy()[:f.n][inv]
    x = f.ps.x.to_numpy()[:f.n][inv]
    moved = x[kind == 0] + f.shift.dr.to_numpy()[:f.n][inv][kind == 0]
    xw = x[kind != 0]
    gap = np.min(np.linalg.norm(moved[:, None, :] - xw[None, :, :], axis=-1), axis=1)
    col0 = np.abs(x[kind == 0][:, 0] - 0.5 * DX) < 1e-9
    mid = col0 & (x[kind == 0][:, 1] > 2 * DX) & (x[kind == 0][:, 1] < 8 * DX)
    if guard > 0:
        assert gap.min() >= guard * DX * (1 - 1e-9)
    else:
        assert gap[mid].max() < DX * (1 - 1e-3)


@pytest.mark.parametrize("dx, end, bound", [
    (0.02, 2.0, 0.02),
    pytest.param(0.01, 5.0, 0.01, marks=pytest.mark.slow),  # the 5 s at the scene's resolution (~7 min)
])
def test_still_tank_with_the_papers_shifting_stays_still_and_flat(scene_path, dx, end, bound):
    """The still tank (its scene: shifting paper, dry walls as air, wall guard) stays still and flat:
    the largest speed over the run under `bound` sqrt(g H) (measured: dx = 2 cm, 2 s: 1.3 %; the
    scene's dx = 1 cm, 5 s: 0.78 %), the surface row within 0.1 dx, no particle lost."""
    from taichi_fsi.simulation import Simulation
    sim = Simulation.from_scene(scene_path("hydrostatic"), render=False, overrides={
        "time.end": end, "resolution.dx": dx})
    assert sim.cfg.shifting.scheme == "paper"
    summary = sim.run()
    assert summary["status"] == "ok", summary["message"]
    m = summary["metrics"]
    assert m["max_speed_run_over_sqrt_gH"] < bound, m
    assert m["surface_span_dx"] < 0.1, m
    assert m["particles_lost"] == 0


def test_the_shift_carries_a_uniform_stream_along_a_free_slip_floor_without_changing_its_speed():
    """Water streaming at U along the floor, its bottom row squeezed 0.3 dx towards the wall row, so the
    shift lifts it off the wall. The Taylor correction of the velocity, eq. [22], must see the floor as
    the pressure solve does, free slip (the wall particles' tangential velocity is the water's), so a
    uniform stream stays uniform: |u' - U| under 1e-9 U away from the side walls. With the walls' own
    velocity (0) in the gradient the floor reads as a no-slip shear layer of U over ~dx, and every shift
    off the wall adds speed: up to +1.5 % of U here in one shift, a pump that drove a film on the
    elastic gate's floor to 2.3 sqrt(2 g H)."""
    U = 2.0
    raw = {"name": "t", "domain": {"min": [-0.1, -0.1], "max": [0.5, 0.3]}, "resolution": {"dx": DX},
           "time": {"end": 1.0}, "gravity": [0.0, 0.0],
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [0.4, 0.08]}}, "initial_pressure": "zero"}},
           "walls": {"tank": {"shape": {"box_outline": {"min": [0, 0], "max": [0.4, 0.16]}}, "open_top": True}},
           "shifting": {"scheme": "paper"}}
    cfg = build_scene(raw)
    fl = fluid_layout(cfg)
    fl.x[np.abs(fl.x[:, 1] - 0.5 * DX) < 1e-9, 1] -= 0.3 * DX
    f = FluidSolver(cfg, fl, wall_layout(cfg))
    kind = f.ps.kind.to_numpy()
    v = f.ps.v.to_numpy()
    v[kind == 0] = (U, 0.0)
    f.ps.v.from_numpy(v)
    f.prepare(1e-9)  # the boundary's free-slip velocity of the step (u* = u at this dt)
    f.shift.classify()
    inv = f.ps.ordered()
    fluid = f.ps.kind.to_numpy()[:f.n][inv] == 0
    x = f.ps.x.to_numpy()[:f.n][inv][fluid]
    dr = f.shift.dr.to_numpy()[:f.n][inv][fluid]
    un = f.shift.v_new.to_numpy()[:f.n][inv][fluid]
    mid = (x[:, 0] > 0.1) & (x[:, 0] < 0.3)
    bottom = mid & (x[:, 1] < DX)
    assert dr[bottom, 1].min() > 1e-3 * DX  # the shift does lift the squeezed row off the wall
    assert np.abs(un[mid] - (U, 0.0)).max() < 1e-9 * U, np.abs(un[mid] - (U, 0.0)).max()
