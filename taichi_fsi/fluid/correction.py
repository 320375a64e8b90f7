"""Correction and advection (METHOD.md 2, eqs. [7-10, 13, 18, 19]).

    u^{n+1}_a = u*_a - (dt / rho) grad P_a                                                 eq. [18]
    r^{n+1}_a = r^n_a + dt (u^n_a + u^{n+1}_a) / 2                                         eq. [19]

The pressure gradient (``fluid_solver.pressure_gradient``):

* ``symmetric`` (the default, eqs. [8, 10]): ``sum_b V_b (P_a + P_b) grad W_ab``; conserves momentum and
  always pushes particles apart for P > 0, so nothing enters a wall; on a free surface its
  ``P_a sum_b grad W_ab`` part of a truncated support is not zero;
* ``corrected_difference`` (eqs. [7, 13]): ``sum_b V_b (P_b - P_a) L_a grad W_ab`` over the support L was
  built on (fluid and wet boundary), exact for a linear P, also in a truncated support.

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
Grad = struct(g=ti.types.vector(2, float), rmin=float)
Guard = struct(s=float, v=ti.types.vector(2, float))


@ti.data_oriented
class Correction:
    """Writes u^{n+1} and r^{n+1}; owns the step's largest speed and acceleration (the time-step rule)."""

    def __init__(self, cfg, ps, surf, visc):
        fs = cfg.fluid_solver
        self.ps, self.surf, self.visc = ps, surf, visc
        self.corrected = fs.pressure_gradient == "corrected_difference"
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
        if ti.static(self.corrected):  # eqs. [7, 13]
            if ps.kind[j] == Kind.FLUID or ps.wet[j] != 0:
                acc.g += ps.volume(j) * (ps.p[j] - ps.p[i]) * (self.surf.L[i] @ gw)
        else:  # eqs. [8, 10]
            acc.g += ps.volume(j) * (ps.p[i] + ps.p[j]) * gw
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
                acc = Grad(g=ti.Vector.zero(float, 2), rmin=self.contact * ps.dx)
                ps.pairs.for_each_pair(i, ps.xs[i], ps.grid, self._pair_gradp, self._pair_gradp_grid, acc)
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


