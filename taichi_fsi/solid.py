"""Total Lagrangian SPH elastic solid (METHOD.md section 4, eqs. [34-45]).

Everything is measured on the reference configuration X (t = 0):

- fixed neighbour lists (CSR, built once through the package's CellGrid, within each body only)
  and the reference kernel gradients ``g_ab = grad0 W(X_a - X_b)``;
- the corrected gradient weights ``G_ab``, with ``grad0 f_a = sum_b (f_b - f_a) (x) G_ab``:
  ``gradient_order: 1``: ``G_ab = V0_b L0_a g_ab``, ``L0_a = M_a^-1``,
  ``M_a = sum_b V0_b g_ab (x) (X_b - X_a)`` (METHOD.md 4; exact for linear f);
  ``gradient_order: 2``: the weighted least-squares fit of a quadratic Taylor polynomial with the
  weights ``V0_b |dW/dr| / r`` of the L0 form (exact for quadratic f; identical to order 1 where
  the support is full and symmetric; at a free surface order 1 returns the strain of the
  neighbourhood's centroid, which softens a bending plate by ~0.5 dx of thickness per face).

One solid step (central difference; two parallel passes, several steps per kernel launch):

1. ``_stress``: ``F_a = I + sum_b (U_b - U_a) (x) G_ab``  (eq. [40]); the material gives the first
   Piola-Kirchhoff stress P(F) (eqs. [35-39]); the kernel stores it, the cofactor ``J F^-T`` and a
   copy of the current positions and velocities for step 2.
2. ``_momentum``: ``du_a/dt = (1/rho0) sum_b (P_a G_ab - P_b G_ba)``, the exact derivative of the
   discrete strain energy ``sum_a V0 W(F_a)``; with order 1 it is the METHOD.md form
   ``(1/rho0) sum_b V0_b (P_a L0_a + P_b L0_b) g_ab`` (eqs. [34, 44]). Antisymmetric in a, b:
   linear momentum is conserved to rounding
   ``- sum_b m_b Pi_ab (J F^-T)_ab g_ab``  (Monaghan artificial viscosity, eqs. [41-43], the
   reference-frame form ``P^Pi = -rho0^2 Pi J F^-T``) ``+ f_fluid``; then the update
   ``v^{n+1/2} = ((1 - xi dt/2) v^{n-1/2} + dt a^n) / (1 + xi dt/2)``, ``U^{n+1} = U^n + dt v^{n+1/2}``,
   which is eq. [45] written with the half-step velocity. Clamped particles keep U = 0, v = 0.

Clamps (``clamp_condition``): ``fixed`` (METHOD.md 4) holds the clamp particles at U = 0 and lets
them carry stress; ``mirror`` makes them stress-free ghosts whose displacement is the odd image
``-U`` of the body particle mirrored across the clamp face, so that U = 0 on the face itself (a
fixed clamp acts ~1.7 dx inside the clamp box and lengthens the plate's period by ~1.7 % at
dx = 2 mm). The ghost's force is passed back to its body particle (chain rule through
``U_ghost = -U_body``), so the force stays the exact derivative of the body's strain energy and
the clamp particles themselves never move.

Materials are pure ``@ti.func`` of F (``cauchy_stress``, ``pk1_stress``; ``svk_pk1_stress`` for the
hyperelastic option ``material.model: saint_venant_kirchhoff``; ``strain_energy``).
"""
import math

import numpy as np
import taichi as ti

from . import sph_kernel as K
from .config import SceneConfig
from .neighbors import CellGrid


# ---- material: plane-strain Hooke law on the Euler-Almansi strain ----------------------------------
@ti.func
def green_lagrange(F):
    """E = (F^T F - I) / 2 = (L + L^T + L^T L) / 2 with L = F - I  (eq. [39])."""
    return 0.5 * (F.transpose() @ F - ti.Matrix.identity(float, 2))


