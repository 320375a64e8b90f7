"""Preconditioned conjugate gradients, matrix-free, that knows nothing of the physics (METHOD.md 2).

The solver takes an *operator* and a *preconditioner*:

* operator: ``n``; fields ``b`` (right-hand side) and ``p`` (the solution, warm start on entry);
  ``unknown(i)`` (ti.func: rows in the solve); ``pre_apply(act)`` (ti.func, top-level loops the
  product needs first); ``row_product(i, dn_i)`` (ti.func: (A dn)_i for the direction dn, which the
  operator reads from the solver's ``dn``: z + beta d on the unknowns, 0 elsewhere, formed once per
  iteration so that each neighbour of a row is one load); ``attach(cg)``. The fluid's is
  :class:`~taichi_fsi.fluid.ppe.PressurePoisson`.
* preconditioner: ``prepare()`` (per solve, host; True if it is fully on), ``global_pass`` (True if
  ``correct(r, act)`` needs every residual first), ``correct(r, act)`` (ti.func, top-level loops),
  ``value(i, r_i)`` (ti.func: (M^-1 r)_i), ``fallbacks``. :class:`Jacobi` here, and
  :class:`~taichi_fsi.fluid.coarse.TwoLevel`.

Alpha, beta and the stopping test stay on the device: one kernel launch per iteration, which returns
the new residual (the host's only read of the iteration) for the host to stop. Dot products are summed
in a fixed order: each row's term into a field, then on one thread chunks of RED_CHUNK rows and the
chunk sums in order; a parallel
``red[k] += term`` adds in the order the threads happen to run, so two runs of the same scene would
differ in the last bits and, in a chaotic flow (the elastic gate), by millimetres after 0.1 s.
"""
import math

import taichi as ti

from ..dispatch import light

RED_CHUNK = 64


@ti.data_oriented
class Jacobi:
    """M^-1 r = r / A_ii (METHOD.md 2's baseline)."""
    global_pass = False

    def __init__(self, op):
        self.op = op
        self.fallbacks = 0

    def prepare(self):
        return True

    @ti.func
    def correct(self, r: ti.template(), act):
        pass

    @ti.func
    def value(self, i, ri):
        return ri / self.op.diag[i]


