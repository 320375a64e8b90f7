"""Contact of the elastic bodies with the walls and with each other (``solid_solver.contact``).

A penalty on a smoothed face. Each solid particle a measures how deep it sits in what it may touch by a
kernel sum, its *contact fraction*

    chi_a = sum_w V_w W(x_a - x_w, h_w)        (the walls' particles, still or moving, for a free body's particle)
    chi_a = sum_j V_j W(x_a - x_j, h_s)        (the particles of the other bodies)

which is 1 deep in a wall or body, about 1/2 on its face and falls to 0 one support out: a smooth
function of the distance to the face, the same wherever along the face the particle is (the kernel sum
over a lattice: within 0.07 % at the resting height, 0.9 % a quarter spacing in), so that a particle sliding along a face meets no bumps (no sticking, no
lattice snagging). A particle whose surface, half its own spacing from its centre, reaches the face has
chi = chi0 (``face_fraction`` of a flat half-lattice at that distance). Past it, the particle carries the
contact energy k (chi_a - chi0)^2 and the contact pressure

    pi_a = max(0, 2 k (chi_a - chi0) + c dchi_a/dt),

and the forces are the exact gradient of the total contact energy: on a particle a of a body,

    F_a = -pi_a sum_w V_w grad W_aw                              (walls: no reaction, their motion is prescribed)
    F_a = -sum_j (pi_a V_j + pi_j V_a) grad W_aj                  (another body's particles j)

so a pair's forces are equal and opposite (momentum is kept) and they never pull. A body with a friction
coefficient mu_f (``solids.<name>.friction``) also feels, on each particle pressed into a wall, Coulomb friction
against its slide v_t (its velocity less the part along grad chi_a, the wall's normal):

    F_t = -min(mu_f |F_a|, m_a |v_t| / dt) v_t / |v_t|,

at most the force that stops the slide in one solid step, so it takes energy out and never drives a particle
back (a particle held by it is at rest on the wall to within one step's tangential impulse). The damping part
c dchi/dt is that of the Rayleigh function sum c/2 (dchi/dt)^2: it only takes energy out (clipping pi at 0
keeps that), and it acts only while a particle is pressed in.

Stiffness: linearised about the face, F = 2 k g0^2 delta for a penetration delta (g0 = |grad chi| on the
face), set to ``stiffness`` x the body's P-wave modulus M = lambda + 2 mu, the stiffness of one lattice
layer of the body itself; the contact's frequency is then sqrt(stiffness) c_p / solid_dx, inside the solid
step's limit (dt_S = dt_safety h / c_p). Between bodies the two particles' energies share it, and the
softest body's M is taken (a stiff body's M on a light particle would need a shorter step). The damping
is ``damping`` x the critical 2 sqrt(k_eff m_a).

A moving wall (``walls.<name>.motion``) is placed by its law at the start of each fluid step's solid sub-steps
(``place_moving``) and goes on at its velocity through them (``tick``), and its velocity enters the damping's rate,
dchi_a/dt = sum_w V_w grad W_aw . (v_a - v_w), and the friction's slide (v_a less the walls' kernel-weighted
velocity): a paddle pushes a body without pulling it and without stopping it dead.

Who touches what: a free body (no clamp) touches every wall, still or moving; any two different bodies
touch each other. A clamped body takes no wall contact (its clamp sits in a wall). The still walls' particles
are binned once; the bodies' particles are binned on their positions at the last rebuild in cells one skin
(h_s) wider than the support, and the solver rebuilds when a particle has moved half the skin since.
"""
import math

import numpy as np
import taichi as ti

from .. import sph_kernel as K
from ..neighbors import CellGrid
from ..structs import struct

WallSum = struct(chi=float, g=ti.types.vector(2, float), rate=float, wv=ti.types.vector(2, float))
BodySum = struct(chi=float, rate=float)
Force = struct(f=ti.types.vector(2, float))


def face_fraction(s: float, h: float, d: float, phases: int = 16):
    """(chi0, g0): the kernel sum sum V W(x - x_w, h) of a flat half-lattice of spacing s (rows at -(k + 1/2) s
    under the face y = 0, V = s^2) at the height d above its face, averaged along the face, and its rate of
    rise with depth, -d chi / d d (numpy)."""
    rows = int(math.ceil(K.SUPPORT * h / s)) + 2
    cols = int(math.ceil(K.SUPPORT * h / s)) + 2
    yk = -(np.arange(rows) + 0.5) * s
    xi = (np.arange(-cols, cols + 1) + 0.5) * s

    def chi(dd):
        out = 0.0
        for ph in np.arange(phases) / phases * s:
            X, Y = np.meshgrid(xi + ph, yk - dd, indexing="ij")
            out += s * s * K.w_np(np.hypot(X, Y), h).sum()
        return out / phases

    eps = 1e-4 * s
    return chi(d), (chi(d - eps) - chi(d + eps)) / (2 * eps)