@ti.func
def cauchy_stress(F, lam, mu):
    """sigma = lam tr(e) I + 2 mu e, e = F^-T E F^-1 the Euler-Almansi strain (eqs. [37, 38])."""
    Finv = F.inverse()
    e = Finv.transpose() @ green_lagrange(F) @ Finv
    return lam * e.trace() * ti.Matrix.identity(float, 2) + 2.0 * mu * e


@ti.func
def pk1_stress(F, lam, mu):
    """First Piola-Kirchhoff stress P = J sigma F^-T  (eq. [35], standard convention)."""
    return F.determinant() * cauchy_stress(F, lam, mu) @ F.inverse().transpose()


@ti.func
def svk_pk1_stress(F, lam, mu):
    """Saint Venant-Kirchhoff: P = F S, S = lam tr(E) I + 2 mu E (hyperelastic, energy below)."""
    E = green_lagrange(F)
    return F @ (lam * E.trace() * ti.Matrix.identity(float, 2) + 2.0 * mu * E)


@ti.func
def svk_cauchy_stress(F, lam, mu):
    """sigma = P F^T / J for the Saint Venant-Kirchhoff law."""
    return svk_pk1_stress(F, lam, mu) @ F.transpose() / F.determinant()


MODELS = ("hooke_almansi", "saint_venant_kirchhoff")  # Material.model -> index in the kernels


@ti.func
def material_pk1(model, F, lam, mu):
    P = ti.Matrix.zero(float, 2, 2)
    if model == 0:
        P = pk1_stress(F, lam, mu)
    else:
        P = svk_pk1_stress(F, lam, mu)
    return P


@ti.func
def material_cauchy(model, F, lam, mu):
    s = ti.Matrix.zero(float, 2, 2)
    if model == 0:
        s = cauchy_stress(F, lam, mu)
    else:
        s = svk_cauchy_stress(F, lam, mu)
    return s


@ti.func
def strain_energy(F, lam, mu):
    """Stored energy per reference volume, lam/2 tr(E)^2 + mu E:E (Saint Venant-Kirchhoff; the
    Hooke law above has this energy to second order in the strain)."""
    E = green_lagrange(F)
    return 0.5 * lam * E.trace() ** 2 + mu * (E * E).sum()


def cantilever_mode_shape(x, kL, length):
    """f(x) / f(L) of the clamped-free beam mode (METHOD.md section 6); x from the clamp face."""
    k = kL / length

    def f(s):
        return ((math.cos(kL) + math.cosh(kL)) * (np.cosh(k * s) - np.cos(k * s))
                + (math.sin(kL) - math.sinh(kL)) * (np.sinh(k * s) - np.sin(k * s)))
    return f(np.asarray(x, float)) / f(length)


def reference_gradients(X0, start, nb, g, vol, h, correct=True, order=2):
    """Corrected gradient weights G (n_pairs, 2) on the reference configuration (numpy, once).

    X0 (n, 2); CSR neighbours start (n+1,), nb (n_pairs,); g (n_pairs, 2) = grad0 W_ab."""
    n = len(X0)
    a = np.repeat(np.arange(n), np.diff(start))
    d = X0[nb] - X0[a]  # X_b - X_a
    if not correct:
        return vol * g
    r = np.linalg.norm(d, axis=1)
    om = vol * np.where(r > 0, -(g * (-d)).sum(1) / np.maximum(r, 1e-300) ** 2, 0.0)  # V0 |W'| / r
    if order == 1:
        basis = d / h
    else:
        s = d / h
        basis = np.stack([s[:, 0], s[:, 1], 0.5 * s[:, 0] ** 2, s[:, 0] * s[:, 1], 0.5 * s[:, 1] ** 2], 1)
    m = basis.shape[1]
    A = np.zeros((n, m, m))
    np.add.at(A, a, om[:, None, None] * basis[:, :, None] * basis[:, None, :])
    ok = np.abs(np.linalg.det(A)) > 1e-12 * np.abs(A).max(axis=(1, 2)) ** m
    A[~ok] = np.eye(m)  # isolated particles: no correction possible (they get zero gradients)
    Ainv = np.linalg.inv(A)
    coef = np.einsum("kij,kj->ki", Ainv[a], basis)[:, :2] / h  # rows of the linear part
    G = om[:, None] * coef
    G[~ok[a]] = vol * g[~ok[a]]
    return G


