"""ISPH fluid (METHOD.md 2): the PPE operator and PCG against analysis, the projection, a still tank.

Coarse and fast: every scene here has at most a few thousand particles.
"""
import numpy as np
import pytest

from taichi_fsi.config import build_scene
from taichi_fsi.geometry import fluid_layout, wall_layout


def _box_scene(n, h_factor=1.3, gravity=(0.0, 0.0), walls=False, extra=None):
    """A unit square of fluid, n x n particles (optionally in a tank)."""
    dx = 1.0 / n
    raw = {"name": "box", "domain": {"min": [-0.2, -0.2], "max": [1.2, 1.2]},
           "resolution": {"dx": dx, "h_factor": h_factor}, "time": {"end": 1.0}, "gravity": list(gravity),
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [1, 1]}}, "initial_pressure": "zero"}},
           "shifting": {"scheme": "none"},
           "fluid_solver": {"pcg": {"tol": 1e-10, "max_iter": 5000, "preconditioner": "jacobi"},
                            "density_invariance": 0.0}}  # the operator and b = -(rho/dt) div u* alone
    if walls:
        raw["walls"] = {"t": {"shape": {"box_outline": {"min": [0, 0], "max": [1, 1.0]}}, "open_top": True}}
    raw.update(extra or {})
    return build_scene(raw)


def _solver(cfg):
    from taichi_fsi.fluid import FluidSolver
    return FluidSolver(cfg, fluid_layout(cfg), wall_layout(cfg))


_SOLVERS = {}


def _tank(n):
    """A unit square of water, n x n, in a tank (walls on three sides); one solver per n for the
    whole module (each FluidSolver compiles its own kernels)."""
    if n not in _SOLVERS:
        cfg = _box_scene(n, h_factor=1.3, walls=True,
                         extra={"fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [1, 1]}},
                                                 "initial_pressure": "zero", "dynamic_viscosity": 0.0}}})
        _SOLVERS[n] = _solver(cfg)
    return _SOLVERS[n]


def _set_poisson_problem(fs, dirichlet, rhs, p_dirichlet):
    """Classes: Dirichlet where `dirichlet` (values p_dirichlet), interior elsewhere; b = rhs (+ Dirichlet)."""
    from taichi_fsi.fluid import Kind, PClass
    cls = np.where(dirichlet, int(PClass.SURFACE), int(PClass.INTERIOR)).astype(np.int32)
    cls[fs.ps.kind.to_numpy()[:fs.n] != int(Kind.FLUID)] = int(PClass.IDLE)  # walls out of the problem
    fs.surface.cls.from_numpy(_pad(cls, fs.surface.cls.shape[0]))
    fs.ps.p.from_numpy(_pad(np.where(dirichlet, p_dirichlet, 0.0), fs.ps.p.shape[0]))
    # b from the kernel (Dirichlet values included), then replace the divergence part by rhs
    fs.visc.us.fill(0.0)
    fs.ppe.assemble(1.0)
    b = fs.ppe.b.to_numpy()[:fs.n]
    fs.ppe.b.from_numpy(_pad(np.where(dirichlet, 0.0, b + rhs), fs.ppe.b.shape[0]))


def _pad(a, n):
    out = np.zeros((n,) + a.shape[1:], a.dtype)
    out[:len(a)] = a
    return out


def _manufactured_error(n):
    """-lap phi = f on the unit square, phi = sin(pi x) sin(pi y) (+ x y), Dirichlet on 3 outer layers."""
    fs = _tank(n)
    fs.ps.x.from_numpy(fs.ps.x.to_numpy())  # positions are the lattice (nothing has moved)
    fs.ps.rebuild()
    x = fs.ps.xs.to_numpy()[:fs.n]
    phi = np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]) + x[:, 0] * x[:, 1]
    f = 2 * np.pi ** 2 * np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1])
    edge = np.minimum.reduce([x[:, 0], x[:, 1], 1 - x[:, 0], 1 - x[:, 1]])
    dirichlet = edge < 3.0 / n  # 3 outer layers (walls lie outside: edge < 0, made IDLE)
    _set_poisson_problem(fs, dirichlet, fs.rho * f, fs.rho * phi)  # A is rho * (-lap)
    fs.ps.p.from_numpy(_pad(np.where(dirichlet, fs.rho * phi, 0.0), fs.ps.p.shape[0]))
    it, rel, ok = fs.pcg.solve()
    assert ok, (it, rel)
    p = fs.ps.p.to_numpy()[:fs.n] / fs.rho
    inner = ~dirichlet
    return np.max(np.abs(p[inner] - phi[inner])) / np.max(np.abs(phi))


def test_pcg_solves_manufactured_poisson_and_error_falls_with_dx():
    e1 = _manufactured_error(16)
    e2 = _manufactured_error(32)
    assert e2 < 0.02
    assert e2 < 0.5 * e1, (e1, e2)


