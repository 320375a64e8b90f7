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

``form: difference_ds`` (docs/METHOD.md 7.2) takes the corrected difference alone, G^cd_a, except on a particle with a
solid neighbour, which takes G^sym_a (s_a = 1, no memory) for the coupling's pairs (``difference_ds_everywhere``:
G^cd there too, so the fluid's share of a fluid-solid pair is not the load's), and adds a dynamic-stabilisation
velocity after the gradient and before the advection (after Tsuruta, Khayyer & Gotoh 2013): for each fluid pair
closer than d_DS = ``ds_distance`` (dx_a + dx_b) / 2, with e = r_ab / r, w = (u_a - u_b) . e the pair's relative
normal velocity after the pressure correction and w_t = (d_DS - r) / (``ds_time`` t_u) a separating velocity that
closes the deficit in ds_time t_u (t_u = h / max(u_max, sqrt(2 g H)), the density source's time scale),

    du_a = sum_b  V_b / (V_a + V_b)  max(w_t - w, 0)  e,

and -V_a / (V_a + V_b) of the same for b: equal and opposite (mass-weighted), so momentum is conserved; zero for a
pair at d_DS or farther (an ordered lattice, still water) and for one already separating at w_t; a pair that
approaches loses its approach and separates at w_t, whatever dt is (the step changes how far it gets, not the
velocity). Boundary pairs are left to the no-penetration guard below.

A fluid particle closer than ``contact_distance`` to a boundary particle loses the velocity component
towards it (a kinematic no-penetration guard: one constraint per boundary neighbour, so that a corner,
where the nearest particle's direction is diagonal, does not let the other wall through; a solid body's
neighbours first, the walls' last, so that a particle caught between a landing body and a wall is held out
of the wall, which the body's contact stops too); inside that
distance it also moves back out by 5 % of the overlap per step (Baumgarte-style), else the predictor's
dt u^n lets it creep into a dry corner by ~0.01 dx per step and finally slip between the wall
particles. It matters at the contact line, where the pressure, hence the wall's push, is ~0.
"""
import taichi as ti

from .particles import Kind
from ..structs import struct
Grad = struct(g=ti.types.vector(2, float), gc=ti.types.vector(2, float), rmin=float, dmin=float)
Guard = struct(s=float, v=ti.types.vector(2, float), kind=ti.i32)
DS = struct(v=ti.types.vector(2, float), tau=float)


@ti.data_oriented
class Correction:
    """Writes u^{n+1} and r^{n+1}; owns the step's largest speed and acceleration (the time-step rule)."""

    def __init__(self, cfg, ps, surf, ppe, visc):
        fs = cfg.fluid_solver
        self.ps, self.surf, self.ppe, self.visc = ps, surf, ppe, visc
        gr = fs.gradient
        self.d_sym, self.d_cd, self.decay = float(gr.symmetric_below), float(gr.difference_above), float(gr.decay)
        self.contact = float(fs.contact_distance)
        self.with_solid = ps.n_solid > 0
        self.ds = gr.form.startswith("difference_ds")
        self.sym_at_solid = gr.form == "difference_ds"  # difference_ds_everywhere: G^cd next to a solid too
        self.d_ds = float(gr.ds_distance)
        self.t_u = 1.0  # the dynamic stabilisation's time ds_time t_u [s], set by the solver before each step
        if self.ds:
            self.un = ti.Vector.field(2, float, ps.x.shape[0])  # u* - dt / rho grad P (difference_ds)
            self.guard = ti.field(ti.i32, ps.x.shape[0])  # 1: a boundary particle inside contact_distance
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
        if ps.kind[j] == acc.kind:
            rab = ps.xs[i] - ps.xs[j]
            r = rab.norm()
            dc = self.contact * 0.5 * (ps.dx + ti.sqrt(ps.volume(j)))  # mean spacing of the pair
            if r < dc and r > 0.0:
                n = -rab / r  # towards the boundary particle
                un = (acc.v - ps.boundary_velocity(j)).dot(n)
                target = -0.05 * (dc - r) / acc.s
                if un > target:
                    acc.v -= (un - target) * n

    @ti.func
    def _guard_advect(self, i, vn, guarded, dt):
        """u^{n+1} = vn less what the guard takes (guarded: a boundary particle inside contact_distance),
        r^{n+1} (eq. [19]) and the step's largest speed and acceleration."""
        ps = self.ps
        if guarded:
            gd = Guard(s=dt, v=vn, kind=int(Kind.SOLID))
            if ti.static(self.with_solid):  # the bodies first, the walls last: a wall's constraint holds
                ps.grid.for_each_neighbor(i, ps.xs[i], self._pair_guard, gd)
            gd.kind = int(Kind.WALL)
            ps.grid.for_each_neighbor(i, ps.xs[i], self._pair_guard, gd)
            vn = gd.v
        ps.x[i] += 0.5 * dt * (ps.v[i] + vn)  # eq. [19]
        ti.atomic_max(self.stat[1], (vn - ps.v[i]).norm() / dt)
        ps.v[i] = vn
        ti.atomic_max(self.stat[0], vn.norm())

    @ti.func
    def _gradients(self, i):
        """Both forms' sums of fluid particle i (G^sym, G^cd) and its nearest boundary and fluid distances."""
        ps = self.ps
        acc = Grad(g=ti.Vector.zero(float, 2), gc=ti.Vector.zero(float, 2), rmin=self.contact * ps.dx, dmin=10.0)
        ps.pairs.for_each_pair(i, ps.xs[i], ps.grid, self._pair_gradp, self._pair_gradp_grid, acc)
        return acc

    @ti.func
    def _gradient(self, i, acc, sym):
        """grad P of particle i at symmetric share sym (kept in ps.sym and ps.gp)."""
        ps = self.ps
        ps.sym[i] = sym
        g = sym * acc.g + (1.0 - sym) * acc.gc
        ps.gp[i] = g
        return g

    @ti.kernel
    def _correct_advect(self, dt: float):
        ps = self.ps
        self.stat[0] = 0.0
        self.stat[1] = 0.0
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID:
                acc = self._gradients(i)
                sym = ti.min(ti.max((self.d_cd - acc.dmin) / (self.d_cd - self.d_sym), 0.0), 1.0)
                g = self._gradient(i, acc, ti.max(sym, ps.sym[i] - self.decay))
                vn = self.visc.us[i] - dt / ps.rho * g  # eq. [18]
                self._guard_advect(i, vn, acc.rmin < self.contact * ps.dx, dt)

    @ti.kernel
    def _correct_difference(self, dt: float):
        """difference_ds, first pass: un = u* - dt / rho grad P with grad P = G^cd (G^sym next to a solid)."""
        ps = self.ps
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID:
                acc = self._gradients(i)
                sym = 0.0
                if ti.static(self.sym_at_solid):
                    if acc.dmin <= 0.0:  # a solid neighbour: the load's symmetric pairs
                        sym = 1.0
                g = self._gradient(i, acc, sym)
                self.un[i] = self.visc.us[i] - dt / ps.rho * g  # eq. [18]
                self.guard[i] = 1 if acc.rmin < self.contact * ps.dx else 0

    @ti.func
    def _pair_ds_grid(self, i, j, acc: ti.template()):
        gw, r2 = self.ps.pair_at(i, j)
        if self.ps.near(i, j, r2):
            self._pair_ds(i, j, gw, r2, acc)

    @ti.func
    def _pair_ds(self, i, j, gw, r2, acc: ti.template()):
        # one fluid pair's dynamic-stabilisation velocity on i (module docstring)
        ps = self.ps
        if ps.kind[j] == Kind.FLUID:
            vi, vj = ps.volume(i), ps.volume(j)
            dds = self.d_ds * 0.5 * (ti.sqrt(vi) + ti.sqrt(vj))
            if r2 < dds * dds and r2 > 0.0:
                r = ti.sqrt(r2)
                e = (ps.xs[i] - ps.xs[j]) / r
                w = (self.un[i] - self.un[j]).dot(e)
                wt = (dds - r) / acc.tau
                if w < wt:
                    acc.v += vj / (vi + vj) * (wt - w) * e

    @ti.kernel
    def _ds_advect(self, dt: float, tau: float):
        """difference_ds, second pass: the dynamic stabilisation, the guard, u^{n+1} and r^{n+1}."""
        ps = self.ps
        self.stat[0] = 0.0
        self.stat[1] = 0.0
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID:
                vn = self.un[i]
                if ti.static(self.d_ds > 0.0):
                    acc = DS(v=ti.Vector.zero(float, 2), tau=tau)
                    ps.pairs.for_each_pair(i, ps.xs[i], ps.grid, self._pair_ds, self._pair_ds_grid, acc)
                    vn += acc.v
                self._guard_advect(i, vn, self.guard[i] != 0, dt)

    def apply(self, dt: float):
        if self.ds:
            self._correct_difference(dt)
            self._ds_advect(dt, self.t_u)
        else:
            self._correct_advect(dt)

    @ti.kernel
    def _limits(self) -> ti.types.vector(2, float):
        return ti.Vector([self.stat[0], self.stat[1]])

    def read_limits(self):
        """Host copies of the step's largest speed and acceleration (after the step; one read)."""
        v = self._limits()
        self.u_max = float(v[0])
        self.a_max = float(v[1])


