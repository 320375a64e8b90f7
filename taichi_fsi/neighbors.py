"""Uniform-grid cell list built by a counting sort (the one neighbour search of the package).

Cells are squares of side = the kernel support 2h over the scene domain. ``build(x, n)``:

1. each particle's cell index (and a domain check: a particle outside the domain is reported
   with its index and position, never clamped);
2. cell counts, an exclusive prefix sum into ``cell_start``;
3. a scatter that gives ``order[k]`` = the old index of the particle now at slot k, stable in the
   old index (the scatter is serial, so the sort and every sum over neighbours are deterministic).

With ``parked=(tag, value)`` the particles whose tag field holds ``value`` (the fluid's removed
particles, :class:`~taichi_fsi.fluid.particles.Kind` ``GONE``) skip the domain check and go into one
extra *parking* cell after the ``nx * ny`` real ones (``cell_start`` has ``nx * ny + 2`` entries): they
come last in cell order, and no neighbour visit reaches them, since :meth:`CellGrid.for_each_neighbor`
walks real cells only.

Owners of particle fields then permute them with :meth:`CellGrid.permute` so that the particles of
each cell are contiguous in memory; after that a neighbour visit walks three contiguous ranges
(one per column of the 3x3 cells).
:meth:`for_each_neighbor` is the single neighbour-visiting helper that every operator uses.

:class:`PairList` caches, for one step, the neighbours a row visits, as found by
:meth:`CellGrid.for_each_neighbor` in one of its passes (the pressure solve records them while it
builds the right-hand side), so that a loop repeated many times with the same positions (the PCG's
operator, once per iteration) walks ~18 listed neighbours instead of the ~52 candidates of the 3x3
cells. A weighted list also keeps what the recording pass computed for each pair (the PPE's w_ab; the
kernel gradient and r^2 of the step's pairs, :mod:`taichi_fsi.fluid.particles`), so that the passes after
it read that instead of evaluating the kernel again. A row with more neighbours than the list holds
falls back to the grid, in the same visiting order, where the pair's values are computed from the
positions as the recording pass did: the same to round-off (the compiler may order the last bits of an
expression differently when a value is computed inside it).
"""

import math

import numpy as np
import taichi as ti

from .dispatch import light


class DomainError(RuntimeError):
    """A particle left the simulation domain."""

    def __init__(self, index, position, what="particle"):
        self.index = int(index)
        self.position = tuple(float(v) for v in position)
        super().__init__(f"{what} {self.index} at ({self.position[0]:.6g}, {self.position[1]:.6g}) "
                         f"left the domain")