def test_the_pcg_dot_products_are_summed_in_a_fixed_order():
    """r.r and r.z of the PCG are sums in an order that does not depend on how the threads run: each
    particle's term into a field, then on one thread chunks of RED_CHUNK terms and the chunk sums in
    order (within a chunk the order is the one the compiler fixed: Taichi's fast math lets LLVM vectorise
    the loop). A parallel atomic sum adds in the order the threads happen to run, and two runs of the
    elastic gate drifted apart from the last bit at ~0.05 s to millimetres by 0.1 s. Checked: the sums
    against numpy's, and the same bits at every repetition."""
    from taichi_fsi.fluid.pcg import RED_CHUNK
    fs = _tank(32)
    n = fs.n
    rng = np.random.default_rng(4)
    fs.surface.geometry(1e-3)
    fs.surface.classify_boundary()
    fs.ppe.assemble(1e-3)
    fs.ppe.b.from_numpy(_pad(rng.normal(size=n) * 1e3 * (fs.ppe.b.to_numpy()[:n] != 0), fs.ppe.b.shape[0]))
    fs.ps.p.from_numpy(_pad(rng.normal(size=n), fs.ps.p.shape[0]))
    fs.pcg.start()
    r, z = fs.pcg.r.to_numpy()[:n], fs.pcg.z.to_numpy()[:n]
    rr, rz = float(fs.pcg.red[2]), float(fs.pcg.red[1])
    assert fs.pcg.n_chunks == -(-n // RED_CHUNK) > 4
    assert abs(rr - float(np.sum(r * r))) < 1e-12 * rr
    assert abs(rz - float(np.sum(r * z))) < 1e-12 * abs(rz)
    for _ in range(3):  # the same bits every time
        fs.pcg._reduce_into(2, 1)
        assert float(fs.pcg.red[2]) == rr and float(fs.pcg.red[1]) == rz


def _jittered(fs, seed, amount, classify=False):
    """Move fs's fluid particles off the lattice by a seeded uniform [-amount, amount] dx, then bin
    them and build this state's PPE (rows, classes, pair list). Returns the generator for more draws."""
    from taichi_fsi.fluid import Kind
    rng = np.random.default_rng(seed)
    x = fs.ps.x.to_numpy()
    fluid = fs.ps.kind.to_numpy() == int(Kind.FLUID)
    x[fluid] += rng.uniform(-amount, amount, size=(fluid.sum(), 2)) * fs.ps.dx
    fs.ps.x.from_numpy(x)
    fs.ps.xs.from_numpy(x)
    fs.ps.rebuild()
    fs.surface.geometry(1e-3)
    if classify:
        fs.surface.classify_boundary()
    fs.ppe.assemble(1e-3)
    return rng


def test_matrix_free_operator_is_symmetric_and_positive():
    fs = _tank(16)
    rng = _jittered(fs, 1, 0.15)  # off the lattice, so the lattice symmetry does not hide an asymmetry
    unknown = np.isin(fs.surface.cls.to_numpy()[:fs.n], [0, 1, 3])
    assert unknown.sum() > 0.5 * fs.n_fluid
    a = rng.normal(size=fs.n) * unknown
    b = rng.normal(size=fs.n) * unknown
    Aa = fs.apply_operator(a)
    Ab = fs.apply_operator(b)
    assert abs(b @ Aa - a @ Ab) < 1e-10 * abs(b @ Aa)
    assert a @ Aa > 0 and b @ Ab > 0


def test_the_ppe_pair_list_holds_each_rows_neighbours_and_its_grid_fallback_gives_the_same_product():
    """The CG product walks a per-step list of each PPE row's neighbours with their weights w_ab
    (neighbors.PairList): it must hold exactly the brute-force pairs inside the support that take part in
    the solve, and a row that overflows the list (visited through the cell grid instead, the weight
    evaluated from the positions) must give the same product to round-off (the compiler may order a
    product's last bits differently when the weight is evaluated inside it)."""
    from taichi_fsi.fluid import PClass
    from taichi_fsi.neighbors import brute_force_pairs
    fs = _tank(16)
    rng = _jittered(fs, 7, 0.2)
    n = fs.n
    cls = fs.surface.cls.to_numpy()[:n]
    unknown = np.isin(cls, [PClass.INTERIOR, PClass.BLEND, PClass.BOUNDARY])
    count = fs.ppe.pairs.count.to_numpy()[:n]
    index = fs.ppe.pairs.index.to_numpy()[:n]
    pairs = brute_force_pairs(fs.ps.xs.to_numpy()[:n], 2.0 * fs.ps.h)
    for i in np.flatnonzero(unknown):
        want = sorted(j for (a, j) in pairs if a == i and cls[j] != PClass.IDLE)
        assert count[i] <= fs.ppe.pairs.per_row
        assert sorted(index[i, :count[i]].tolist()) == want
    assert fs.ppe.pairs.overflowed(n) == 0
    v = rng.normal(size=n) * unknown
    listed = fs.apply_operator(v)
    over = count.copy()
    over[unknown] = fs.ppe.pairs.per_row + 1  # every unknown row "overflowed": the grid visits it
    fs.ppe.pairs.count.from_numpy(np.concatenate([over, fs.ppe.pairs.count.to_numpy()[n:]]).astype(np.int32))
    assert fs.ppe.pairs.overflowed(n) == int(unknown.sum())
    through_grid = fs.apply_operator(v)
    assert np.allclose(listed, through_grid, rtol=1e-12, atol=1e-12 * np.abs(listed).max())
    assert np.abs(listed).max() > 0


def test_the_steps_pair_list_holds_every_neighbour_with_its_kernel_gradient():
    """The geometry pass records every particle's neighbours inside the support at r* with grad W and r^2
    (ParticleSet.pairs), which the boundary classes, the PPE rows, the correction and the coupling read
    instead of the grid: the brute-force pairs, grad W of the kernel module's numpy twin, |r|^2."""
    from taichi_fsi.neighbors import brute_force_pairs
    from taichi_fsi.sph_kernel import dw_dr_np
    fs = _tank(16)
    rng = _jittered(fs, 3, 0.2)
    n, h = fs.n, fs.ps.h
    saved = fs.ps.v.to_numpy(), fs.ps.p.to_numpy()  # the module's shared tank: its own state, restored at the end
    fs.ps.v.from_numpy(rng.normal(size=saved[0].shape))  # u* with a divergence and Dirichlet values: b != 0
    fs.ps.p.from_numpy(rng.normal(size=saved[1].shape))
    fs.surface.geometry(0.0)
    x = fs.ps.xs.to_numpy()[:n]
    pl = fs.ps.pairs
    count = pl.count.to_numpy()[:n]
    index, grad, r2 = pl.index.to_numpy()[:n], pl.grad.to_numpy()[:n], pl.weight.to_numpy()[:n]
    pairs = brute_force_pairs(x, 2.0 * h)
    assert pl.overflowed(n) == 0
    for i in range(n):
        js = index[i, :count[i]]
        assert sorted(js.tolist()) == sorted(j for (a, j) in pairs if a == i)
        rab = x[i] - x[js]
        r = np.linalg.norm(rab, axis=1)
        assert np.allclose(r2[i, :count[i]], r * r, rtol=1e-12)
        want = (dw_dr_np(r, h) / r)[:, None] * rab
        assert np.allclose(grad[i, :count[i]], want, rtol=1e-10, atol=1e-12 * np.abs(want).max())
    # a row that overflowed its list is visited through the grid: the same PPE rows
    fs.surface.classify_boundary()
    fs.ppe.assemble(1e-3)
    b_listed, d_listed = fs.ppe.b.to_numpy()[:n], fs.ppe.diag.to_numpy()[:n]
    pl.count.from_numpy(np.full(pl.count.shape[0], pl.per_row + 1, np.int32))
    fs.surface.classify_boundary()
    fs.ppe.assemble(1e-3)
    assert pl.overflowed(n) == n
    assert np.allclose(fs.ppe.b.to_numpy()[:n], b_listed, rtol=1e-12, atol=1e-12 * np.abs(b_listed).max())
    assert np.allclose(fs.ppe.diag.to_numpy()[:n], d_listed, rtol=1e-12)
    assert np.abs(b_listed).max() > 0
    fs.ps.v.from_numpy(saved[0])
    fs.ps.p.from_numpy(saved[1])


def test_the_two_level_preconditioner_is_jacobi_plus_the_exact_galerkin_coarse_solve_on_the_cells():
    """fluid_solver.pcg.preconditioner: two_level (taichi_fsi/coarse.py): z = D^-1 r + P (P^T A P)^-1 P^T r
    with P piecewise constant on the neighbour grid's cells, checked against a dense numpy build of A
    on a jittered tank; then a Poisson problem held at the top only converges to the same solution as
    with Jacobi in fewer iterations."""
    from taichi_fsi.fluid import PClass
    cfg = _box_scene(16, h_factor=1.3, walls=True,
                     extra={"fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [1, 1]}},
                                             "initial_pressure": "zero", "dynamic_viscosity": 0.0}},
                            "fluid_solver": {"pcg": {"tol": 1e-10, "max_iter": 5000,
                                                     "preconditioner": "two_level"}, "density_invariance": 0.0}})
    fs = _solver(cfg)
    rng = _jittered(fs, 3, 0.15, classify=True)
    n = fs.n
    cls = fs.surface.cls.to_numpy()[:n]
    unknown = np.isin(cls, [PClass.INTERIOR, PClass.BLEND, PClass.BOUNDARY])
    idx = np.flatnonzero(unknown)
    A = np.stack([fs.apply_operator(np.eye(n)[i])[idx] for i in idx], axis=1)
    xs = fs.ps.xs.to_numpy()[:n][idx]
    g = fs.ps.grid
    cx = np.minimum(np.floor((xs[:, 0] - g.lo[0]) / g.cell_size).astype(int), g.nx - 1)
    cy = np.minimum(np.floor((xs[:, 1] - g.lo[1]) / g.cell_size).astype(int), g.ny - 1)
    cells, of = np.unique(cx * g.ny + cy, return_inverse=True)
    P = np.zeros((len(idx), len(cells)))
    P[np.arange(len(idx)), of] = 1.0
    assert 10 < len(cells) < len(idx)
    b = np.zeros(n)
    b[idx] = rng.normal(size=len(idx))
    want = b[idx] / np.diag(A) + P @ np.linalg.solve(P.T @ A @ P, P.T @ b[idx])
    assert fs.pcg.M.prepare()
    fs.ppe.b.from_numpy(_pad(b, fs.ppe.b.shape[0]))
    fs.ps.p.fill(0.0)
    fs.pcg.start()  # r = b, z = M^-1 r
    z = fs.pcg.z.to_numpy()[:n]
    assert np.abs(z[idx] - want).max() < 1e-9 * np.abs(want).max()
    assert int(fs.pcg.M.info[0]) == len(cells)
    # a Poisson problem held at the top only (the slow, tank-wide mode Jacobi needs many iterations
    # for): the same solution as Jacobi's in fewer iterations
    jac = _tank(16)
    for solver in (jac, fs):  # back onto the lattice (earlier tests jitter the shared solver too)
        lat = np.concatenate([fluid_layout(solver.cfg).x, wall_layout(solver.cfg).x])
        solver.ps.x.from_numpy(_pad(lat[solver.ps.oid.to_numpy()[:solver.n]], solver.ps.x.shape[0]))
    sol = {}
    for name, solver in (("jacobi", jac), ("two_level", fs)):
        solver.ps.xs.from_numpy(solver.ps.x.to_numpy())
        solver.ps.rebuild()
        xx = solver.ps.xs.to_numpy()[:solver.n]
        phi = np.sin(np.pi * xx[:, 0]) * np.sin(np.pi * xx[:, 1]) + xx[:, 0] * xx[:, 1]
        f = 2 * np.pi ** 2 * np.sin(np.pi * xx[:, 0]) * np.sin(np.pi * xx[:, 1])
        dirichlet = xx[:, 1] > 1.0 - 3.0 / 16  # held at the top only, as a tank's free surface
        _set_poisson_problem(solver, dirichlet, solver.rho * f, solver.rho * phi)
        solver.ps.p.from_numpy(_pad(np.where(dirichlet, solver.rho * phi, 0.0), solver.ps.p.shape[0]))
        it, rel, ok = solver.pcg.solve()
        assert ok, (name, it, rel)
        order = np.lexsort((xx[:, 1], xx[:, 0]))
        sol[name] = (it, (solver.ps.p.to_numpy()[:solver.n] / solver.rho)[order])
    assert np.abs(sol["two_level"][1] - sol["jacobi"][1]).max() < 1e-7
    # 31 against 55 here (16 x 16, to 1e-10); the gap grows with the problem (dam break: 12 against 71)
    assert sol["two_level"][0] < 0.65 * sol["jacobi"][0], (sol["two_level"][0], sol["jacobi"][0])


