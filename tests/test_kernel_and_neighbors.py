"""Kernel moments, corrected gradients and the cell-list neighbour search against analysis and
brute force."""
import numpy as np
import pytest
import taichi as ti

from taichi_fsi import sph_kernel as K
from taichi_fsi.neighbors import CellGrid, DomainError, brute_force_pairs


@ti.data_oriented
class LatticeOps:
    """Test driver: kernel sum, plain and corrected difference-form gradients of a field f."""

    def __init__(self, xn, h, vol, lo, hi):
        self.n = len(xn)
        self.h, self.vol = h, vol
        self.x = ti.Vector.field(2, float, self.n)
        self.f = ti.field(float, self.n)
        self.ws = ti.field(float, self.n)
        self.g = ti.Vector.field(2, float, self.n)
        self.gc = ti.Vector.field(2, float, self.n)
        self.nnb = ti.field(ti.i32, self.n)
        self.x.from_numpy(xn)
        self.grid = CellGrid(lo, hi, 2 * h, self.n)
        self.grid.build(self.x, self.n)
        self.grid.permute([self.x], self.n)

    @ti.func
    def _pair(self, i, j, acc: ti.template()):
        r = self.x[i] - self.x[j]
        d = r.norm()
        if d < 2 * self.h:
            acc.ws += self.vol * K.w(d, self.h)
            gw = K.grad_w(r, self.h)
            acc.g += self.vol * (self.f[j] - self.f[i]) * gw
            acc.m += self.vol * gw.outer_product(self.x[j] - self.x[i])
            if j != i:
                acc.nnb += 1

    @ti.kernel
    def run(self):
        for i in range(self.n):
            acc = ti.Struct(ws=0.0, g=ti.Vector.zero(float, 2), m=ti.Matrix.zero(float, 2, 2), nnb=0)
            self.grid.for_each_neighbor(i, self.x[i], self._pair, acc)
            self.ws[i] = acc.ws
            self.g[i] = acc.g
            self.gc[i] = K.inverse_or_identity(acc.m, 1e-6) @ acc.g
            self.nnb[i] = acc.nnb


def _lattice(n, dx, jitter=0.0, seed=0):
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    x = np.stack([(i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx], 1)
    rng = np.random.default_rng(seed)
    return x + jitter * dx * rng.uniform(-1, 1, x.shape)


def _ops(x, dx, f):
    n = int(round(np.sqrt(len(x))))
    ops = LatticeOps(x, 1.2 * dx, dx * dx, (-dx, -dx), ((n + 1) * dx, (n + 1) * dx))
    xs = ops.x.to_numpy()
    ops.f.from_numpy(f(xs))
    ops.run()
    return ops, xs


def test_kernel_sums_to_one_inside_a_lattice():
    dx = 0.01
    ops, xs = _ops(_lattice(20, dx), dx, lambda x: x[:, 0])
    inner = np.all((xs > 3 * dx) & (xs < 17 * dx), axis=1)
    ws = ops.ws.to_numpy()[inner]
    assert np.abs(ws - 1).max() < 5e-3  # the cubic spline's lattice sum at h = 1.2 dx
    # and the analytic integral of W is exactly one
    r = np.linspace(0, 2.4 * dx, 20001)
    assert abs(np.trapezoid(2 * np.pi * r * K.w_np(r, 1.2 * dx), r) - 1) < 1e-6


def test_corrected_gradient_is_exact_for_a_linear_field_on_a_perturbed_lattice():
    dx = 0.01
    b = np.array([2.0, -3.0])
    ops, xs = _ops(_lattice(16, dx, jitter=0.2, seed=1), dx, lambda x: 1.5 + x @ b)
    gc = ops.gc.to_numpy()
    assert np.abs(gc - b).max() < 1e-9  # everywhere, edges included


def test_uncorrected_gradient_is_off_at_an_edge_and_the_corrected_one_is_not():
    dx = 0.01
    b = np.array([1.0, 0.0])
    ops, xs = _ops(_lattice(16, dx), dx, lambda x: x @ b)
    g, gc = ops.g.to_numpy(), ops.gc.to_numpy()
    edge = xs[:, 0] < dx
    inner = np.all((xs > 4 * dx) & (xs < 12 * dx), axis=1)
    assert np.abs(g[edge] - b).max() > 0.2  # truncated support: plain gradient off by >20 %
    assert np.abs(g[inner] - b).max() < 0.02
    assert np.abs(gc[edge] - b).max() < 1e-9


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