@ti.data_oriented
class PCG:
    """Owns the CG vectors and reductions (red: 0 d.q, 1 r.z, 2 r.r, 3 |b|^2, 4 previous r.z, 5 iterations,
    6 alpha)."""

    def __init__(self, op, precond, tol, max_iter):
        self.op, self.M = op, precond
        self.tol, self.max_iter = float(tol), int(max_iter)
        self.n = op.n
        self.light_serial = light(self.n)  # taichi_fsi/dispatch.py
        m = op.b.shape[0]
        self.r = ti.field(float, m)
        self.z = ti.field(float, m)
        self.q = ti.field(float, m)
        self.d = ti.field(float, m)  # CG direction
        self.dn = ti.field(float, m)  # this iteration's direction z + beta d (0 off the unknowns; copied to d by the update)
        self.red = ti.field(float, 7)
        self.n_chunks = (m + RED_CHUNK - 1) // RED_CHUNK
        self.term = ti.Vector.field(2, float, m)  # per-row terms of the dot products (summed in order)
        op.attach(self)

    # ---- ordered reductions ---------------------------------------------------------------------
    @ti.func
    def _ordered_sum(self):
        """The sums of term[:, 0] and term[:, 1] in a fixed order: each chunk of RED_CHUNK rows, then the chunk
        sums in chunk order (call inside a one-iteration loop: one thread; ~10^4 additions take less than
        launching a parallel pass)."""
        t = ti.Vector([0.0, 0.0])
        for c in range(self.n_chunks):
            s = ti.Vector([0.0, 0.0])
            for i in range(c * RED_CHUNK, ti.min((c + 1) * RED_CHUNK, self.n)):
                s += self.term[i]
            t += s
        return t

    @ti.kernel
    def _reduce_into(self, k0: ti.template(), k1: ti.template()):
        """red[k0], red[k1] = the ordered sums of term[:, 0], term[:, 1] (k < 0: not stored)."""
        ti.loop_config(serialize=True)
        for _ in range(1):
            t = self._ordered_sum()
            if ti.static(k0 >= 0):
                self.red[k0] = t[0]
            if ti.static(k1 >= 0):
                self.red[k1] = t[1]

    # ---- the steps of a solve -------------------------------------------------------------------
    @ti.func
    def _direction(self, beta, act):
        """dn = z + beta d on the unknowns, 0 elsewhere (act = 0: an inactive iteration, unchanged)."""
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n):
            if act == 1:
                self.dn[i] = self.z[i] + beta * self.d[i] if self.op.unknown(i) else 0.0

    @ti.func
    def _apply_row(self, i):
        """q_i = (A dn)_i; returns dn_i q_i."""
        di = self.dn[i]
        qi = self.op.row_product(i, di)
        self.q[i] = qi
        return di * qi

    @ti.kernel
    def _apply_rows(self, beta: float):
        """q = A (z + beta d) on the unknowns; term[:, 0] = dn . q."""
        self._direction(beta, 1)
        self.op.pre_apply(1)
        for i in range(self.n):
            if self.op.unknown(i):
                self.term[i] = ti.Vector([self._apply_row(i), 0.0])
            else:
                self.q[i] = 0.0
                self.term[i] = ti.Vector([0.0, 0.0])

    @ti.kernel
    def _pass(self, start: ti.i32, first: ti.i32, tol2: float, max_iter: ti.i32) -> ti.types.vector(2, float):
        """start = 1: the solve's start: |b|^2 (1 where b = 0), the iteration count 0, r = b - A p0 and
        z = M^-1 r with their dot products. start = 0: one PCG iteration (alpha, beta and the stopping test on
        the device). Returns (|b|^2, r.r), r.r = -1 after an inactive iteration (converged, or at max_iter):
        the host's one read per iteration. The start and the iteration are one kernel, so that the operator's
        product and the preconditioner are compiled once (a PCG kernel less to compile in every fluid scene);
        the start's own loop runs over range(n * start), empty in an iteration."""
        op, M = self.op, self.M
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n * start):
            self.term[i] = ti.Vector([op.b[i] ** 2, 0.0])  # b = 0 off the unknowns
            self.z[i] = op.p[i]  # the start's direction is p0 (beta = 0: d is irrelevant)
        ti.loop_config(serialize=True)
        for _ in range(1):
            if start == 1:
                self.red[3] = self._ordered_sum()[0]
                if self.red[3] == 0.0:
                    self.red[3] = 1.0
                self.red[5] = 0.0
        act = 0
        if start == 1 or (self.red[2] > tol2 * self.red[3] and self.red[5] < max_iter):
            act = 1
        beta = 0.0
        if start == 0 and first == 0 and self.red[4] != 0.0:
            beta = self.red[1] / self.red[4]
        self._direction(beta, act)
        op.pre_apply(act)
        for i in range(self.n):  # q = A dn
            if act == 1 and op.unknown(i):
                self.term[i][0] = self._apply_row(i)
            elif start == 1:
                self.q[i] = 0.0
                self.term[i] = ti.Vector([0.0, 0.0])
        ti.loop_config(serialize=True)
        for _ in range(1):
            self.red[0] = self._ordered_sum()[0]  # d.q (the start, an inactive iteration: unused)
            if start == 0:
                alpha = 0.0
                if act == 1:
                    if self.red[0] > 0.0:
                        alpha = self.red[1] / self.red[0]
                    self.red[4] = self.red[1]
                    self.red[5] += 1.0
                self.red[6] = alpha
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n):  # the start: r = b - q; an iteration: p += alpha d, r -= alpha q, z = M^-1 r
            if start == 1:
                if op.unknown(i):
                    self.r[i] = op.b[i] - self.q[i]
            elif act == 1 and op.unknown(i):
                alpha = self.red[6]
                dn = self.dn[i]
                self.d[i] = dn
                op.p[i] += alpha * dn
                ri = self.r[i] - alpha * self.q[i]
                self.r[i] = ri
                if ti.static(not M.global_pass):
                    zi = M.value(i, ri)
                    self.z[i] = zi
                    self.term[i][1] = ri * zi
                self.term[i][0] = ri * ri
        if ti.static(M.global_pass):  # the preconditioner needs every r first
            M.correct(self.r, act)
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n):  # z = M^-1 r and the terms (r.r, r.z)
            if start == 1:
                if op.unknown(i):
                    ri = self.r[i]
                    zi = M.value(i, ri)
                    self.z[i] = zi
                    self.term[i] = ti.Vector([ri * ri, ri * zi])
                else:
                    self.r[i] = 0.0
                    self.z[i] = 0.0
                    self.term[i] = ti.Vector([0.0, 0.0])  # stays 0 for the whole solve (the unknowns are fixed)
            elif ti.static(M.global_pass):
                if act == 1 and op.unknown(i):
                    ri = self.r[i]
                    zi = M.value(i, ri)
                    self.z[i] = zi
                    self.term[i][1] = ri * zi
        rr = -1.0
        ti.loop_config(serialize=True)
        for _ in range(1):  # (inactive: the terms are unchanged, so are r.z and r.r)
            t = self._ordered_sum()
            self.red[1] = t[1]
            self.red[2] = t[0]
            if act == 1:
                rr = t[0]
        return ti.Vector([self.red[3], rr])

    def apply(self, beta: float):
        """q = A (z + beta d) and red[0] = dn . q (ordered sum)."""
        self._apply_rows(beta)
        self._reduce_into(0, -1)

    def start(self):
        """The preconditioner's set-up, then |b|^2, r = b - A p0 and z = M^-1 r with their dot products.
        Returns (|b|^2, r.r)."""
        self.M.prepare()
        v = self._pass(1, 1, 0.0, 0)
        return float(v[0]), float(v[1])

    def solve(self):
        """PCG on A p = b over the unknowns, warm-started from p. Returns (iters, rel_res, ok)."""
        bb, rr = self.start()
        tol2 = self.tol ** 2
        first, it = 1, 0
        while rr > tol2 * bb and it < self.max_iter:
            rr_new = float(self._pass(0, first, tol2, self.max_iter)[1])
            first = 0
            if rr_new < 0.0:  # no progress possible (breakdown): stop and report
                break
            rr = rr_new
            it += 1
        rel = math.sqrt(rr / bb)
        return it, rel, rel <= self.tol