def test_projection_drives_divergence_of_random_field_down():
    """A smooth random velocity field (random low modes) in the tank: interior div u falls >= 30x."""
    fs = _tank(32)
    from taichi_fsi.fluid import Kind
    rng = np.random.default_rng(2)
    x = fs.ps.x.to_numpy()[:fs.n]
    v = np.zeros((fs.n, 2))
    for _ in range(6):
        k = rng.integers(1, 3, size=2)
        ph = rng.uniform(0, 2 * np.pi, size=2)
        amp = rng.normal(size=2) * 0.01
        v[:, 0] += amp[0] * np.sin(np.pi * k[0] * x[:, 0] + ph[0]) * np.cos(np.pi * k[1] * x[:, 1])
        v[:, 1] += amp[1] * np.cos(np.pi * k[1] * x[:, 0]) * np.sin(np.pi * k[0] * x[:, 1] + ph[1])
    fluid = fs.ps.kind.to_numpy()[:fs.n] == int(Kind.FLUID)
    v[~fluid] = 0.0
    fs.ps.v.from_numpy(_pad(v, fs.ps.v.shape[0]))

    inner = fluid & np.all((x > 0.25) & (x < 0.75), axis=1)  # away from walls and surface

    def div_rms():
        fs.surface.geometry(0.0)  # u* = u (no gravity, no viscosity, dt = 0)
        fs.surface.classify_boundary()
        fs.ppe.assemble(1.0)  # b = -rho div u
        return np.sqrt(np.mean(fs.ppe.b.to_numpy()[:fs.n][inner] ** 2)) / fs.rho

    d0 = div_rms()
    fs.surface.geometry(1e-6)
    fs.surface.classify_boundary()
    fs.ppe.assemble(1e-6)
    fs.pcg.solve()
    fs.finish_pressure()
    # u^{n+1} at r* (no advection): apply the correction without moving
    x_before = fs.ps.x.to_numpy()
    fs.correction.apply(1e-6)
    fs.ps.x.from_numpy(x_before)
    d1 = div_rms()
    # an approximate projection (Morris Laplacian, not div of the discrete gradient): ~70x at dx = 1/32
    assert d1 < d0 / 30.0, (d0, d1)