@ti.data_oriented
class CellGrid:
    def __init__(self, lo, hi, cell_size: float, capacity: int):
        self.lo = (float(lo[0]), float(lo[1]))
        self.hi = (float(hi[0]), float(hi[1]))
        self.cell_size = float(cell_size)
        self.nx = max(1, int(math.ceil((hi[0] - lo[0]) / cell_size)))
        self.ny = max(1, int(math.ceil((hi[1] - lo[1]) / cell_size)))
        self.capacity = max(1, int(capacity))
        self.light_serial = light(self.capacity)  # taichi_fsi/dispatch.py
        self.light_serial_cells = light(self.nx * self.ny)
        ncell = self.nx * self.ny
        self.cell_count = ti.field(ti.i32, ncell + 1)  # the last one: the parking cell
        self.cell_start = ti.field(ti.i32, ncell + 2)
        self.cell_of = ti.field(ti.i32, self.capacity)
        self.order = ti.field(ti.i32, self.capacity)
        self.bad = ti.field(ti.i32, ())
        self._permutations = {}  # CellGrid.permute: one per list of fields

    # ---- building -------------------------------------------------------------------------------
    @ti.func
    def cell_coord(self, x):
        return ti.Vector([int(ti.floor((x[0] - self.lo[0]) / self.cell_size)),
                          int(ti.floor((x[1] - self.lo[1]) / self.cell_size))])

    @ti.func
    def _bin(self, i, xi):
        ok = (xi[0] >= self.lo[0]) and (xi[0] <= self.hi[0]) and (xi[1] >= self.lo[1]) and (xi[1] <= self.hi[1])
        if not ok:  # also catches NaN
            ti.atomic_max(self.bad[None], i)
            self.cell_of[i] = 0
        else:
            c = self.cell_coord(xi)
            cx = ti.min(c[0], self.nx - 1)
            cy = ti.min(c[1], self.ny - 1)
            flat = cx * self.ny + cy
            self.cell_of[i] = flat
            ti.atomic_add(self.cell_count[flat], 1)

    @ti.kernel
    def _count(self, x: ti.template(), n: ti.i32) -> ti.i32:
        self.bad[None] = -1
        ti.loop_config(serialize=self.light_serial_cells)
        for c in range(self.nx * self.ny + 1):
            self.cell_count[c] = 0
        ti.loop_config(serialize=self.light_serial)
        for i in range(n):
            self._bin(i, x[i])
        return self.bad[None]

    @ti.kernel
    def _count_parked(self, x: ti.template(), tag: ti.template(), parked: ti.i32, n: ti.i32) -> ti.i32:
        self.bad[None] = -1
        ti.loop_config(serialize=self.light_serial_cells)
        for c in range(self.nx * self.ny + 1):
            self.cell_count[c] = 0
        ti.loop_config(serialize=self.light_serial)
        for i in range(n):
            if tag[i] == parked:
                self.cell_of[i] = self.nx * self.ny
                ti.atomic_add(self.cell_count[self.nx * self.ny], 1)
            else:
                self._bin(i, x[i])
        return self.bad[None]

    @ti.kernel
    def _scan_scatter(self, n: ti.i32):
        ti.loop_config(serialize=True)
        for c in range(self.nx * self.ny + 2):
            if c == 0:
                self.cell_start[0] = 0
            else:
                self.cell_start[c] = self.cell_start[c - 1] + self.cell_count[c - 1]
        ti.loop_config(serialize=self.light_serial_cells)
        for c in range(self.nx * self.ny + 1):
            self.cell_count[c] = 0
        ti.loop_config(serialize=True)
        for i in range(n):
            c = self.cell_of[i]
            k = self.cell_start[c] + self.cell_count[c]
            self.cell_count[c] += 1
            self.order[k] = i

    def build(self, x, n: int, what: str = "particle", parked=None):
        """Bin n particles of position field x. Raises DomainError if one is outside the domain.
        parked: (tag, value), an i32 field and the value that puts a particle into the parking cell
        (wherever it is; no neighbour visit sees it)."""
        if n > self.capacity:
            raise ValueError(f"CellGrid capacity {self.capacity} < {n} particles")
        if parked is None:
            bad = int(self._count(x, n))
        else:
            bad = int(self._count_parked(x, parked[0], int(parked[1]), n))
        if bad >= 0:
            raise DomainError(bad, x[bad], what)
        self._scan_scatter(n)

    # ---- permuting particle fields into cell order ----------------------------------------------
    def permute(self, fields, n: int):
        """Reorder each field's first n entries into cell order (after build). One kernel per list of
        fields (cached on the fields' identities): a gather of every field into its scratch copy, then
        the copy back, two parallel loops in all (a kernel per field costs ~0.12 s of compiling each
        and a launch each per step)."""
        key = tuple(id(f) for f in fields)
        if key not in self._permutations:
            self._permutations[key] = _Permutation(self, fields)
        self._permutations[key].apply(n)

    def order_numpy(self, n: int) -> np.ndarray:
        return self.order.to_numpy()[:n]

    # ---- visiting neighbours --------------------------------------------------------------------
    @ti.func
    def for_each_neighbor(self, i, xi, task: ti.template(), ret: ti.template()):
        """Call task(i, j, ret) for every particle j (of the set this grid was built on, in cell
        order) in the 3x3 cells around position xi. The task filters by distance and j == i.

        Cells are numbered column by column (flat = cx * ny + cy), so a column's three cells hold one
        contiguous run of particles: three runs are walked, in the order of the nine cells. The
        column loop is a runtime loop, not a static one, so that the task's body is compiled once
        per call site, not nine times: against the unrolled 3x3 (cold, no kernel cache) the dam break's
        build and first step take 12.1 s instead of 45.8 s, the gate's 22.4 s instead of 100.9 s, and
        the step is no slower (docs/METHOD.md 7.4)."""
        c = self.cell_coord(xi)
        y0 = ti.max(c[1] - 1, 0)
        y1 = ti.min(c[1] + 1, self.ny - 1)
        for ox in range(-1, 2):
            cx = c[0] + ox
            if 0 <= cx < self.nx and y0 <= y1:
                base = cx * self.ny
                for j in range(self.cell_start[base + y0], self.cell_start[base + y1 + 1]):
                    task(i, j, ret)


def _like(f):
    """A field of f's dtype, element shape and length (scratch for a permutation)."""
    n_, m_ = getattr(f, "n", 0), getattr(f, "m", 0)
    if m_ > 1:
        return ti.Matrix.field(n_, m_, f.dtype, f.shape)
    if n_:
        return ti.Vector.field(n_, f.dtype, f.shape)
    return ti.field(f.dtype, f.shape)