def reverse_pairs(start, nb):
    """For each CSR entry k = (a, b), the entry of (b, a) (the lists are symmetric)."""
    n = len(start) - 1
    a = np.repeat(np.arange(n), np.diff(start))
    key = a.astype(np.int64) * n + nb
    rkey = nb.astype(np.int64) * n + a
    srt = np.argsort(key)
    pos = np.searchsorted(key[srt], rkey)
    rev = srt[pos]
    assert np.array_equal(key[rev], rkey), "solid neighbour lists are not symmetric"
    return rev


def mirror_partners(cfg: SceneConfig, x, block, clamped):
    """ghost_of (n,): for a clamp particle of a block with clamp_condition: mirror, the index of the
    body particle at its mirror image across the clamp face (-1 where there is none, and for every
    other particle); mirror_of (n,) is the inverse map."""
    n = len(x)
    ghost_of = np.full(n, -1, np.int32)
    dx = cfg.solid_dx
    for bi, (name, s) in enumerate(cfg.solids.items()):
        if s.clamp is None or s.clamp_condition != "mirror":
            continue
        b, c = s.shape.box, s.clamp.box
        tol = 1e-9 + 0.01 * dx
        faces = [(0, -1, c.max[0] <= b.min[0] + tol), (0, 1, c.min[0] >= b.max[0] - tol),
                 (1, -1, c.max[1] <= b.min[1] + tol), (1, 1, c.min[1] >= b.max[1] - tol)]
        face = [(ax, side) for ax, side, ok in faces if ok]
        if len(face) != 1:
            raise ValueError(f"solids.{name}: clamp_condition mirror needs a clamp box that touches exactly one "
                             f"face of the shape (clamp {c.min}..{c.max}, shape {b.min}..{b.max})")
        ax, side = face[0]
        body = np.nonzero((block == bi) & (clamped == 0))[0]
        # the face is the body lattice's own (last row + dx/2), not the box face: a box that is no
        # multiple of dx ends short of its lattice face (the 79 mm gate at dx = 2 mm: rows to 0.077,
        # face 0.078), and mirrored across the box face no ghost met a body particle; the clamp
        # then held U = 0 with stress-free particles, a hinge (+83 % static deflection)
        pos = x[body, ax].max() + 0.5 * dx if side > 0 else x[body, ax].min() - 0.5 * dx
        key = {tuple(k): i for k, i in zip(np.round(x[body] / (0.5 * dx)).astype(np.int64).tolist(), body)}
        for ci in np.nonzero((block == bi) & (clamped != 0))[0]:
            img = x[ci].copy()
            img[ax] = 2 * pos - img[ax]
            j = key.get(tuple(np.round(img / (0.5 * dx)).astype(np.int64).tolist()))
            if j is not None and np.linalg.norm(x[j] - img) < 0.01 * dx:
                ghost_of[ci] = j
            elif abs(x[ci, ax] - pos) < K.SUPPORT * cfg.solid_h:
                raise ValueError(f"solids.{name}: the mirror clamp particle at {x[ci].tolist()} (within the kernel "
                                 f"support of the clamp face {'xy'[ax]} = {pos:g}) has no body particle at "
                                 f"its image {img.tolist()}: give the clamp box the body's width")
    mirror_of = np.full(n, -1, np.int32)
    has = ghost_of >= 0
    mirror_of[ghost_of[has]] = np.nonzero(has)[0]
    return ghost_of, mirror_of