def test_coarse_hydrostatic_tank_keeps_bottom_pressure_and_has_no_solid(scene_path):
    """Fluid-only scene: no solid stage or fields. Still water, dx = 2 cm, 0.3 s: the bottom
    pressure stays within 2 % of rho g (H - y) and the water (nearly) still. The run lands on an
    end time that is no multiple of the step in equal steps over its last LANDING_STEPS only, without a
    pressure spike at the end (the projection carries the last step's residual divergence scaled by
    rho / dt: a short last step spiked p_bottom by 150 Pa, 5 %, at dx = 1 cm)."""
    from taichi_fsi.timestep import LANDING_STEPS
    from taichi_fsi.simulation import Simulation
    end = 0.3037
    sim = Simulation.from_scene(scene_path("hydrostatic"),
                                overrides={"time.end": end, "resolution.dx": 0.02, "time.cfl": 0.05,
                                           "shifting.scheme": "none"})  # the fluid solver alone
    assert "solid" not in sim.stages
    assert sim.particle_counts()["solid"] == 0
    assert sim.solid is None
    summary = sim.run()
    assert "solid" not in sim.particles()
    assert summary["status"] == "ok", summary["message"]
    m = summary["metrics"]
    # P = 0 sits on the water's top, dx/2 over the top row's centres (on the centres it would cost
    # 0.5 dx / H = 3.3 % here): measured 0.07 %
    assert m["p_bottom_error"] < 0.02, m
    assert m["max_speed_over_sqrt_gH"] < 0.02, m
    assert m["particles_lost"] == 0
    # still water moves far slower than sqrt(2 g H): the time-step rule's speed floor sets every step
    assert summary["fluid_dt_limits"] == {"speed_floor": summary["steps"]}, summary["fluid_dt_limits"]
    t, p = sim.probes()["t"], sim.probes()["p_bottom"]
    assert abs(t[-1] - end) < 1e-12
    dt = np.diff(t)
    rule, last = dt[:-LANDING_STEPS], dt[-LANDING_STEPS:]  # still water: the speed floor's step, constant
    np.testing.assert_allclose(rule, rule[0], rtol=1e-12)
    assert np.max(np.abs(np.diff(last))) < 0.005 * rule[0], "the step jumps"
    assert np.min(last) > 0.9 * rule[0]
    assert np.max(np.abs(np.diff(p[-20:]))) < 1e-3 * m["p_bottom_theory"], p[-20:]


