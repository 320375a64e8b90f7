"""Two-level preconditioner for the PPE: Jacobi plus an exact coarse correction on the cell grid
(``fluid_solver.pcg.preconditioner: two_level``, the default).

    M^-1 r = D^-1 r + P A_c^-1 P^T r,        A_c = P^T A P

P is piecewise constant over the cells of the neighbour grid (side 2h, ~6 particles at the fluid's
spacing): (P^T r)_C is the sum of r over the unknowns in cell C, and (P e)_i = e_C(i). A_c is the
Galerkin coarse operator, a 9-point stencil on the cells (pairs never reach past the next cell),
assembled each step from the same pair weights the matrix-free product uses and factorised by an
envelope Cholesky on the active cells only. M^-1 is a sum of two SPD operators, so it is SPD and the
CG stays a CG. Why: Jacobi-PCG needs ~L/dx iterations (60-110 in the benchmark scenes) because the
smooth, domain-wide part of the pressure travels one particle per iteration; the coarse solve hands
that part over in one step. Measured on a dense copy of the dam break's operator at t = 0.15 s
(zero start, tol 1e-4): Jacobi 88 iterations, block Jacobi on the cells 71, additive multilevel
diagonal scaling over 5 levels of cells 45, this 16.

What the coarse operator leaves out: the mobile solid's added term
(``taichi_fsi.coupling.MobileSolid``), which is positive semi-definite: the preconditioner stays SPD without
it and is only less sharp next to the solid.

Everything is computed in a fixed order (per-row loops in parallel, the factorisation and the
triangular solves serial), so runs stay bit-for-bit reproducible. If the envelope does not fit the
storage or a pivot is not positive, the step falls back to Jacobi and says so (``fallbacks``).
"""
import taichi as ti

from ..dispatch import light

Row = ti.types.struct(k=ti.i32)


