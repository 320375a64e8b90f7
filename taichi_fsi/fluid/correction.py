"""Correction and advection (METHOD.md 2, eqs. [7-10, 13, 18, 19]).

    u^{n+1}_a = u*_a - (dt / rho) grad P_a                                                 eq. [18]
    r^{n+1}_a = r^n_a + dt (u^n_a + u^{n+1}_a) / 2                                         eq. [19]

The pressure gradient (``fluid_solver.gradient``, docs/METHOD.md 7.2) blends two forms per particle,

    grad P_a = s_a G^sym_a + (1 - s_a) G^cd_a,
    G^sym_a = sum_b V_b (P_a + P_b) grad W_ab                     (eqs. [8, 10]; every neighbour)
    G^cd_a  = sum_b V_b (P_b - P_a) L_a grad W_ab                 (eqs. [7, 13]; fluid and wet boundary)

The corrected difference is exact for a linear P, also in the free surface's truncated support, so still
water stays still; it does not push crowding particles apart. The symmetric form does (for P > 0) and
conserves momentum, but its ``P_a sum_b V_b grad W_ab`` is a force wherever the support is not a full,
even lattice. The symmetric share s_a follows the particle's nearest fluid or wet boundary neighbour,
d = r_ab / ((dx + sqrt(V_b)) / 2): 1 at d <= ``symmetric_below``, 0 at d >= ``difference_above``, linear
between; a particle next to a solid body takes s = 1, so that the fluid's pressure force on the body and the
body's on the fluid stay pairwise equal and opposite (the coupling's load, eq. [47]). s_a may rise at once
and falls by at most ``decay`` a step, so a particle that crowded keeps the repulsive form while the shift
orders its neighbourhood again. The corrected difference reads a boundary particle's ``p_hyd``
(:meth:`taichi_fsi.fluid.ppe.PressurePoisson.hydrostatic_walls`), the symmetric form its solved P.

A fluid particle closer than ``contact_distance`` to a boundary particle loses the velocity component
towards it (a kinematic no-penetration guard: one constraint per boundary neighbour, so that a corner,
where the nearest particle's direction is diagonal, does not let the other wall through); inside that
distance it also moves back out by 5 % of the overlap per step (Baumgarte-style), else the predictor's
dt u^n lets it creep into a dry corner by ~0.01 dx per step and finally slip between the wall
particles. It matters at the contact line, where the pressure, hence the wall's push, is ~0.
"""
import taichi as ti

from .particles import Kind
from ..structs import struct
Grad = struct(g=ti.types.vector(2, float), gc=ti.types.vector(2, float), rmin=float, dmin=float)
Guard = struct(s=float, v=ti.types.vector(2, float))


@ti.data_oriented
class Correction:
    """Writes u^{n+1} and r^{n+1}; owns the step's largest speed and acceleration (the time-step rule)."""

    def __init__(self, cfg, ps, surf, ppe, visc):
        fs = cfg.fluid_solver
        self.ps, self.surf, self.ppe, self.visc = ps, surf, ppe, visc
        gr = fs.gradient
        self.d_sym, self.d_cd, self.decay = float(gr.symmetric_below), float(gr.difference_above), float(gr.decay)
        self.contact = float(fs.contact_distance)
        self.stat = ti.field(float, 2)  # 0: largest |u^{n+1}|, 1: largest |u^{n+1} - u^n| / dt
        self.u_max = 0.0
        self.a_max = 0.0

    @ti.func
    def _pair_gradp_grid(self, i, j, acc: ti.template()):
        gw, r2 = self.ps.pair_at(i, j)
        if self.ps.near(i, j, r2):
            self._pair_gradp(i, j, gw, r2, acc)

    @ti.func
    def _pair_gradp(self, i, j, gw, r2, acc: ti.template()):
        # a recorded pair of the step (grad W, r^2)
        ps = self.ps
        acc.g += ps.volume(j) * (ps.p[i] + ps.p[j]) * gw  # eqs. [8, 10]
        if ps.kind[j] == Kind.FLUID or ps.wet[j] != 0:  # eqs. [7, 13]
            pj = ps.p[j]
            if ps.kind[j] != Kind.FLUID:
                pj = self.ppe.p_hyd[j]
            acc.gc += ps.volume(j) * (pj - ps.p[i]) * (self.surf.L[i] @ gw)
            acc.dmin = ti.min(acc.dmin, ti.sqrt(r2) / (0.5 * (ps.dx + ti.sqrt(ps.volume(j)))))
        if ps.kind[j] == Kind.SOLID:
            acc.dmin = 0.0
        if ps.kind[j] != Kind.FLUID and r2 < acc.rmin * acc.rmin:  # nearest boundary particle
            acc.rmin = ti.sqrt(r2)

    @ti.func
    def _pair_guard(self, i, j, acc: ti.template()):
        ps = self.ps
        if ps.kind[j] != Kind.FLUID:
            rab = ps.xs[i] - ps.xs[j]
            r = rab.norm()
            dc = self.contact * 0.5 * (ps.dx + ti.sqrt(ps.volume(j)))  # mean spacing of the pair
            if r < dc and r > 0.0:
                n = -rab / r  # towards the boundary particle
                un = (acc.v - ps.boundary_velocity(j)).dot(n)
                target = -0.05 * (dc - r) / acc.s
                if un > target:
                    acc.v -= (un - target) * n

    @ti.kernel
    def _correct_advect(self, dt: float):
        ps = self.ps
        self.stat[0] = 0.0
        self.stat[1] = 0.0
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID:
                acc = Grad(g=ti.Vector.zero(float, 2), gc=ti.Vector.zero(float, 2), rmin=self.contact * ps.dx,
                           dmin=10.0)
                ps.pairs.for_each_pair(i, ps.xs[i], ps.grid, self._pair_gradp, self._pair_gradp_grid, acc)
                sym = ti.min(ti.max((self.d_cd - acc.dmin) / (self.d_cd - self.d_sym), 0.0), 1.0)
                sym = ti.max(sym, ps.sym[i] - self.decay)
                ps.sym[i] = sym
                acc.g = sym * acc.g + (1.0 - sym) * acc.gc
                ps.gp[i] = acc.g
                vn = self.visc.us[i] - dt / ps.rho * acc.g  # eq. [18]
                if acc.rmin < self.contact * ps.dx:
                    gd = Guard(s=dt, v=vn)
                    ps.grid.for_each_neighbor(i, ps.xs[i], self._pair_guard, gd)
                    vn = gd.v
                ps.x[i] += 0.5 * dt * (ps.v[i] + vn)  # eq. [19]
                ti.atomic_max(self.stat[1], (vn - ps.v[i]).norm() / dt)
                ps.v[i] = vn
                ti.atomic_max(self.stat[0], vn.norm())

    def apply(self, dt: float):
        self._correct_advect(dt)

    @ti.kernel
    def _limits(self) -> ti.types.vector(2, float):
        return ti.Vector([self.stat[0], self.stat[1]])

    def read_limits(self):
        """Host copies of the step's largest speed and acceleration (after the step; one read)."""
        v = self._limits()
        self.u_max = float(v[0])
        self.a_max = float(v[1])