@pytest.mark.parametrize("shift", [{}, {"wall_guard": 1.1}], ids=["default", "wall_guard"])
def test_water_pressed_into_a_dry_corner_stays_inside_the_walls(shift):
    """A small block of water in the bottom-right corner of a tank, gravity pointing into the corner
    at 5 g: no particle may get within a quarter dx of the first wall row (it sits 0.5 dx behind the
    wall face; resting particles stay 1 dx from it). With the guard against the nearest wall
    particle only a particle was inside the wall row at t = 0.2 s (x = 0.3048 against the row at 0.305).
    The Shifter leaves the dry walls out of its sums, so nothing in the shift itself pushes away from
    them; the pressure gradient's symmetric share, where the packed water crowds, does: the worst seen is
    0.30079 on the defaults, 0.29948 with shifting.wall_guard 1.1 (this corner at 5 g is a hard case)."""
    from taichi_fsi.simulation import Simulation
    from taichi_fsi.fluid import Kind
    dx = 0.01
    raw = {"name": "corner", "domain": {"min": [-0.1, -0.1], "max": [0.4, 0.4]},
           "resolution": {"dx": dx}, "time": {"end": 0.3, "cfl": 0.25},
           "gravity": [35.0, -35.0],
           "fluids": {"w": {"shape": {"box": {"min": [0.2, 0.0], "max": [0.3, 0.1]}}}},
           "walls": {"t": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [0.3, 0.3]}}, "open_top": True}},
           "shifting": {"scheme": "paper", **shift}, "output": {"every": 0.1},
           "fluid_solver": {"pcg": {"preconditioner": "jacobi"}}}
    sim = Simulation(build_scene(raw), raw, render=False)
    while sim.t < 0.3 - 1e-9:
        sim.step()
        f = sim.fluid
        x = f.ps.x.to_numpy()[:f.n]
        xf = x[f.ps.kind.to_numpy()[:f.n] == Kind.FLUID]
        assert xf[:, 0].max() < 0.3 + 0.25 * dx and xf[:, 1].min() > -0.25 * dx, \
            (sim.t, xf[:, 0].max(), xf[:, 1].min())


def _spreading_block(mode, c=2.0):
    """Inviscid water 0.2 m x 0.1 m in a tank of the same width (dx = 1 cm, no shifting), started with the
    diverging velocity u = c (x - x0) about its centre x0, and stepped once with
    fluid_solver.negative_pressure = mode. Returns (initial fluid positions and velocities, the step,
    the particles after it), in layout order."""
    from taichi_fsi.simulation import Simulation
    from taichi_fsi.fluid import Kind
    raw = {"name": "spreading", "domain": {"min": [-0.05, -0.05], "max": [0.25, 0.25]},
           "resolution": {"dx": 0.01}, "time": {"end": 1.0}, "gravity": [0.0, -9.81],
           "fluids": {"w": {"shape": {"box": {"min": [0.0, 0.0], "max": [0.2, 0.1]}}, "dynamic_viscosity": 0.0}},
           "walls": {"t": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [0.2, 0.2]}}, "open_top": True}},
           "shifting": {"scheme": "none"}, "output": {"every": 0.1},
           "fluid_solver": {"negative_pressure": mode}}
    sim = Simulation(build_scene(raw), raw, render=False)
    ps = sim.fluid.ps
    x, v = ps.x.to_numpy(), ps.v.to_numpy()
    fluid = ps.kind.to_numpy() == int(Kind.FLUID)
    v[fluid] = c * (x[fluid] - np.array([0.1, 0.05]))
    ps.v.from_numpy(v)
    start = sim.particles()["fluid"]
    sim.step()
    return start, sim.last_dt, sim.particles()