@ti.data_oriented
class Contact:
    """The contact fractions, pressures and forces of a SolidSolver's particles (module docstring)."""

    def __init__(self, solver, cfg, walls):
        self.s = solver
        n = solver.n
        con = cfg.solid_solver.contact
        self.kappa, self.zeta = float(con.stiffness), float(con.damping)
        free_blocks = [i for i, b in enumerate(cfg.solids.values()) if b.clamp is None]
        # the still walls' particles, binned once; the moving walls' particles (few: a paddle, a piston), placed by
        # their laws once per call of place_moving and walked all
        xw = np.zeros((0, 2))
        self.moving = []  # (motion, the particles' places at t = 0) of each moving wall
        if walls is not None and walls.n and free_blocks:
            still = [i for i, w in enumerate(cfg.walls.values()) if w.motion is None]
            xw = np.asarray(walls.x, float)[np.isin(walls.block, still)]
            self.moving = [(w.motion, np.asarray(walls.x, float)[walls.block == i])
                           for i, w in enumerate(cfg.walls.values()) if w.motion is not None]
        self.moving_on = bool(self.moving) and self.kappa > 0
        self.walls_on = (bool(len(xw)) or self.moving_on) and self.kappa > 0
        self.bodies_on = len(cfg.solids) > 1 and self.kappa > 0
        self.on = self.walls_on or self.bodies_on
        if not self.on:  # a scene of one clamped body: nothing to build
            return
        self.h_s = float(cfg.solid_h)
        self.vol = float(cfg.solid_dx) ** 2
        self.free = ti.field(ti.i32, n)
        free = np.isin(solver._block_np, free_blocks).astype(np.int32)
        self.free.from_numpy(free)
        self.pi_w = ti.field(float, n)  # contact pressures (pass 1) and the walls' grad chi
        self.gchi_w = ti.Vector.field(2, float, n)
        self.pi_s = ti.field(float, n)
        nb = len(cfg.solids)
        self.kw, self.cw = ti.field(float, nb), ti.field(float, nb)  # per body: k, c of the wall contact
        self.mu_f = ti.field(float, nb)  # per body: the Coulomb friction coefficient against the walls
        # friction compiled in wherever a free body touches walls (a live key: mu_f = 0 adds an exact zero)
        self.friction_on = self.walls_on
        self.ks, self.cs = ti.field(float, nb), ti.field(float, nb)  # of the body contact
        self.chi0_w = self.g0_w = self.chi0_s = self.g0_s = 0.0
        if self.walls_on:
            self.h_w = float(cfg.h)
            self.vol_w = float(cfg.dx) ** 2
            self.chi0_w, self.g0_w = face_fraction(cfg.dx, cfg.h, 0.5 * cfg.solid_dx)
            self.n_wall = len(xw)
            self.xw = ti.Vector.field(2, float, max(self.n_wall, 1))
            self.wgrid = CellGrid(cfg.domain.min, cfg.domain.max, K.SUPPORT * self.h_w, max(self.n_wall, 1))
            lo, hi = np.asarray(cfg.domain.min, float), np.asarray(cfg.domain.max, float)
            xw = xw[np.all((xw >= lo) & (xw <= hi), axis=1)]  # wall layers beyond the domain touch nothing
            self.n_wall = len(xw)
            self.xw.from_numpy(np.ascontiguousarray(np.concatenate([xw, np.zeros((self.xw.shape[0] - len(xw), 2))])))
            self.wgrid.build(self.xw, self.n_wall, "wall particle")
            order = self.wgrid.order_numpy(self.n_wall)
            self.xw.from_numpy(np.ascontiguousarray(np.concatenate([xw[order], np.zeros((self.xw.shape[0] - len(xw), 2))])))
            if self.moving_on:
                self.n_moving = sum(len(x0) for _, x0 in self.moving)
                self.xm = ti.Vector.field(2, float, self.n_moving)  # the moving walls' particles and velocities
                self.vm = ti.Vector.field(2, float, self.n_moving)
                self.vw = ti.Vector.field(2, float, n)  # the walls' kernel-weighted velocity at a (friction's slide)
                self.tau = ti.field(float, ())  # the time since they were placed
                self.place_moving(0.0)
        if self.bodies_on:
            self.chi0_s, self.g0_s = face_fraction(cfg.solid_dx, cfg.solid_h, 0.5 * cfg.solid_dx)
            self.skin = self.h_s
            self.xb = ti.Vector.field(2, float, n)  # the positions of the last rebuild
            self.xc = ti.Vector.field(2, float, n)  # the positions of pass 1, which pass 2 reads
            self.bgrid = CellGrid(cfg.domain.min, cfg.domain.max, K.SUPPORT * self.h_s + self.skin, n)
            self.drift = ti.field(float, ())
        self.set_material(cfg)

    def set_material(self, cfg):
        """k and c of each body from its P-wave modulus and particle mass (module docstring)."""
        if not self.on:
            return
        M = np.array([s.material.lame_lambda + 2 * s.material.shear_modulus for s in cfg.solids.values()])
        m = np.array([s.particle_density(cfg.solid_dx) for s in cfg.solids.values()]) * self.vol
        kw = cw = ks = cs = np.zeros(len(M))
        if self.walls_on:
            kw = self.kappa * M / (2 * self.g0_w ** 2)
            cw = 2 * self.zeta * np.sqrt(self.kappa * M * m) / self.g0_w ** 2
        if self.bodies_on:  # two energies share the pair's stiffness; the softest body's modulus
            ks = np.full(len(M), self.kappa * M.min() / (4 * self.g0_s ** 2))
            cs = self.zeta * np.sqrt(self.kappa * M.min() * m) / self.g0_s ** 2
        mu_f = np.array([s.friction for s in cfg.solids.values()], float)
        for f, a in ((self.kw, kw), (self.cw, cw), (self.ks, ks), (self.cs, cs), (self.mu_f, mu_f)):
            f.from_numpy(np.asarray(a, float))

    def place_moving(self, t: float):
        """The moving walls' particles at their laws' positions and velocities of time t (``motion.place``; the
        solid solver places them at the start of each fluid step's sub-steps; ``tick`` carries them on)."""
        if not self.moving_on:
            return
        from ..motion import place
        xs, vs = zip(*(place(m, x0, t) for m, x0 in self.moving))
        self.xm.from_numpy(np.ascontiguousarray(np.concatenate(xs)))
        self.vm.from_numpy(np.ascontiguousarray(np.concatenate(vs)))
        self.tau[None] = 0.0

    @ti.func
    def tick(self, dt):
        """The time since place_moving, one solid step on (the moving walls go on at their velocity)."""
        if ti.static(self.moving_on):
            self.tau[None] += dt

    # ---- the bodies' bins -----------------------------------------------------------------------
    @ti.kernel
    def _positions(self):
        s = self.s
        for a in range(s.n):
            self.xb[a] = s.X0[a] + s.u[a]
        self.drift[None] = 0.0

    def rebuild(self):
        """Bin the bodies' particles where they are now (the body contact's cells)."""
        if self.bodies_on:
            self._positions()
            self.bgrid.build(self.xb, self.s.n, "solid particle")

    def stale(self) -> bool:
        """Whether a particle has moved half the skin since the last rebuild."""
        return self.bodies_on and self.drift[None] > 0.5 * self.skin

    # ---- pass 1: the fractions and pressures ----------------------------------------------------
    @ti.func
    def _pair_wall(self, a, j, acc: ti.template()):
        r = self.s.X0[a] + self.s.u[a] - self.xw[j]
        if r.norm_sqr() < (K.SUPPORT * self.h_w) ** 2:
            acc.chi += self.vol_w * K.w(r.norm(), self.h_w)
            acc.g += self.vol_w * K.grad_w(r, self.h_w)

    @ti.func
    def _pair_body(self, a, j, acc: ti.template()):
        s = self.s
        b = self.bgrid.order[j]
        if s.block[b] != s.block[a]:
            r = s.X0[a] + s.u[a] - s.X0[b] - s.u[b]
            if r.norm_sqr() < (K.SUPPORT * self.h_s) ** 2:
                acc.chi += self.vol * K.w(r.norm(), self.h_s)
                acc.rate += self.vol * K.grad_w(r, self.h_s).dot(s.v[a] - s.v[b])

    @ti.func
    def pressures_at(self, a):
        """pi_a of the walls and of the other bodies (and grad chi of the walls) for particle a."""
        s = self.s
        blk = s.block[a]
        if ti.static(self.walls_on):
            pw = 0.0
            gw = ti.Vector.zero(float, 2)
            if self.free[a]:
                acc = WallSum(chi=0.0, g=ti.Vector.zero(float, 2), rate=0.0, wv=ti.Vector.zero(float, 2))
                self.wgrid.for_each_neighbor(a, s.X0[a] + s.u[a], self._pair_wall, acc)
                rate = acc.g.dot(s.v[a])  # d chi / dt (still walls)
                if ti.static(self.moving_on):
                    for j in range(self.n_moving):  # the moving walls' particles: d chi / dt with their velocity
                        r = s.X0[a] + s.u[a] - self.xm[j] - self.tau[None] * self.vm[j]
                        if r.norm_sqr() < (K.SUPPORT * self.h_w) ** 2:
                            wk = self.vol_w * K.w(r.norm(), self.h_w)
                            gk = self.vol_w * K.grad_w(r, self.h_w)
                            acc.chi += wk
                            acc.g += gk
                            rate += gk.dot(s.v[a] - self.vm[j])
                            acc.wv += wk * self.vm[j]
                    self.vw[a] = acc.wv / ti.max(acc.chi, 1e-300)
                if acc.chi > self.chi0_w:
                    pw = ti.max(0.0, 2.0 * self.kw[blk] * (acc.chi - self.chi0_w) + self.cw[blk] * rate)
                gw = acc.g
            self.pi_w[a] = pw
            self.gchi_w[a] = gw
        if ti.static(self.bodies_on):
            acc = BodySum(chi=0.0, rate=0.0)
            self.bgrid.for_each_neighbor(a, self.xb[a], self._pair_body, acc)
            ps = 0.0
            if acc.chi > self.chi0_s:
                ps = ti.max(0.0, 2.0 * self.ks[blk] * (acc.chi - self.chi0_s) + self.cs[blk] * acc.rate)
            self.pi_s[a] = ps
            self.xc[a] = s.X0[a] + s.u[a]

    # ---- pass 2: the forces ---------------------------------------------------------------------
    @ti.func
    def _pair_force(self, a, j, acc: ti.template()):
        # at the positions of pass 1: pass 2 moves the particles one after the other
        s = self.s
        b = self.bgrid.order[j]
        if s.block[b] != s.block[a]:
            r = self.xc[a] - self.xc[b]
            if r.norm_sqr() < (K.SUPPORT * self.h_s) ** 2:
                acc.f -= self.vol * (self.pi_s[a] + self.pi_s[b]) * K.grad_w(r, self.h_s)

    @ti.func
    def _friction(self, a, fw, dt):
        """Coulomb friction of the wall on particle a pressed in with the contact force fw (module docstring)."""
        s = self.s
        g = self.gchi_w[a]
        v = s.v[a]
        if ti.static(self.moving_on):
            v -= self.vw[a]  # the slide against the walls' own velocity
        vt = v - v.dot(g) / ti.max(g.norm_sqr(), 1e-300) * g
        speed = vt.norm()
        f = ti.Vector.zero(float, 2)
        if speed > 0.0:
            m = s.rho0[s.block[a]] * self.vol
            f = -ti.min(self.mu_f[s.block[a]] * fw.norm(), m * speed / dt) / speed * vt
        return f

    @ti.func
    def force_at(self, a, dt):
        """The contact force on particle a [N/m] from the pressures of pass 1 (dt: the solid step, which caps
        the friction)."""
        f = ti.Vector.zero(float, 2)
        if ti.static(self.walls_on):
            fw = -self.pi_w[a] * self.gchi_w[a]
            f += fw
            if ti.static(self.friction_on):
                if self.pi_w[a] > 0.0:
                    f += self._friction(a, fw, dt)
        if ti.static(self.bodies_on):
            acc = Force(f=ti.Vector.zero(float, 2))
            self.bgrid.for_each_neighbor(a, self.xb[a], self._pair_force, acc)
            f += acc.f
        return f

    @ti.func
    def track(self, a):
        """The largest distance a particle has moved since the last rebuild (``stale``)."""
        if ti.static(self.bodies_on):
            s = self.s
            ti.atomic_max(self.drift[None], (s.X0[a] + s.u[a] - self.xb[a]).norm())