@ti.data_oriented
class TwoLevel:
    """A preconditioner of :class:`~taichi_fsi.fluid.pcg.PCG`: owns the coarse fields; reads the
    operator's grid, classes (``unknown``), pair list, pair weights and diagonal."""
    global_pass = True  # the coarse restriction needs every residual first

    def __init__(self, op, per_particle: int = 48):
        self.op = op
        g = op.ps.grid
        self.nx, self.ny = g.nx, g.ny
        self.ncell = g.nx * g.ny
        self.light_serial_cells = light(self.ncell)  # taichi_fsi/dispatch.py
        n = op.ps.x.shape[0]
        self.cid = ti.field(ti.i32, self.ncell)  # compact coarse row of an active cell, else -1
        self.row_cell = ti.field(ti.i32, self.ncell)  # cell of coarse row k
        self.first = ti.field(ti.i32, self.ncell)  # first column of row k's envelope
        self.off = ti.field(ti.i32, self.ncell + 1)  # start of row k in env
        self.cap = max(4096, per_particle * n)
        self.env = ti.field(float, self.cap)  # A_c, then its Cholesky factor L (lower, by rows)
        self.rc = ti.field(float, self.ncell)  # P^T r, then the coarse solution
        self.pcell = ti.field(ti.i32, n)  # cell of particle i (cell order)
        self.info = ti.field(ti.i32, 3)  # 0: number of coarse rows, 1: ok (1) or fallback (0), 2: env size
        self.fallbacks = 0

    # ---- per step -------------------------------------------------------------------------------
    @ti.func
    def _bin_cell(self, c):
        """Mark cell c's particles as its (pcell); 1 if one of them is a PPE unknown, else 0."""
        op = self.op
        has = 0
        for i in range(op.ps.grid.cell_start[c], op.ps.grid.cell_start[c + 1]):
            self.pcell[i] = c
            if op.unknown(i):
                has = 1
        return has

    @ti.func
    def _pair_coarse_listed(self, i, j, wab, acc: ti.template()):
        # row k of A_c: -w_ij into column cid(cell j) for the unknowns j at or left of the diagonal (a recorded pair)
        op = self.op
        if op.unknown(j):
            kj = self.cid[self.pcell[j]]
            if kj <= acc.k:
                self.env[self.off[acc.k] + kj - self.first[acc.k]] -= wab

    @ti.func
    def _pair_coarse(self, i, j, acc: ti.template()):
        # _pair_coarse_listed for a candidate of the grid (a row that overflowed its list)
        op = self.op
        self._pair_coarse_listed(i, j, op.wab(i, j, (op.ps.xs[i] - op.ps.xs[j]).norm_sqr()), acc)

    @ti.kernel
    def setup(self) -> ti.i32:
        """Number the active cells, assemble A_c in envelope storage, factorise it (serial). Returns 1 if the
        coarse correction is on, 0 for a fallback to Jacobi."""
        op = self.op
        grid = op.ps.grid
        ti.loop_config(serialize=self.light_serial_cells)
        for c in range(self.ncell):
            self.cid[c] = self._bin_cell(c)  # 1 / 0 for now
        ti.loop_config(serialize=True)
        for _ in range(1):  # serial numbering in cell order
            k = 0
            for c in range(self.ncell):
                if self.cid[c] == 1:
                    self.cid[c] = k
                    self.row_cell[k] = c
                    k += 1
                else:
                    self.cid[c] = -1
            self.info[0] = k
        ti.loop_config(serialize=self.light_serial_cells)
        for k in range(self.info[0]):  # envelope: the smallest active neighbour cell's row
            c = self.row_cell[k]
            cx = c // self.ny
            cy = c - cx * self.ny
            fk = k
            for ox, oy in ti.static(ti.ndrange((-1, 2), (-1, 2))):
                x2 = cx + ox
                y2 = cy + oy
                if 0 <= x2 < self.nx and 0 <= y2 < self.ny:
                    k2 = self.cid[x2 * self.ny + y2]
                    if k2 >= 0:
                        fk = ti.min(fk, k2)
            self.first[k] = fk
        ti.loop_config(serialize=True)
        for _ in range(1):
            s = 0
            for k in range(self.info[0]):
                self.off[k] = s
                s += k - self.first[k] + 1
            self.off[self.info[0]] = s
            self.info[2] = s
            self.info[1] = 1 if s <= self.cap else 0
        ti.loop_config(serialize=self.light_serial_cells)
        for e in range(self.info[2]):
            if self.info[1] == 1:
                self.env[e] = 0.0
        for k in range(self.info[0]):  # assembly, one coarse row per thread, its particles in order
            if self.info[1] == 1:
                c = self.row_cell[k]
                for i in range(grid.cell_start[c], grid.cell_start[c + 1]):
                    if op.unknown(i):
                        self.env[self.off[k] + k - self.first[k]] += op.diag[i]
                        acc = Row(k=k)
                        op.pairs.for_each_weighted(i, op.ps.xs[i], grid, self._pair_coarse_listed, self._pair_coarse, acc)
        ti.loop_config(serialize=True)
        for _ in range(1):  # envelope Cholesky, in place: A_c = L L^T
            if self.info[1] == 1:
                for k in range(self.info[0]):
                    fk = self.first[k]
                    ok_ = self.off[k]
                    for m in range(fk, k + 1):
                        fm = self.first[m]
                        om = self.off[m]
                        s = self.env[ok_ + m - fk]
                        for p in range(ti.max(fk, fm), m):
                            s -= self.env[ok_ + p - fk] * self.env[om + p - fm]
                        if m < k:
                            self.env[ok_ + m - fk] = s / self.env[om + m - fm]
                        else:
                            if s > 0.0:
                                self.env[ok_ + k - fk] = ti.sqrt(s)
                            else:
                                self.info[1] = 0  # not positive: Jacobi for this step
                                self.env[ok_ + k - fk] = 1.0
        return self.info[1]

    def prepare(self):
        """Per-step set-up (after the PPE rows): returns True if the coarse correction is on."""
        ok = int(self.setup()) == 1
        if not ok:
            self.fallbacks += 1
        return ok

    # ---- per iteration (top-level loops: call at a kernel's top level) --------------------------
    @ti.func
    def correct(self, r: ti.template(), act):
        """rc = A_c^-1 P^T r (restriction per coarse row, then the two triangular solves, serial);
        act = 0: an inactive CG iteration, nothing done."""
        op = self.op
        grid = op.ps.grid
        ti.loop_config(serialize=True)
        for _ in range(1):  # one thread: the restriction's ~10^4 additions cost less than a parallel launch
            if self.info[1] == 1 and act == 1:
                nc = self.info[0]
                for k in range(nc):  # rc = P^T r
                    c = self.row_cell[k]
                    s = 0.0
                    for i in range(grid.cell_start[c], grid.cell_start[c + 1]):
                        if op.unknown(i):
                            s += r[i]
                    self.rc[k] = s
                for k in range(nc):  # L y = rc
                    fk = self.first[k]
                    ok_ = self.off[k]
                    s = self.rc[k]
                    for p in range(fk, k):
                        s -= self.env[ok_ + p - fk] * self.rc[p]
                    self.rc[k] = s / self.env[ok_ + k - fk]
                for kk in range(nc):  # L^T e = y, by columns from the last row up
                    k = nc - 1 - kk
                    fk = self.first[k]
                    ok_ = self.off[k]
                    ek = self.rc[k] / self.env[ok_ + k - fk]
                    self.rc[k] = ek
                    for p in range(fk, k):
                        self.rc[p] -= self.env[ok_ + p - fk] * ek

    @ti.func
    def value(self, i, ri):
        """(M^-1 r)_i = r_i / A_ii + (P A_c^-1 P^T r)_i for an unknown i (after correct())."""
        zi = ri / self.op.diag[i]
        v = 0.0
        if self.info[1] == 1:
            v = self.rc[self.cid[self.pcell[i]]]
        zi += v
        return zi