def test_clipping_negative_pressure_removes_the_tension_of_a_spreading_block_and_keeps_its_compression():
    """fluid_solver.negative_pressure. A block of water started spreading (u = c (x - x0), div u = 2c):
    the projection answers with tension inside it (keep: 2/3 of the water below zero, down to ~-2.3
    rho g H) and compression where the flow runs into the walls. With clip, after the same step: no
    pressure below zero anywhere (fluid and walls), every pressure keep found positive unchanged to the
    last bit and every negative one zero; and nothing pulls the water back where the clipped field is
    zero: a particle whose neighbours all hold P = 0, clear of the walls (a quarter of the block), keeps u* = u + dt g exactly (keep: it is pulled
    back), so the clipped block spreads faster (mean radial speed 0.73 of the start's against keep's
    0.43)."""
    runs = {mode: _spreading_block(mode) for mode in ("keep", "clip")}
    (x0, v0), dt = (runs["keep"][0]["x"], runs["keep"][0]["v"]), runs["keep"][1]
    assert runs["clip"][1] == dt
    rho_g_H = 1000.0 * 9.81 * 0.1
    keep, clip = runs["keep"][2], runs["clip"][2]
    pk, pc = keep["fluid"]["p"], clip["fluid"]["p"]
    assert pk.min() < -rho_g_H and (pk < 0).mean() > 0.5  # tension inside
    assert pk.max() > rho_g_H  # and compression against the walls
    assert pc.min() >= 0.0 and clip["wall"]["p"].min() >= 0.0
    assert np.array_equal(pc[pk > 0], pk[pk > 0]) and np.all(pc[pk <= 0] == 0.0)
    wk, wc = keep["wall"]["p"], clip["wall"]["p"]
    assert np.array_equal(wc[wk > 0], wk[wk > 0]) and np.all(wc[wk <= 0] == 0.0)
    # where the clipped pressure vanishes over a whole support (at r* = x + dt u), no pressure force
    h = 1.2 * 0.01
    xs = np.concatenate([x0 + dt * v0, clip["wall"]["x"]])
    # (a wall particle counts as pressed: the gradient's corrected difference sees its hydrostatic value)
    p_all = np.concatenate([pc, np.ones(len(clip["wall"]["p"]))])
    d = np.linalg.norm(xs[:len(x0), None] - xs[None], axis=-1)
    free = np.all((d >= 2 * h) | (p_all[None] == 0.0), axis=1)
    assert free.sum() > 40  # the block's middle, clear of the walls (52 of 200)
    u_star = v0 + dt * np.array([0.0, -9.81])
    assert np.abs(clip["fluid"]["v"][free] - u_star[free]).max() < 1e-12
    assert np.abs(keep["fluid"]["v"][free] - u_star[free]).max() > 0.01
    centre = np.array([0.1, 0.05])

    def radial(parts):
        r = parts["fluid"]["x"] - centre
        return np.mean(np.sum(r * parts["fluid"]["v"], axis=1)) / (2.0 * np.mean(np.sum(r * r, axis=1)))

    assert radial(clip) > radial(keep) + 0.1, (radial(clip), radial(keep))


def test_a_wall_extrapolated_pressure_probe_is_exact_for_hydrostatic_water(scene_path):
    """probe method wall_extrapolated carries each fluid particle's pressure to the sensor with
    rho g: for the tank's initial hydrostatic field it must read rho g (H - y) to rounding at a wall
    face, in a corner and inside the water, whatever the kernel weights (a wrong sign or a missing
    carry is off by ~rho g h: the fluid particles around a face sensor all lie on one side of it)."""
    from taichi_fsi.simulation import Simulation
    sim = Simulation.from_scene(scene_path("hydrostatic"), render=False, overrides={"resolution.dx": 0.02})
    pts = np.array([[0.25, 0.0], [0.0, 0.0], [0.5, 0.15], [0.2, 0.1]])
    exact = 1000.0 * 9.81 * (0.3 - pts[:, 1])
    p = sim.fluid.query.pressure_at(pts, ["wall_extrapolated"] * len(pts))
    np.testing.assert_allclose(p, exact, rtol=1e-9)


def _pressure_under_a_sinking_surface_particle():
    """A 16 x 16 column of still water in a tank; one top-row particle is moved down in steps of
    0.02 dx so that its div r crosses the free-surface threshold (1.4 between 0.16 and 0.18 dx).
    Returns (div r of the moved particle, pressure of the particle under it) per position, from one
    projection each (u = 0, u* = g dt)."""
    n = 16
    cfg = _box_scene(n, h_factor=1.2, gravity=(0.0, -9.81), walls=True, extra={
        "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [1, 1]}}, "initial_pressure": "zero",
                         "dynamic_viscosity": 0.0}},
        "fluid_solver": {"pcg": {"tol": 1e-12, "max_iter": 5000, "preconditioner": "jacobi"}}})
    fs = _solver(cfg)
    oid0 = fs.ps.oid.to_numpy()
    x_by_id = np.empty_like(fs.ps.x.to_numpy())
    x_by_id[oid0] = fs.ps.x.to_numpy()
    fluid_ids = np.arange(fs.n_fluid)
    xf = x_by_id[fluid_ids]
    top = fluid_ids[np.argmin(np.abs(xf[:, 0] - (7.5 / n)) + np.abs(xf[:, 1] - (15.5 / n)))]
    below = fluid_ids[np.argmin(np.abs(xf[:, 0] - (7.5 / n)) + np.abs(xf[:, 1] - (14.5 / n)))]
    out = []
    for d in np.arange(0.10, 0.27, 0.02):
        x = x_by_id.copy()
        x[top, 1] -= d / n
        cur = x[fs.ps.oid.to_numpy()]
        fs.ps.x.from_numpy(cur)
        fs.ps.xs.from_numpy(cur)
        fs.ps.v.fill(0.0)
        fs.ps.p.fill(0.0)
        fs.ps.rebuild()
        fs.surface.geometry(1e-3)
        fs.surface.classify_boundary()
        fs.ppe.assemble(1e-3)
        it, rel, ok = fs.pcg.solve()
        assert ok, (it, rel)
        fs.finish_pressure()
        slot = np.empty(fs.n, np.int64)
        slot[fs.ps.oid.to_numpy()[:fs.n]] = np.arange(fs.n)
        out.append((fs.surface.div_r.to_numpy()[slot[top]], fs.ps.p.to_numpy()[slot[below]]))
    return np.array(out)


