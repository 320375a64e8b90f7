"""TLSPH solid: material law on one matrix, corrected reference gradients, deformation gradient and
stress against analysis, invariants (rest, momentum, energy) and the coarse oscillating plate."""
import math

import numpy as np
import pytest
import taichi as ti

from taichi_fsi.benchmarks import oscillating_plate as plate
from taichi_fsi.simulation import Simulation
from taichi_fsi.solid import cauchy_stress, pk1_stress, strain_energy, svk_pk1_stress

DX = 0.004  # coarse: 5 particles through the 20 mm plate


def _material(sim):
    m = sim.cfg.solids["plate"].material
    return m.lame_lambda, m.shear_modulus


def _free_plate(scene_path, **over):
    """The plate scene at dx = 4 mm without its clamp (a free body)."""
    o = {"resolution.dx": DX, "solids.plate.clamp": None, "time.end": 0.01}
    o.update(over)
    return Simulation.from_scene(scene_path("oscillating_plate"), overrides=o, render=False)


@ti.kernel
def _stress_of(F: ti.types.matrix(2, 2, float), lam: float, mu: float) -> ti.types.matrix(2, 2, float):
    return cauchy_stress(F, lam, mu)


@ti.kernel
def _pk1_of(F: ti.types.matrix(2, 2, float), lam: float, mu: float) -> ti.types.matrix(2, 2, float):
    return pk1_stress(F, lam, mu)


@ti.kernel
def _svk_of(F: ti.types.matrix(2, 2, float), lam: float, mu: float) -> ti.types.matrix(2, 2, float):
    return svk_pk1_stress(F, lam, mu)


@ti.kernel
def _energy_of(F: ti.types.matrix(2, 2, float), lam: float, mu: float) -> float:
    return strain_energy(F, lam, mu)


def _hooke_euler_almansi(F, lam, mu):
    Fi = np.linalg.inv(F)
    E = 0.5 * (F.T @ F - np.eye(2))
    e = Fi.T @ E @ Fi
    return lam * np.trace(e) * np.eye(2) + 2 * mu * e


def test_material_law_on_one_matrix_matches_hooke_and_the_piola_transform():
    lam, mu = 2.0e6, 0.7e6
    F = np.array([[1.03, 0.02], [-0.01, 0.98]])
    sig = _stress_of(ti.Matrix(F), lam, mu).to_numpy()
    assert np.allclose(sig, _hooke_euler_almansi(F, lam, mu), rtol=1e-12, atol=1e-6)
    P = _pk1_of(ti.Matrix(F), lam, mu).to_numpy()
    assert np.allclose(P, np.linalg.det(F) * sig @ np.linalg.inv(F).T, rtol=1e-12, atol=1e-6)
    assert np.abs(_pk1_of(ti.Matrix(np.eye(2)), lam, mu).to_numpy()).max() == 0.0


def test_saint_venant_kirchhoff_stress_is_the_derivative_of_the_stored_energy():
    lam, mu = 2.0e6, 0.7e6
    F = np.array([[1.05, 0.03], [-0.02, 0.97]])
    P = _svk_of(ti.Matrix(F), lam, mu).to_numpy()
    num = np.zeros((2, 2))
    eps = 1e-6
    for i in range(2):
        for j in range(2):
            d = np.zeros((2, 2))
            d[i, j] = eps
            num[i, j] = (_energy_of(ti.Matrix(F + d), lam, mu) - _energy_of(ti.Matrix(F - d), lam, mu)) / (2 * eps)
    assert np.allclose(P, num, rtol=1e-6)
    # and it agrees with the Euler-Almansi Hooke law to first order in the strain
    Fs = np.eye(2) + 1e-5 * np.array([[1.0, 0.4], [0.2, -0.6]])
    Ph = _pk1_of(ti.Matrix(Fs), lam, mu).to_numpy()
    assert np.abs(_svk_of(ti.Matrix(Fs), lam, mu).to_numpy() - Ph).max() < 1e-4 * np.abs(Ph).max()


@pytest.mark.parametrize("order", [1, 2])
def test_corrected_reference_gradient_is_exact_for_linear_fields_and_order_2_for_quadratic(scene_path, order):
    sim = _free_plate(scene_path, **{"solid_solver.gradient_order": order})
    s = sim.solid
    X = s._X0_np
    start, nb, G = s.nb_start.to_numpy(), s.nb.to_numpy()[:s.n_pairs], s.G.to_numpy()[:s.n_pairs]
    a = np.repeat(np.arange(s.n), np.diff(start))

    def grad(f):
        out = np.zeros((s.n, 2))
        np.add.at(out, a, (f[nb] - f[a])[:, None] * G)
        return out
    lin = 0.3 + 2.0 * X[:, 0] - 5.0 * X[:, 1]
    assert np.abs(grad(lin) - [2.0, -5.0]).max() < 1e-9  # everywhere, edges and corners included
    quad = 40.0 * X[:, 0] * X[:, 1] + 25.0 * X[:, 1] ** 2
    exact = np.stack([40.0 * X[:, 1], 40.0 * X[:, 0] + 50.0 * X[:, 1]], 1)
    err = np.abs(grad(quad) - exact).max()
    if order == 2:
        assert err < 1e-9
    else:  # the centroid error at the free surfaces: about (0.5 dx) * 40
        assert err > 0.05