def initial_velocity(cfg: SceneConfig, x, block, clamped):
    """Initial velocities (n, 2) of the solid particles from each block's initial_velocity."""
    v = np.zeros_like(x)
    for bi, (name, s) in enumerate(cfg.solids.items()):
        sel = (block == bi) & (clamped == 0)
        iv = s.initial_velocity
        kind = iv.kind if iv is not None else "none"
        if kind == "uniform":
            v[sel] = iv.uniform.value
        elif kind == "cantilever_mode":
            cm = iv.cantilever_mode
            box = s.shape.box
            length = cm.length if cm.length is not None else box.max[0] - box.min[0]
            xs = x[sel, 0] - box.min[0]  # from the clamp face: the shape's min x
            v[sel, 1] = cm.V0 * s.material.sound_speed * cantilever_mode_shape(xs, cm.kL, length)
    return v


# Steps per kernel launch. 1: one launch per step (both passes in one kernel). 4 saves another ~20 %
# of the step time at ~1,000 particles (Taichi's Python-side launch cost is ~50 us) but compiles
# ~5 s longer (the passes are unrolled), which only pays off beyond a few simulated seconds.
STEPS_PER_LAUNCH = 1


@ti.data_oriented
class SolidSolver:
    """TLSPH elastic bodies of a scene. Particle order is the cell order of the reference layout
    (``layout_order[k]`` is the layout index of particle k)."""

    def __init__(self, cfg: SceneConfig, layout):
        self.cfg = cfg
        self.names = list(layout.names)
        n = self.n = int(layout.n)
        self.h = float(cfg.solid_h)
        self.vol = float(cfg.solid_dx) ** 2  # reference volume V0 of every particle (2D)
        av = cfg.solid_solver.artificial_viscosity
        self.alpha, self.beta = float(av.alpha), float(av.beta)
        self.viscous = self.alpha > 0.0 or self.beta > 0.0
        self.correct = bool(cfg.solid_solver.kernel_correction)
        mats = [s.material for s in cfg.solids.values()]
        nb = len(mats)
        # the density each body's particles carry (solids.<name>.mass: the box's mass shared out, by default)
        rho = [s.particle_density(cfg.solid_dx) for s in cfg.solids.values()]
        self.c_p = max(m.p_wave_speed_at(r) for m, r in zip(mats, rho))

        # per-body constants (small fields, indexed by block)
        self.lam = ti.field(float, nb)
        self.mu = ti.field(float, nb)
        self.rho0 = ti.field(float, nb)
        self.c0 = ti.field(float, nb)
        self.xi = ti.field(float, nb)
        self.model = ti.field(ti.i32, nb)
        self.model.from_numpy(np.array([MODELS.index(m.model) for m in mats], np.int32))
        self.lam.from_numpy(np.array([m.lame_lambda for m in mats], float))
        self.mu.from_numpy(np.array([m.shear_modulus for m in mats], float))
        self.rho0.from_numpy(np.array(rho, float))
        self.c0.from_numpy(np.array([m.sound_speed_at(r) for m, r in zip(mats, rho)], float))
        self.xi.from_numpy(np.array([s.damping for s in cfg.solids.values()], float))
        self._rho0_np = np.array(rho, float)

        # reference configuration (set once)
        self.X0 = ti.Vector.field(2, float, n)
        self.block = ti.field(ti.i32, n)
        self.clamped = ti.field(ti.i32, n)
        self.elastic = ti.field(ti.i32, n)  # 0: a stress-free clamp particle (mirror clamps)
        self.ghost_of = ti.field(ti.i32, n)  # mirror clamps: the body particle a ghost copies (-1: none)
        self.mirror_of = ti.field(ti.i32, n)  # the ghost of a body particle (-1: none)
        self.nb_start = ti.field(ti.i32, n + 1)
        # integrated state
        self.u = ti.Vector.field(2, float, n)
        self.v = ti.Vector.field(2, float, n)
        # per-step scratch
        self.F = ti.Matrix.field(2, 2, float, n)
        self.P = ti.Matrix.field(2, 2, float, n)  # first Piola-Kirchhoff stress
        self.cof = ti.Matrix.field(2, 2, float, n)  # J F^-T
        self.xs = ti.Vector.field(2, float, n)
        self.vs = ti.Vector.field(2, float, n)
        self.sigma = ti.Matrix.field(2, 2, float, n)
        # coupling: acceleration from the fluid, held over a fluid step
        self.f_fluid = ti.Vector.field(2, float, n)
        self.gravity = ti.Vector([float(cfg.gravity[0]), float(cfg.gravity[1])])
        # diagnostics (0-D)
        self.diag_ke = ti.field(float, ())
        self.diag_ee = ti.field(float, ())
        self.diag_umax = ti.field(float, ())
        self.diag_bad = ti.field(ti.i32, ())

        # sort the layout into cell order once, then build the fixed neighbour lists
        x = np.asarray(layout.x, float)
        self.X0.from_numpy(x)
        self.grid = CellGrid(cfg.domain.min, cfg.domain.max, K.SUPPORT * self.h, n)
        self.grid.build(self.X0, n, "solid particle")
        order = self.grid.order_numpy(n).astype(np.int64)
        self.layout_order = order
        x = x[order]
        blk = np.asarray(layout.block, np.int32)[order]
        clamp = np.asarray(layout.extra["clamped"], np.int32)[order]
        self.X0.from_numpy(x)
        self.block.from_numpy(blk)
        self.clamped.from_numpy(clamp)
        self.grid.build(self.X0, n, "solid particle")
        self._X0_np, self._block_np, self._clamped_np = x, blk, clamp
        self._mass_np = self._rho0_np[blk] * self.vol  # particle masses (momentum, fluid_force)
        self._point_sets = []  # material-point probe fields (add_points)
        ghost_of, mirror_of = mirror_partners(cfg, x, blk, clamp)
        mirror_blocks = [i for i, s in enumerate(cfg.solids.values()) if s.clamp_condition == "mirror"]
        elastic = ~((clamp != 0) & np.isin(blk, mirror_blocks))
        self.ghost_of.from_numpy(ghost_of)
        self.mirror_of.from_numpy(mirror_of)
        self.elastic.from_numpy(elastic.astype(np.int32))
        self._elastic_np = elastic
        self.has_mirror = bool(mirror_blocks)

        cnt = ti.field(ti.i32, n)
        self._count_neighbours(cnt)
        start = np.zeros(n + 1, np.int32)
        start[1:] = np.cumsum(cnt.to_numpy())
        self.n_pairs = int(start[-1])
        self.nb_start.from_numpy(start)
        self.nb = ti.field(ti.i32, max(1, self.n_pairs))
        self.g = ti.Vector.field(2, float, max(1, self.n_pairs))
        self.G = ti.Vector.field(2, float, max(1, self.n_pairs))  # G_ab
        self.Gr = ti.Vector.field(2, float, max(1, self.n_pairs))  # G_ba of the same pair
        self.Gsum = ti.Vector.field(2, float, n)  # sum_b G_ab
        self._fill_neighbours()
        nbs, gs = self.nb.to_numpy()[:self.n_pairs], self.g.to_numpy()[:self.n_pairs]
        G = reference_gradients(x, start, nbs, gs, self.vol, self.h, self.correct,
                                cfg.solid_solver.gradient_order)
        rev = reverse_pairs(start, nbs)
        if self.n_pairs:
            self.G.from_numpy(G)
            self.Gr.from_numpy(G[rev])
            gsum = np.zeros((n, 2))
            np.add.at(gsum, np.repeat(np.arange(n), np.diff(start)), G)
            self.Gsum.from_numpy(gsum)

        self.v.from_numpy(initial_velocity(cfg, x, blk, clamp))
        self.t = 0.0
        self.steps = 0
        self.energy_history = []  # (t, kinetic, elastic) at the end of every advance()
        self.peak = None  # snapshot at the first maximum of max |U| (benchmark figures)
        self._peak_open = True
        self._diagnose()
        self._record()

    # ---- reference configuration (once) ---------------------------------------------------------
    @ti.func
    def _is_neighbour(self, i, j):
        return j != i and self.block[i] == self.block[j] and \
            (self.X0[i] - self.X0[j]).norm() < K.SUPPORT * self.h

    @ti.func
    def _count_pair(self, i, j, c: ti.template()):
        if self._is_neighbour(i, j):
            c += 1

    @ti.func
    def _fill_pair(self, i, j, k: ti.template()):
        if self._is_neighbour(i, j):
            self.nb[k] = j
            self.g[k] = K.grad_w(self.X0[i] - self.X0[j], self.h)
            k += 1

    @ti.kernel
    def _count_neighbours(self, cnt: ti.template()):
        for i in range(self.n):
            c = 0
            self.grid.for_each_neighbor(i, self.X0[i], self._count_pair, c)
            cnt[i] = c

    @ti.kernel
    def _fill_neighbours(self):
        for i in range(self.n):
            k = self.nb_start[i]
            self.grid.for_each_neighbor(i, self.X0[i], self._fill_pair, k)

    # ---- one step -------------------------------------------------------------------------------
    @ti.func
    def _u_seen(self, b):
        """The displacement a neighbour b contributes to F: its own, or for a mirror-clamp ghost the
        odd image -U of its body particle (U = 0 on the clamp face)."""
        u = self.u[b]
        if ti.static(self.has_mirror):
            g = self.ghost_of[b]
            if g >= 0:
                u = -self.u[g]
        return u

    @ti.func
    def _deformation_gradient(self, a):
        """F_a = I + sum_b (U_b - U_a) (x) G_ab  (eq. [40])."""
        s = ti.Matrix.identity(float, 2)
        ua = self._u_seen(a)
        for k in range(self.nb_start[a], self.nb_start[a + 1]):
            s += (self._u_seen(self.nb[k]) - ua).outer_product(self.G[k])
        return s

    @ti.func
    def _stress_at(self, a):
        """Step 1 for particle a: F, P(F) and the scratch step 2 reads."""
        F = self._deformation_gradient(a)
        b = self.block[a]
        self.F[a] = F
        P = ti.Matrix.zero(float, 2, 2)
        if self.elastic[a]:
            P = material_pk1(self.model[b], F, self.lam[b], self.mu[b])
        self.P[a] = P
        if ti.static(self.viscous):  # what the viscosity of step 2 reads
            self.cof[a] = F.determinant() * F.inverse().transpose()
            self.xs[a] = self.X0[a] + self.u[a]
            self.vs[a] = self.v[a]

    @ti.func
    def _viscous_pi(self, a, b, c):
        """Monaghan Pi_ab = (-alpha c phi + beta phi^2) / rho, phi = h r.v / (r^2 + 0.01 h^2), for
        approaching pairs (eqs. [41-43]); reference density (small strain)."""
        r = self.xs[a] - self.xs[b]
        rv = r.dot(self.vs[a] - self.vs[b])
        pi = 0.0
        if rv < 0.0:
            phi = self.h * rv / (r.norm_sqr() + 0.01 * self.h * self.h)
            pi = (-self.alpha * c * phi + self.beta * phi * phi)
        return pi

    @ti.func
    def _momentum_at(self, a, dt):
        """Step 2 for particle a: acceleration, then the central-difference update."""
        if self.clamped[a] == 0:
            blk = self.block[a]
            rho = self.rho0[blk]
            c = self.c0[blk]
            acc = self.P[a] @ self.Gsum[a]  # eq. [44]: sum_b (P_a G_ab - P_b G_ba)
            for k in range(self.nb_start[a], self.nb_start[a + 1]):
                b = self.nb[k]
                acc -= self.P[b] @ self.Gr[k]
                if ti.static(self.viscous):
                    # -m_b Pi_ab (J F^-T)_ab g_ab; rho0 Pi_ab is a stress
                    acc -= self.vol * rho * self._viscous_pi(a, b, c) * 0.5 * (self.cof[a] + self.cof[b]) @ self.g[k]
            if ti.static(self.has_mirror):
                g = self.mirror_of[a]
                if g >= 0:  # chain rule through U_ghost = -U_a: minus the ghost's own force
                    for k in range(self.nb_start[g], self.nb_start[g + 1]):
                        acc += self.P[self.nb[k]] @ self.Gr[k]
            acc = acc / rho + self.f_fluid[a] + self.gravity  # body force: the scene's gravity
            hx = 0.5 * self.xi[blk] * dt
            v = ((1.0 - hx) * self.v[a] + dt * acc) / (1.0 + hx)  # eq. [45]
            self.v[a] = v
            self.u[a] += dt * v

    @ti.kernel
    def _stress(self):
        for a in range(self.n):
            self._stress_at(a)

    @ti.kernel
    def _steps(self, dt: float, k: ti.template()):
        """k solid steps in one launch: each top-level loop is one parallel pass, and Taichi runs
        the passes of a kernel in order (the barrier between steps 1 and 2)."""
        for _ in ti.static(range(k)):
            for a in range(self.n):
                self._stress_at(a)  # 1. F, P(F)
            for a in range(self.n):
                self._momentum_at(a, dt)  # 2. momentum, update

    def stable_dt(self) -> float:
        """dt_S = dt_safety h / c_p, c_p the plane-strain P-wave speed of the stiffest body."""
        return self.cfg.solid_solver.dt_safety * self.h / self.c_p

    def advance(self, dt_s: float, nsub: int):
        """nsub central-difference steps of dt_s, STEPS_PER_LAUNCH steps per kernel launch."""
        nsub = int(nsub)
        for _ in range(nsub // STEPS_PER_LAUNCH):
            self._steps(dt_s, STEPS_PER_LAUNCH)
        for _ in range(nsub % STEPS_PER_LAUNCH):
            self._steps(dt_s, 1)
        self.t += dt_s * nsub
        self.steps += int(nsub)
        self._diagnose()
        self._record()

    # ---- diagnostics ----------------------------------------------------------------------------
    @ti.kernel
    def _diagnose(self):
        """Kinetic and elastic energy, max |U|, and the largest index of a non-finite or runaway
        particle (|v| above the P-wave speed)."""
        self.diag_ke[None] = 0.0
        self.diag_ee[None] = 0.0
        self.diag_umax[None] = 0.0
        self.diag_bad[None] = -1
        for a in range(self.n):
            b = self.block[a]
            F = self._deformation_gradient(a)
            v = self.v[a]
            m = self.rho0[b] * self.vol
            self.diag_ke[None] += 0.5 * m * v.norm_sqr()
            if self.elastic[a]:
                self.diag_ee[None] += self.vol * strain_energy(F, self.lam[b], self.mu[b])
            un = self.u[a].norm()
            ti.atomic_max(self.diag_umax[None], un)
            speed = v.norm()
            if not (speed <= self.c_p) or not (un <= 1e30):  # also catches NaN / inf
                ti.atomic_max(self.diag_bad[None], a)

    def _record(self):
        ke, ee, umax = float(self.diag_ke[None]), float(self.diag_ee[None]), float(self.diag_umax[None])
        self.energy_history.append((self.t, ke, ee))
        if self._peak_open and np.isfinite(umax):  # the first maximum of max |U| (then frozen)
            if self.peak is None or umax > self.peak["umax"]:
                self.peak = {"t": self.t, "umax": umax, "parts": self.snapshot()}
            elif umax < 0.5 * self.peak["umax"]:
                self._peak_open = False

    def health(self):
        bad = int(self.diag_bad[None])
        if bad < 0:
            return None
        x = self.X0[bad] + self.u[bad]
        v = self.v[bad]
        return (f"solid particle {bad} at ({x[0]:.6g}, {x[1]:.6g}) has velocity ({v[0]:.6g}, {v[1]:.6g}) "
                f"(non-finite or above the P-wave speed {self.c_p:.4g} m/s)")

    def energy(self):
        self._diagnose()
        return {"kinetic": float(self.diag_ke[None]), "elastic": float(self.diag_ee[None])}

    # ---- checkpoints (simulation.save_checkpoint / load_checkpoint) -----------------------------
    def state_fields(self):
        """The integrated state: restoring these fields continues the run unbroken."""
        return {"u": self.u, "v": self.v, "f_fluid": self.f_fluid}

    def state_scalars(self):
        return {"t": self.t, "steps": self.steps}

    def load_state_scalars(self, sc):
        self.t = float(sc["t"])
        self.steps = int(sc["steps"])
        self._diagnose()

    # ---- queries --------------------------------------------------------------------------------
    def nearest_particle(self, block_name, at) -> int:
        """Index of the particle of `block_name` nearest `at` in the reference configuration."""
        bi = self.names.index(block_name)
        idx = np.nonzero(self._block_np == bi)[0]
        d = np.linalg.norm(self._X0_np[idx] - np.asarray(at, float), axis=1)
        return int(idx[np.argmin(d)])

    def add_points(self, idx, at) -> int:
        """Register material points for ``point_displacements``: one per particle ``idx[q]``, at the
        reference point ``at[q]`` (None: the particle itself). The offsets X - X_a are uploaded once;
        returns the slot to read them by."""
        idx = np.asarray(idx, np.int64).reshape(-1)
        d = np.array([np.zeros(2) if a is None else np.asarray(a, float) - self._X0_np[i]
                      for i, a in zip(idx, at)], float).reshape(-1, 2)
        k = len(idx)
        fi, fd, fo = ti.field(ti.i32, max(k, 1)), ti.Vector.field(2, float, max(k, 1)), ti.Vector.field(2, float, max(k, 1))
        if k:
            fi.from_numpy(idx.astype(np.int32))
            fd.from_numpy(d)
        self._point_sets.append((fi, fd, fo, k))
        return len(self._point_sets) - 1

    def point_displacements(self, slot) -> np.ndarray:
        """Displacement of the material points of ``slot`` (``add_points``), carried from each particle by
        its deformation gradient (eq. [40], evaluated now): U(X) = U_a + (F_a - I)(X - X_a). That is exact
        for an affine deformation (a rigid rotation included), so a probe on a body's corner reads the
        corner, not the particle half a spacing inside it. Shape (k, 2)."""
        fi, fd, fo, k = self._point_sets[slot]
        if k == 0:
            return np.zeros((0, 2))
        self._material_points(fi, fd, fo, k)
        return fo.to_numpy()[:k]

    @ti.kernel
    def _material_points(self, fi: ti.template(), fd: ti.template(), fo: ti.template(), k: int):
        for q in range(k):
            a = fi[q]
            F = self._deformation_gradient(a)
            fo[q] = self._u_seen(a) + (F - ti.Matrix.identity(float, 2)) @ fd[q]

    def fluid_force(self, block_names) -> np.ndarray:
        """Net fluid load on each named body, sum of m f_fluid over its particles (the relaxed eq. [47]
        load the sub-steps apply; zero on clamp particles), per unit depth [N/m]: shape (len, 2)."""
        mf = self._mass_np[:, None] * self.f_fluid.to_numpy()
        return np.array([mf[self._block_np == self.names.index(name)].sum(axis=0) for name in block_names]).reshape(-1, 2)

    @ti.kernel
    def _cauchy(self):
        for a in range(self.n):
            b = self.block[a]
            sig = ti.Matrix.zero(float, 2, 2)
            if self.elastic[a]:
                sig = material_cauchy(self.model[b], self._deformation_gradient(a), self.lam[b], self.mu[b])
            self.sigma[a] = sig

    def snapshot(self) -> dict:
        self._cauchy()
        u = self.u.to_numpy()
        return {"x": self._X0_np + u, "X0": self._X0_np.copy(), "u": u, "v": self.v.to_numpy(),
                "sigma": self.sigma.to_numpy(), "block": self._block_np.copy(),
                "clamped": self._clamped_np.copy()}

    def momentum(self) -> np.ndarray:
        """Total linear momentum sum m v (tests, diagnostics)."""
        return (self._mass_np[:, None] * self.v.to_numpy()).sum(axis=0)