def test_the_row_blend_is_continuous_where_a_particle_crosses_the_surface_threshold():
    """With the row blend (Skillen's alpha * Poisson row + (1 - alpha) * (P = P_surf row)) the pressure
    under a particle changes smoothly as its div r crosses 1.4: the step at the crossing is no larger than
    twice the largest of the other steps. Scaling the solved pressure by alpha after the solve instead
    jumps there (426 -> 486 Pa, 14 %, against steps of ~5 Pa; docs/METHOD.md 7.3)."""
    res = _pressure_under_a_sinking_surface_particle()
    div_r, p = res[:, 0], res[:, 1]
    assert div_r[0] < 1.4 < div_r[-1], div_r  # the scan crosses the threshold
    k = int(np.argmax(div_r >= 1.4))
    steps = np.abs(np.diff(p))
    jump = steps[k - 1]
    others = np.delete(steps, k - 1)
    assert jump < 2.0 * np.max(others), (jump, others)


def test_a_water_level_gauge_reads_the_column_under_it_not_the_spray_above_it():
    """probes of kind water_level (FluidSolver.water_level): on the resting 16 x 16 block of unit height the
    gauge at x = 0.5 reads 1 (the top particle's centre + dx / 2), 0.75 above a base at 0.25, and 0 where
    no water stands; lifting the top particle of both columns beside the gauge 3 dx into the air
    (a drop above a gap) lowers the reading by exactly dx: the drop is not water at the gauge."""
    fs = _tank(16)
    dx = fs.cfg.dx
    oid = fs.ps.oid.to_numpy()[:fs.n]
    x = fs.ps.x.to_numpy()
    lattice = fluid_layout(fs.cfg).x
    fluid = np.flatnonzero(oid < fs.n_fluid)
    x[fluid] = lattice[oid[fluid]]
    fs.ps.x.from_numpy(x)
    gauges = [[0.5, 0.0], [0.5, 0.25], [1.1, 0.0]]
    assert np.allclose(fs.query.water_level(gauges), [1.0, 0.75, 0.0], atol=1e-12)
    top = fluid[(np.abs(x[fluid, 0] - 0.5) < dx) & (x[fluid, 1] > 1.0 - dx)]
    assert len(top) == 2
    x[top, 1] += 3 * dx
    fs.ps.x.from_numpy(x)
    assert np.allclose(fs.query.water_level(gauges), [1.0 - dx, 0.75 - dx, 0.0], atol=1e-12)


@pytest.mark.parametrize("fill", [2.5, 0.0])
def test_water_packed_into_a_corner_wets_its_walls_even_where_it_reads_as_free_surface(fill):
    """The dry-wall rule reads the fluid neighbours' classes, and a fluid particle's class reads which walls
    are dry: a corner can trap itself (the baffle's upstream foot packed in at P = 0 to 2.6-3.9 times a
    submerged wall's kernel sum, session 10). Water packed to half its spacing into a tank's corner, every
    fluid particle marked free surface: with fluid_solver.wet_fill = 2.5 (the default) the floor under it is
    wet (its kernel sum is ~4 times a submerged wall's), with 0 (the rule without it) it stays dry."""
    from taichi_fsi.fluid import Kind, PClass
    cfg = _box_scene(20, h_factor=1.2, walls=True, extra={
        "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [0.4, 0.4]}}}},
        "fluid_solver": {"wet_fill": fill}})
    f = _solver(cfg)
    x = f.ps.x.to_numpy()[:f.n]
    fl = f.ps.kind.to_numpy()[:f.n] == Kind.FLUID
    x[fl] *= 0.5  # packed towards the corner at (0, 0): 4 times the density
    f.ps.x.from_numpy(_pad_rows(x, f.ps.x.shape[0]))
    f.ps.xs.from_numpy(_pad_rows(x, f.ps.x.shape[0]))
    f.ps.rebuild()
    kind = f.ps.kind.to_numpy()
    cls = f.surface.cls.to_numpy()
    cls[kind == Kind.FLUID] = PClass.SURFACE
    f.surface.cls.from_numpy(cls)
    f.surface.classify_boundary()
    xw, wet = f.ps.xs.to_numpy(), f.ps.wet.to_numpy()
    floor = (kind == Kind.WALL) & (np.abs(xw[:, 1] + 0.025) < 1e-9) & (xw[:, 0] > 0.0) & (xw[:, 0] < 0.1)
    assert floor.sum() == 2
    assert np.all(wet[floor] == (1 if fill > 0 else 0))


def _pad_rows(a, n):
    out = np.zeros((n,) + a.shape[1:], a.dtype)
    out[:len(a)] = a
    return out


def test_the_front_delay_diagnostic_finds_a_known_start_offset():
    """A reference front that starts 0.3 later than the simulated one (the same curve otherwise):
    front_error with that delay is ~0, best_delay finds it, and the undelayed error is large."""
    from taichi_fsi.benchmarks.dam_break import best_delay, front_error

    def front(T):  # at rest until T = 0.5, then a smooth surge
        s = np.clip(T - 0.5, 0.0, None)
        return 1.0 + 0.9 * s ** 2 / (1.0 + 0.3 * s)

    T = np.linspace(0.0, 3.0, 601)
    Z = front(T)
    Tr = np.linspace(0.8, 3.2, 13)
    Zr = front(Tr - 0.3)  # the reference's water starts 0.3 late
    e0, n0 = front_error(T, Z, Tr, Zr, zmax=10.0)
    e3, n3 = front_error(T, Z, Tr, Zr, zmax=10.0, delay=0.3)
    d, e = best_delay(T, Z, Tr, Zr, zmax=10.0)
    assert n3 == len(Tr) and n0 < n3  # undelayed, the last points lie past the simulated span
    assert e0 > 0.05
    assert e3 < 1e-4
    assert abs(d - 0.3) < 1e-9 and e < 1e-4