def test_uniform_stretch_gives_the_exact_constant_F_and_the_hooke_stress(scene_path):
    sim = _free_plate(scene_path)
    s = sim.solid
    F0 = np.array([[1.002, 0.0], [0.0, 0.999]])
    s.u.from_numpy(s._X0_np @ (F0 - np.eye(2)).T)
    s._stress()
    F = s.F.to_numpy()
    assert np.abs(F - F0).max() < 1e-12  # every particle (interior and surface)
    sig = s.snapshot()["sigma"]
    lam, mu = _material(sim)
    ref = _hooke_euler_almansi(F0, lam, mu)
    assert abs(ref[0, 0]) > 1e3
    assert np.abs(sig - ref).max() < 1e-9 * abs(ref).max()


def test_rigid_rotation_gives_zero_stress(scene_path):
    sim = _free_plate(scene_path)
    s = sim.solid
    th = 0.6  # a large rotation: a linear strain measure would give ~ mu th^2 / 2 ~ 1e5 Pa
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    s.u.from_numpy(s._X0_np @ (R - np.eye(2)).T)
    sig = s.snapshot()["sigma"]
    _, mu = _material(sim)
    assert np.abs(sig).max() < 1e-9 * mu


def test_a_solid_point_probe_reads_the_corner_of_a_rotated_body_not_the_particle_inside_it(scene_path):
    """solid_point carries the nearest particle's displacement to the material point by its F: exact for a
    rigid motion. The plate's corner (0.2, 0.01) has no particle on it (the 4 mm lattice's nearest is 2 mm
    inside on each axis): that particle's own displacement misses the corner's by th x 2.8 mm."""
    corner = [0.2, 0.01]
    sim = _free_plate(scene_path, **{"probes.corner": {"kind": "solid_point", "body": "plate", "at": corner}})
    s = sim.solid
    th, c = 0.6, np.array([0.003, -0.002])
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    u = s._X0_np @ (R - np.eye(2)).T + c
    s.u.from_numpy(u)
    sim._probes.sample(sim.t, force=True)
    p = sim.probes()
    exact = (R - np.eye(2)) @ np.array(corner) + c
    got = np.array([p["corner_ux"][-1], p["corner_uy"][-1]])
    inner = s.u.to_numpy()[s.nearest_particle("plate", corner)]  # that particle's own displacement
    assert np.abs(got - exact).max() < 1e-12
    assert np.abs(inner - exact).max() > 1e-3  # the particle 2 mm inside on each axis


def test_a_body_at_rest_stays_at_rest(scene_path):
    sim = Simulation.from_scene(scene_path("oscillating_plate"), render=False, overrides={
        "resolution.dx": DX, "solids.plate.initial_velocity": {"none": None}})
    s = sim.solid
    s.advance(s.stable_dt(), 300)
    assert np.abs(s.u.to_numpy()).max() == 0.0
    assert np.abs(s.v.to_numpy()).max() == 0.0
    assert s.health() is None


def test_a_free_body_keeps_its_momentum_to_rounding(scene_path):
    sim = _free_plate(scene_path, **{"solids.plate.initial_velocity": {"uniform": {"value": [0.3, -0.2]}}})
    s = sim.solid
    rng = np.random.default_rng(0)
    s.u.from_numpy(1e-4 * rng.standard_normal((s.n, 2)))  # so that internal and viscous forces act
    p0 = s.momentum()
    v0 = s.v.to_numpy().copy()
    s.advance(s.stable_dt(), 200)
    p1 = s.momentum()
    assert np.abs(s.v.to_numpy() - v0).max() > 1e-3  # the forces were not zero
    mass = sim.cfg.solids["plate"].material.density * sim.cfg.dx ** 2 * s.n
    assert np.abs(p1 - p0).max() < 1e-12 * mass * 0.3
    assert np.allclose(p0, mass * np.array([0.3, -0.2]), rtol=1e-12)