@ti.data_oriented
class _Permutation:
    """The fields a CellGrid permutes together, each with its scratch copy (CellGrid.permute)."""

    def __init__(self, grid, fields):
        self.grid = grid
        self.fields = list(fields)
        self.tmps = [_like(f) for f in self.fields]

    @ti.kernel
    def apply(self, n: ti.i32):
        for k in range(n):
            src = self.grid.order[k]
            for q in ti.static(range(len(self.fields))):
                self.tmps[q][k] = self.fields[q][src]
        for k in range(n):
            for q in ti.static(range(len(self.fields))):
                self.fields[q][k] = self.tmps[q][k]


@ti.data_oriented
class PairList:
    """Per-step list of each row's neighbours (indices into the grid's cell order).

    A pass over the grid records row i's neighbours with :meth:`put_weighted` or :meth:`put_pair` (k = the
    row's running count) and ends the row with :meth:`close`; :meth:`for_each`, :meth:`for_each_weighted`
    and :meth:`for_each_pair` then visit them in the recorded order. A
    row with more than ``per_row`` neighbours is closed with its full count and visited through the
    grid instead (:meth:`overflowed` counts those rows), so nothing is ever dropped."""

    def __init__(self, capacity: int, per_row: int, weighted: bool = False, gradient: bool = False):
        self.per_row = max(1, int(per_row))
        self.light_serial = light(capacity)  # taichi_fsi/dispatch.py
        shape = (max(1, int(capacity)), self.per_row)  # row-major: a row is contiguous
        self.count = ti.field(ti.i32, shape[0])
        self.index = ti.field(ti.i32, shape)
        self.weight = ti.field(float, shape) if weighted else None  # a scalar of each pair (put_weighted)
        self.grad = ti.Vector.field(2, float, shape) if gradient else None  # the kernel gradient (put_pair)

    @ti.func
    def put_weighted(self, i, k, j, wt):
        """put, with the pair's weight (a weighted list)."""
        if k < self.per_row:
            self.index[i, k] = j
            self.weight[i, k] = wt

    @ti.func
    def put_pair(self, i, k, j, g, wt):
        """put, with the pair's kernel gradient g and a scalar wt (a list with both)."""
        if k < self.per_row:
            self.index[i, k] = j
            self.grad[i, k] = g
            self.weight[i, k] = wt

    @ti.func
    def close(self, i, k):
        self.count[i] = k

    @ti.func
    def for_each(self, i, xi, grid: ti.template(), task: ti.template(), ret: ti.template()):
        """task(i, j, ret) for the recorded neighbours j of row i (the grid's visit if it overflowed)."""
        c = self.count[i]
        if c <= self.per_row:
            for k in range(c):
                task(i, self.index[i, k], ret)
        else:
            grid.for_each_neighbor(i, xi, task, ret)

    @ti.func
    def for_each_weighted(self, i, xi, grid: ti.template(), task: ti.template(), grid_task: ti.template(),
                          ret: ti.template()):
        """task(i, j, weight, ret) for the recorded neighbours j of row i with their recorded weights; a row
        that overflowed visits the grid with grid_task(i, j, ret), which computes the weight itself."""
        c = self.count[i]
        if c <= self.per_row:
            for k in range(c):
                task(i, self.index[i, k], self.weight[i, k], ret)
        else:
            grid.for_each_neighbor(i, xi, grid_task, ret)

    @ti.func
    def for_each_pair(self, i, xi, grid: ti.template(), task: ti.template(), grid_task: ti.template(),
                      ret: ti.template()):
        """task(i, j, grad, weight, ret) for the recorded neighbours j of row i (put_pair); a row that
        overflowed visits the grid with grid_task(i, j, ret), which computes both itself."""
        c = self.count[i]
        if c <= self.per_row:
            for k in range(c):
                task(i, self.index[i, k], self.grad[i, k], self.weight[i, k], ret)
        else:
            grid.for_each_neighbor(i, xi, grid_task, ret)

    @ti.kernel
    def clear(self):
        """Every row to be visited through the grid until a pass records it again (the particles were
        reordered, or the recorded positions are no longer the ones a pass sees)."""
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.count.shape[0]):
            self.count[i] = self.per_row + 1

    @ti.func
    def forget(self, i):
        """Row i to be visited through the grid until a pass records it again."""
        self.count[i] = self.per_row + 1

    @ti.kernel
    def _overflowed(self, n: ti.i32) -> ti.i32:
        m = 0
        ti.loop_config(serialize=self.light_serial)
        for i in range(n):
            if self.count[i] > self.per_row:
                m += 1
        return m

    def overflowed(self, n: int) -> int:
        """Rows among the first n visited through the grid: their last recording overflowed the list, or
        they were cleared since."""
        return int(self._overflowed(n))


def brute_force_pairs(x: np.ndarray, radius: float):
    """Reference neighbour pairs (i, j), i != j, |x_i - x_j| < radius (tests)."""
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    i, j = np.nonzero((d < radius) & ~np.eye(len(x), dtype=bool))
    return set(zip(i.tolist(), j.tolist()))