def test_repeated_projection_of_a_jittered_tank_lets_its_divergence_decay(scene_path):
    """The map from div u* to the divergence after the correction, I + D G A^-1, on a tank with walls and a
    free surface, its water jittered by 0.1 dx, has a spectral radius under 1: with gravity, viscosity, shifting
    and the density source off, a random velocity of 1e-6 m/s projected step after step (fixed dt, the positions
    moving by ~1e-9 m) has its PPE right-hand side, -(rho / dt) div u*, fall in every step after the first few.
    Measured: 29.4 -> 3.8 in 40 steps, the last steps keeping 0.99 of it (a mode the approximate projection
    hardly removes, docs/METHOD.md 7.2); a radius over 1 (the dam-break toe's -1.77) would make it grow."""
    from taichi_fsi.fluid import Kind, PClass
    from taichi_fsi.simulation import Simulation
    over = {"resolution.dx": 0.02, "gravity": [0.0, 0.0], "fluids.water.dynamic_viscosity": 0.0,
            "shifting.scheme": "none", "fluid_solver.density_invariance": 0.0, "time.dt": 1e-3, "time.end": 1.0,
            "fluids.water.jitter": 0.1, "fluid_solver.pcg.tol": 1e-10, "fluid_solver.pcg.max_iter": 2000}
    sim = Simulation.from_scene(scene_path("hydrostatic"), overrides=over, render=False)
    ps = sim.fluid.ps
    v = ps.v.to_numpy()
    fluid = ps.kind.to_numpy() == int(Kind.FLUID)
    v[fluid] = 1e-6 * np.random.default_rng(0).standard_normal((fluid.sum(), 2))
    ps.v.from_numpy(v)
    rms = []
    for _ in range(40):
        sim.step()
        b, cls = ps.numpy(sim.fluid.ppe.b), ps.numpy(sim.fluid.surface.cls)
        rows = np.isin(cls, [int(PClass.INTERIOR), int(PClass.BLEND)])
        rms.append(float(np.sqrt(np.mean(b[rows] ** 2))))
    ratio = np.array(rms[1:]) / np.array(rms[:-1])
    assert np.all(ratio[10:] < 1.0), np.round(ratio, 4)
    assert rms[-1] < 0.2 * rms[0], rms


def _manufactured_projection(n, U=1e-3, dt=1e-6):
    """One projection of u* = U grad phi in the tank (walls on three sides, the free surface on top), phi =
    cos(pi x) sin(a (y_s - y)), a = pi / (2 y_s), y_s the surface particles' row: phi = 0 there (the surface's
    Dirichlet value, P_surf = 0 from a zero last gradient) and d phi / dn = 0 at the walls, so the exact
    projection is P = rho U phi / dt and u = 0. Returns (the rms of u left over the rms of u*, the largest pressure
    error over the largest pressure), over the fluid."""
    from taichi_fsi.fluid import Kind
    fs = _tank(n)
    fs.ps.rebuild()
    x = fs.ps.x.to_numpy()[:fs.n]
    fluid = fs.ps.kind.to_numpy()[:fs.n] == int(Kind.FLUID)
    ys = 1.0 - 0.5 / n
    a = np.pi / (2 * ys)
    phi = np.cos(np.pi * x[:, 0]) * np.sin(a * (ys - x[:, 1]))
    grad = np.stack([-np.pi * np.sin(np.pi * x[:, 0]) * np.sin(a * (ys - x[:, 1])),
                     -a * np.cos(np.pi * x[:, 0]) * np.cos(a * (ys - x[:, 1]))], axis=1)
    v = np.where(fluid[:, None], U * grad, 0.0)
    fs.ps.v.from_numpy(_pad(v, fs.ps.v.shape[0]))
    fs.ps.p.fill(0.0)
    fs.ps.gp.fill(0.0)
    fs.prepare(dt)
    it, rel, ok = fs.pcg.solve()
    assert ok, (it, rel)
    fs.finish_pressure()
    x_before = fs.ps.x.to_numpy()
    fs.correction.apply(dt)  # u^{n+1} at r* (dt u moves the particles by 1e-9 m; put back)
    fs.ps.x.from_numpy(x_before)
    un = fs.ps.v.to_numpy()[:fs.n][fluid]
    p, pex = fs.ps.p.to_numpy()[:fs.n][fluid], (fs.rho * U * phi / dt)[fluid]
    left = np.sqrt(np.mean(np.sum(un ** 2, 1)) / np.mean(np.sum(v[fluid] ** 2, 1)))
    return left, np.max(np.abs(p - pex)) / np.max(np.abs(pex))


@pytest.mark.xfail(strict=True, reason="the wall rows (wall particles as PPE unknowns, docs/METHOD.md 7.1) do not "
                   "converge: u* left 23 / 17 %, pressure 27 / 21 % off at dx = 1/16, 1/32")
def test_a_manufactured_projection_with_walls_and_a_free_surface_converges():
    """The projection of a pure gradient in a tank with walls and a free surface (_manufactured_projection):
    what it leaves of u* and its pressure error fall with dx (halving dx at least 0.6 x) and are under 10 % at
    dx = 1/32 (after Negi & Ramachandran 2022's manufactured solutions for boundary conditions)."""
    (u16, p16), (u32, p32) = _manufactured_projection(16), _manufactured_projection(32)
    assert u32 < 0.6 * u16 and p32 < 0.6 * p16, (u16, u32, p16, p32)
    assert u32 < 0.1 and p32 < 0.1, (u32, p32)