def test_the_sub_steps_in_one_launch_give_the_per_step_launches_bits(scene_path):
    """A small body runs a fluid step's sub-steps in one serial launch (SolidSolver._steps_serial), a large
    one launches each sub-step's two parallel passes (_step): the same passes in the same order, so the same
    numbers bit for bit, on a plate moving, deforming and damped (artificial viscosity on)."""
    sim = _free_plate(scene_path, **{"solids.plate.initial_velocity": {"uniform": {"value": [0.3, -0.2]}},
                                     "solid_solver.artificial_viscosity": {"alpha": 1.0, "beta": 0.0}})
    s = sim.solid
    assert s.viscous
    rng = np.random.default_rng(1)
    u0, v0 = 1e-4 * rng.standard_normal((s.n, 2)), s.v.to_numpy().copy()
    dt, g = s.stable_dt(), s.gravity
    out = []
    for run in ("serial", "per step"):
        s.u.from_numpy(u0)
        s.v.from_numpy(v0)
        if run == "serial":
            s._steps_serial(dt, *g, 50)
        else:
            for _ in range(50):
                s._step(dt, *g)
        out.append((s.u.to_numpy(), s.v.to_numpy()))
    assert np.abs(out[0][1] - v0).max() > 1e-3  # the forces acted
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


@pytest.mark.parametrize("clamp", ["fixed", "mirror"])
def test_coarse_plate_period_amplitude_and_energy_against_thin_plate_theory(scene_path, clamp):
    sim = Simulation.from_scene(scene_path("oscillating_plate"), render=False, overrides={
        "resolution.dx": DX, "time.end": 0.28, "solids.plate.clamp_condition": clamp,
        "solids.plate.clamp.box.min": [-0.012, -0.01]})  # 3 layers: the ghosts fill the 2.4 dx support
    summary = sim.run()
    assert summary["status"] == "ok", summary["message"]
    assert summary["stages"] == ["solid"]
    assert summary["particles"]["fluid"] == 0
    m = summary["metrics"]
    th = plate.theory(sim.cfg)
    assert m["period_theory"] == pytest.approx(0.2541, abs=2e-4)  # METHOD.md 6, from the scene
    assert th["amplitude"] / th["L"] == pytest.approx(0.115, abs=1e-3)
    assert m["half_periods_measured"] >= 2
    assert abs(m["period_error"]) < 0.06 or clamp == "fixed"
    assert abs(m["amplitude_error"]) < 0.05
    assert abs(m["energy_drift"]) < 0.02
    snap = sim.solid.snapshot()
    assert np.abs(snap["u"][snap["clamped"] == 1]).max() == 0.0  # the clamp itself never moves
    # the second-order clamp: 3.1 % at dx = 4 mm; a fixed clamp acts ~1.7 dx inside the clamp box: 6.9 %
    assert abs(m["period_error"]) < {"mirror": 0.04, "fixed": 0.08}[clamp]


def _obstacle_scene(dx, clamp):
    """The elastic obstacle of scenes/elastic_baffle.yaml alone, lying along x, clamped at x <= 0 by a
    9.6 mm deep clamp (no multiple of dx), under a uniform body force of 1 m/s^2 across it."""
    from taichi_fsi.config import build_scene
    return build_scene({
        "name": "obstacle", "domain": {"min": [-0.03, -0.1], "max": [0.15, 0.1]},
        "resolution": {"dx": dx}, "time": {"end": 0.66}, "gravity": [0.0, -1.0],
        "solids": {"obstacle": {"shape": {"box": {"min": [0.0, -0.006], "max": [0.08, 0.006]}},
                                "clamp": {"box": {"min": [-0.0096, -0.006], "max": [0.0, 0.006]}},
                                "clamp_condition": clamp,
                                "material": {"density": 2500, "youngs_modulus": 1.0e6, "poisson": 0.0}}},
        "probes": {"tip": {"kind": "solid_point", "body": "obstacle", "at": [0.08, 0.0]}},
        "output": {"every": 0.05, "frames": False, "video": False},
        "stability": {"energy_growth": 1.0e9}})  # the load does work: no energy budget


def test_a_clamp_is_filled_on_its_bodys_lattice_one_spacing_from_the_body():
    from taichi_fsi.geometry import solid_layout
    for dx in (0.003, 0.0015, 0.00075):
        lay = solid_layout(_obstacle_scene(dx, "fixed"))
        x, cl = lay.x, lay.extra["clamped"] == 1
        assert abs(x[~cl, 0].min() - x[cl, 0].max() - dx) < 1e-9 * dx, dx  # was 1.2 / 1.4 / 1.75 dx
        assert -x[cl, 0].min() <= 0.0096 + 1e-12 and -x[cl, 0].min() > 0.0096 - dx


