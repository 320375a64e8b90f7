"""Kernel moments, corrected gradients and the cell-list neighbour search against analysis and
brute force."""
import numpy as np
import pytest
import taichi as ti

from taichi_fsi import sph_kernel as K
from taichi_fsi.neighbors import CellGrid, DomainError, brute_force_pairs


@ti.data_oriented
class LatticeOps:
    """Test driver: the kernel sum sum_b V W_ab at every particle."""

    def __init__(self, xn, h, vol, lo, hi):
        self.n = len(xn)
        self.h, self.vol = h, vol
        self.x = ti.Vector.field(2, float, self.n)
        self.ws = ti.field(float, self.n)
        self.x.from_numpy(xn)
        self.grid = CellGrid(lo, hi, 2 * h, self.n)
        self.grid.build(self.x, self.n)
        self.grid.permute([self.x], self.n)

    @ti.func
    def _pair(self, i, j, acc: ti.template()):
        d = (self.x[i] - self.x[j]).norm()
        if d < 2 * self.h:
            acc += self.vol * K.w(d, self.h)

    @ti.kernel
    def run(self):
        for i in range(self.n):
            acc = 0.0
            self.grid.for_each_neighbor(i, self.x[i], self._pair, acc)
            self.ws[i] = acc


def _lattice(n, dx, jitter=0.0, seed=0):
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    x = np.stack([(i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx], 1)
    rng = np.random.default_rng(seed)
    return x + jitter * dx * rng.uniform(-1, 1, x.shape)


def test_kernel_sums_to_one_inside_a_lattice():
    dx = 0.01
    n = 20
    ops = LatticeOps(_lattice(n, dx), 1.2 * dx, dx * dx, (-dx, -dx), ((n + 1) * dx, (n + 1) * dx))
    xs = ops.x.to_numpy()
    ops.run()
    inner = np.all((xs > 3 * dx) & (xs < 17 * dx), axis=1)
    ws = ops.ws.to_numpy()[inner]
    assert np.abs(ws - 1).max() < 5e-3  # the cubic spline's lattice sum at h = 1.2 dx
    # and the analytic integral of W is exactly one
    r = np.linspace(0, 2.4 * dx, 20001)
    assert abs(np.trapezoid(2 * np.pi * r * K.w_np(r, 1.2 * dx), r) - 1) < 1e-6


def _jittered_block(n=12, jitter=0.2, seed=1):
    """A free n x n block of water (no walls, no gravity, inviscid; the corrected-difference pressure
    gradient, no density-invariance source), its particles moved off the lattice by up to `jitter` dx, binned, with the Surface's
    geometry (div r, L, classes) of that state: the package's own fluid stages."""
    from taichi_fsi.config import build_scene
    from taichi_fsi.fluid import FluidSolver, Kind
    from taichi_fsi.geometry import fluid_layout, wall_layout
    dx = 1.0 / n
    raw = {"name": "block", "domain": {"min": [-0.5, -0.5], "max": [1.5, 1.5]}, "resolution": {"dx": dx},
           "time": {"end": 1.0}, "gravity": [0.0, 0.0],
           "fluids": {"w": {"shape": {"box": {"min": [0, 0], "max": [1, 1]}}, "initial_pressure": "zero",
                            "dynamic_viscosity": 0.0}},
           "shifting": {"scheme": "none"},
           "fluid_solver": {"gradient": {"symmetric_below": 0.1, "difference_above": 0.2},  # the corrected difference alone
                            "density_invariance": 0.0}}  # the PPE's b: -(rho/dt) div u* alone
    cfg = build_scene(raw)
    fs = FluidSolver(cfg, fluid_layout(cfg), wall_layout(cfg))
    assert fs.n == fs.n_fluid == n * n
    x = fs.ps.x.to_numpy()
    x += np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * dx
    fs.ps.x.from_numpy(x)
    fs.ps.xs.from_numpy(x)
    fs.ps.rebuild()
    fs.surface.geometry(0.0)  # L at the jittered positions; u* = u = 0
    assert np.all(fs.ps.kind.to_numpy()[:fs.n] == int(Kind.FLUID))
    return fs


def _package_gradient(fs, f, dt=1e-3):
    """grad f at every particle as the fluid step's correction computes grad P (correction.py,
    sum_b V (P_b - P_a) L_a grad W_ab with the Surface's L): P = f, u* = 0, one correction, and
    grad P = -rho u^{n+1} / dt. Positions and velocities are put back afterwards."""
    x0, v0 = fs.ps.x.to_numpy(), fs.ps.v.to_numpy()
    fs.ps.p.from_numpy(f)
    fs.ps.v.fill(0.0)
    fs.visc.us.fill(0.0)
    fs.correction.apply(dt)
    g = -fs.rho * fs.ps.v.to_numpy()[:fs.n] / dt
    fs.ps.x.from_numpy(x0)
    fs.ps.v.from_numpy(v0)
    return g


def test_the_corrected_gradient_and_divergence_of_the_fluid_step_are_exact_for_linear_fields_off_the_lattice():
    """The Oger correction (eqs. [13, 14], Surface.L) makes the package's corrected-difference gradient
    sum_b V (f_b - f_a) L_a grad W_ab (the correction's grad P, eq. [7]) and the PPE's divergence
    sum_b V (u_b - u_a) . L_a grad W_ab (eq. [17]) exact for a linear field, on a lattice jittered by
    0.2 dx and up to the block's edges (truncated support) wherever L is the inverse moment matrix
    (measured 4e-15; all but three corner particles). The same sums with L = I (the uncorrected
    gradient) are off by 6 % on average inside the jittered block (up to 15 %) and by 21 % or more on
    its outer row."""
    from taichi_fsi.fluid import PClass
    fs = _jittered_block()
    n, dx, h = fs.n, fs.ps.dx, fs.ps.h
    xs = fs.ps.xs.to_numpy()[:n]
    L = fs.surface.L.to_numpy()[:n]
    corrected = np.abs(L - np.eye(2)).max(axis=(1, 2)) > 1e-3  # not the identity fallback (|det| <= 0.1)
    edge_dist = np.minimum(xs.min(axis=1), 1.0 - xs.max(axis=1))
    interior = edge_dist > 2 * h + 0.2 * dx  # a full support
    edge = edge_dist < 0.75 * dx  # the outer row
    assert corrected[interior].all() and corrected.sum() > 0.95 * n and edge.sum() == 4 * 11
    b, c = np.array([2.0, -3.0]), 1.5
    f = c + xs @ b
    g = _package_gradient(fs, f)
    assert np.abs(g[corrected] - b).max() < 1e-10 * np.abs(b).max()
    # the divergence of a linear velocity u* = A x + u0 in the PPE's rows: b_a = -(rho / dt) tr A
    A, u0, dt = np.array([[0.7, -0.4], [1.1, 0.5]]), np.array([0.3, -0.2]), 1e-3
    fs.ps.p.fill(0.0)
    fs.visc.us.from_numpy(xs @ A.T + u0)
    fs.ppe.assemble(dt)
    rows = np.isin(fs.surface.cls.to_numpy()[:n], [int(PClass.INTERIOR), int(PClass.BLEND)])
    assert rows[interior].all()
    want = -fs.rho / dt * np.trace(A)
    rhs = fs.ppe.b.to_numpy()[:n]
    assert np.abs(rhs[rows & corrected] - want).max() < 1e-10 * abs(want)
    # without the correction (L = I in the same sums)
    fs.surface.L.from_numpy(np.broadcast_to(np.eye(2), (fs.surface.L.shape[0], 2, 2)).copy())
    g0 = _package_gradient(fs, f)
    err0 = np.linalg.norm(g0 - b, axis=1) / np.linalg.norm(b)
    assert err0[interior].mean() > 0.03 and err0[edge].min() > 0.15, (err0[interior].mean(), err0[edge].min())
    fs.ppe.assemble(dt)
    rhs0 = fs.ppe.b.to_numpy()[:n]
    assert np.abs(rhs0[rows & interior] - want).max() > 0.02 * abs(want)


@ti.data_oriented
class Counter:
    def __init__(self, xn, lo, hi, radius):
        self.n = len(xn)
        self.r = radius
        self.x = ti.Vector.field(2, float, self.n)
        self.ids = ti.field(ti.i32, self.n)
        self.cnt = ti.field(ti.i32, self.n)
        self.x.from_numpy(xn)
        self.ids.from_numpy(np.arange(self.n, dtype=np.int32))
        self.grid = CellGrid(lo, hi, radius, self.n)

    @ti.func
    def _pair(self, i, j, c: ti.template()):
        if j != i and (self.x[i] - self.x[j]).norm() < self.r:
            c += 1

    @ti.kernel
    def count(self):
        for i in range(self.n):
            c = 0
            self.grid.for_each_neighbor(i, self.x[i], self._pair, c)
            self.cnt[i] = c


def test_cell_list_finds_exactly_the_brute_force_neighbours_including_borders_and_edges():
    rng = np.random.default_rng(3)
    r = 0.1
    x = rng.uniform(0, 1, (1500, 2))
    x[:100] = np.round(x[:100] / r) * r  # on cell borders
    x[100:120, 0] = 1.0  # on the domain's upper edge
    x[120:140, 1] = 0.0  # on its lower edge
    x[140:145] = [1.0, 1.0]  # coincident corner particles
    c = Counter(x, (0, 0), (1, 1), r)
    c.grid.build(c.x, c.n)
    c.grid.permute([c.x, c.ids], c.n)
    c.count()
    xs, ids = c.x.to_numpy(), c.ids.to_numpy()
    assert np.array_equal(xs, x[ids])  # the permutation moved every field consistently
    ref = np.zeros(len(x), int)
    for i, _ in brute_force_pairs(xs, r):
        ref[i] += 1
    assert np.array_equal(c.cnt.to_numpy(), ref)
    # particles are now in cell order: cell index is non-decreasing
    cx, cy = (np.minimum(np.floor(xs[:, k] / r).astype(int), n - 1) for k, n in ((0, c.grid.nx), (1, c.grid.ny)))
    cells = cx * c.grid.ny + cy
    assert np.all(np.diff(cells) >= 0)


@pytest.mark.parametrize("bad", [[1.2, 0.5], [0.5, -0.01], [np.nan, 0.5]])
def test_a_particle_outside_the_domain_is_reported_with_index_and_position(bad):
    x = np.random.default_rng(0).uniform(0.1, 0.9, (50, 2))
    x[17] = bad
    c = Counter(x, (0, 0), (1, 1), 0.1)
    with pytest.raises(DomainError) as e:
        c.grid.build(c.x, c.n)
    assert e.value.index == 17 and "particle 17" in str(e.value)