@pytest.mark.parametrize("solid_dx", [0.002, 0.0016667, 0.001])
def test_every_mirror_ghost_of_the_gate_meets_its_body_particle_across_the_lattice_face(scene_path, solid_dx):
    """The 79 mm x 5 mm gate is no multiple of 2 or 1.667 mm: its lattice ends short of the box face. Mirrored
    across the box face (the old code) no ghost met a body particle, the clamp held U = 0 with
    stress-free particles, a hinge: the static tip deflection under a sideways load was +83 % at 2 mm
    (1.65 mm against the plane-strain beam's 0.90 mm) and +76 % at 1.667 mm under a ~40 mm load (63.8 mm
    against the elastica's 36.3 mm); at 1 mm, where the faces agree, +3.7 % and +3 %."""
    from taichi_fsi.config import load_scene
    from taichi_fsi.geometry import solid_layout
    from taichi_fsi.solid import mirror_partners
    cfg, _ = load_scene(scene_path("dam_break_elastic_gate"), overrides=[
        "solids.gate.clamp_condition=mirror", f"resolution.solid_dx={solid_dx}"])
    lay = solid_layout(cfg)
    cl = lay.extra["clamped"] == 1
    ghost_of, mirror_of = mirror_partners(cfg, lay.x, lay.block, lay.extra["clamped"])
    assert cl.sum() > 0 and np.all(ghost_of[cl] >= 0)
    body, ghost = lay.x[ghost_of[cl]], lay.x[cl]
    face = lay.x[~cl, 1].max() + 0.5 * solid_dx  # the body lattice's top face
    assert np.allclose(ghost[:, 0], body[:, 0]) and np.allclose(ghost[:, 1] - face, face - body[:, 1])
    assert np.all(mirror_of[ghost_of[cl]] == np.nonzero(cl)[0])


@pytest.mark.parametrize("clamp, bound", [("mirror", 0.2), ("fixed", 0.35)])
def test_the_clamped_obstacle_bends_like_a_beam_under_a_uniform_load(clamp, bound):
    """Static tip deflection (the mean of the undamped oscillation from rest) against the cantilever
    q L^4 / 8 EI plus shear (1.086 mm), at dx = 3 mm (4 particles through the 12 mm obstacle).
    Measured: mirror +14 %, fixed +26 % (at 1.5 mm: -1.3 % and +10 %). On its own lattice the 9.6 mm
    clamp stood 1.2 dx off the body: +44 % fixed, and the mirror ghosts missed their images (8 mm)."""
    err = _obstacle_static_error(0.003, clamp)
    assert abs(err) < bound, err


def _obstacle_static_error(dx, clamp):
    """Relative error of the obstacle's static tip deflection against the cantilever with shear."""
    sim = Simulation(_obstacle_scene(dx, clamp), render=False)
    sim.run()
    uy = sim.probes()["tip_uy"]
    q, EI, L = 2500 * 0.012 * 1.0, 1.0e6 * 0.012 ** 3 / 12, 0.08
    beam = q * L ** 4 / (8 * EI) * (1 + 4 * EI / (5 / 6 * 0.5e6 * 0.012 * L ** 2))
    return -np.mean(uy) / beam - 1


def test_the_baffle_scenes_obstacle_bends_like_a_beam_at_the_scenes_solid_spacing(scene_path):
    """The scene's own solid spacing and clamp (scenes/elastic_baffle.yaml: solid_dx = 1.5 mm, 8 particles
    through the 12 mm, mirror clamp) must give the beam's static deflection within 5 %: measured -0.5 %. On the
    water's 3 mm lattice (the scene until session 10) it is +12.9 %, and the coupled first peak sat at the top of
    the published spread (48.8-50.7 mm; at 1.5 mm 42.4-45.2 mm over three runs, session 10)."""
    from taichi_fsi.config import load_scene
    cfg = load_scene(scene_path("elastic_baffle"))[0]
    err = _obstacle_static_error(cfg.solid_dx, cfg.solids["baffle"].clamp_condition)
    assert abs(err) < 0.05, err


def test_the_gate_carries_the_mass_of_its_box_whatever_its_lattice_leaves_out(scene_path):
    """The 79 x 5 mm gate on a 2 mm lattice is 2 x 39 particles (3.12e-4 m^2 against the box's 3.95e-4).
    The body's particles carry the box's mass, shared equally: its momentum at a uniform velocity is
    density x box area x v, the gate's real mass, not density x solid_dx^2 per particle (79 % of it)."""
    v = np.array([0.3, -0.2])
    sim = Simulation.from_scene(scene_path("dam_break_elastic_gate"), render=False, overrides={
        "fluids": {}, "walls": {}, "probes": {}, "time.end": 0.01, "resolution.solid_dx": 0.002,
        "solids.gate.initial_velocity": {"uniform": {"value": v.tolist()}}})
    s = sim.solid
    box_mass = 1100.0 * 0.005 * 0.079
    n_body = int((s._clamped_np == 0).sum())
    assert n_body == 78
    assert np.allclose(s.momentum(), box_mass * v, rtol=1e-12)
    assert abs(1100.0 * 0.002 ** 2 * n_body / box_mass - 0.79) < 0.005
