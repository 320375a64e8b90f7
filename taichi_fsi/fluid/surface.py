"""The surface geometry at r* (METHOD.md 1-3, eqs. [13, 14, 21]): div r, the Oger correction matrix,
the particle classes and the boundary's wet / dry state, computed once per step in one neighbour pass.

    div r_a = -sum_b V_b r_ab . grad W_ab                                                  eq. [21]
    L_a     = (-sum_b V_b r_ab (x) grad W_ab)^-1  (identity where |det| <= 0.1)            eqs. [13, 14]
    sigma_a = sum_b V_b W_ab                      (self included; the density-invariance source)
    n_a     = -L_a g_a / |L_a g_a|, g_a = sum_b V_b grad W_ab   outward normal, eqs. [27, 28] (the free
                                                  surface's Dirichlet value, :mod:`.ppe`)

Fluid classes: ``div r < threshold`` (1.4) SURFACE (P = 0); ``threshold <= div r < threshold +
blend_width`` BLEND, with ``alpha = 0.5 (1 - cos(pi (div r - threshold) / blend_width))``; INTERIOR
above. The sums see fluid and *wet* boundary particles: a boundary particle whose fluid neighbours are
mostly free surface (kernel-weighted ``1 - alpha`` > 1/2) is dry, DRY in the solve (P = 0) and air in
these sums from the next step on, so a fluid particle at a wall's contact line is free surface. A
boundary particle whose fluid kernel sum reaches ``wet_fill`` times a submerged wall particle's is
wet whatever its neighbours' classes (water packed into a corner is no contact line). Boundary
particles without a fluid neighbour are IDLE: out of the solve.

A boundary particle shows the divergence the fluid's tangential velocity and its own normal one (free
slip). A particle of a moving wall that recedes from its water, the fluid's Shepard mean leaving its
face faster than sqrt(2 g h) (what a fall over the kernel's reach gives), shows the fluid's own velocity
instead: water cannot be pulled (a gate lifted at 6 m/s would suck the column up after its bottom edge),
while a wave maker's paddle, receding at a fraction of that, keeps its water.

The same pass accumulates the laminar viscous term of u* (:mod:`.viscosity`), and with the
Smagorinsky model the velocity gradient for nu_t.
"""
import math

import numpy as np
import taichi as ti

from .particles import Kind, PClass, lattice_distances
from ..sph_kernel import SUPPORT, grad_w, w, w_np
from ..structs import struct

Geo = struct(div_r=float, M=ti.types.matrix(2, 2, float), G=ti.types.matrix(2, 2, float),
                      lap_u=ti.types.vector(2, float), sigma=float,
                      gs=ti.types.vector(2, float), cnt=ti.i32)
Wet = struct(ws=float, wsurf=float, u=ti.types.vector(2, float))


@ti.data_oriented
class Surface:
    """Owns div r, L, sigma and the classes; reads the particle set, writes u* through the viscosity."""

    def __init__(self, cfg, ps, visc):
        self.ps = ps
        self.visc = visc
        fsc = cfg.fluid_solver.free_surface
        self.threshold = float(fsc.threshold)
        self.width = float(fsc.blend_width)
        fill = float(cfg.fluid_solver.wet_fill)
        self.wet_ws = fill * half_space_kernel_sum(ps.h, ps.dx) if fill > 0 else 1e300
        n = ps.x.shape[0]
        self.div_r = ti.field(float, n)
        self.L = ti.Matrix.field(2, 2, float, n)
        self.cls = ti.field(ti.i32, n)
        self.normal = ti.Vector.field(2, float, n)  # outward free-surface normal, eqs. [27, 28]
        self.sigma = ti.field(float, n)  # kernel sum sum_b V W_ab (fluid + wet boundary)
        self.cell_fluid = ti.field(ti.i32, ps.grid.nx * ps.grid.ny)  # 1: a fluid particle in the cell (geometry)

    @ti.func
    def free(self, div_r):
        """The free-surface test, eq. [21]: div r under ``free_surface.threshold`` (the pressure solve's SURFACE
        class at r*, the shift's free surface at r^{n+1}: one rule, evaluated where each acts)."""
        return div_r < self.threshold

    @ti.func
    def alpha(self, div_r):
        """Free-surface blend coefficient of eq. [21]: 0 below the threshold, 1 above the band."""
        s = ti.min(ti.max((div_r - self.threshold) / ti.max(self.width, 1e-12), 0.0), 1.0)
        return 0.5 * (1.0 - ti.cos(math.pi * s))

    # ---- the geometry pass ----------------------------------------------------------------------
    @ti.func
    def _pair_geo(self, i, j, acc: ti.template()):
        ps, visc = self.ps, self.visc
        rab = ps.xs[i] - ps.xs[j]
        r2 = rab.norm_sqr()
        if ps.near(i, j, r2):
            gw = grad_w(rab, ps.h)
            ps.pairs.put_pair(i, acc.cnt, j, gw, r2)  # the step's pairs (particles.py)
            acc.cnt += 1
            Vj = ps.volume(j)
            if ps.kind[j] == Kind.FLUID or ps.wet[j] != 0:  # dry boundary particles count as air
                acc.div_r += -Vj * rab.dot(gw)  # eq. [21]
                acc.M += -Vj * rab.outer_product(gw)  # eq. [14]
                acc.sigma += Vj * w(ti.sqrt(r2), ps.h)
                acc.gs += Vj * gw
            vj = ps.v[j]
            if ps.kind[j] != Kind.FLUID:
                vj = ps.boundary_velocity(j)
            acc.G += Vj * (vj - ps.v[i]).outer_product(gw)  # velocity gradient (the Smagorinsky model)
            if ti.static(not visc.turbulent):
                acc.lap_u += visc.morris(Vj, visc.nu_k[None], rab, gw, r2, ps.v[i] - vj)

    @ti.func
    def _fluid_around(self, xi):
        """A fluid particle in one of the 3x3 cells around xi (cell_fluid): else none within the support."""
        g = self.ps.grid
        c = g.cell_coord(xi)
        found = 0
        for ox, oy in ti.static(ti.ndrange((-1, 2), (-1, 2))):
            cx, cy = c[0] + ox, c[1] + oy
            if 0 <= cx < g.nx and 0 <= cy < g.ny:
                found |= self.cell_fluid[cx * g.ny + cy]
        return found

    @ti.kernel
    def geometry(self, dt: float):
        """div r, L, sigma, the normal and the fluid classes at r*; laminar: u* too (turbulent: nu_t).

        A boundary particle without a fluid particle in its 3x3 cells (a wall's far rows, most of a dry
        tank) is not walked: it has no fluid neighbour, so it is IDLE (classify_boundary), its list is
        empty, and no pass reads its div r, L, sigma or normal."""
        ps, visc = self.ps, self.visc
        g = ps.grid
        visc.nu_t_top[None] = 0.0
        ti.loop_config(serialize=g.light_serial_cells)
        for c in range(g.nx * g.ny):
            f = 0
            for k in range(g.cell_start[c], g.cell_start[c + 1]):
                if ps.kind[k] == Kind.FLUID:
                    f = 1
            self.cell_fluid[c] = f
        for i in range(ps.n):
            acc = Geo(div_r=0.0, M=ti.Matrix.zero(float, 2, 2), G=ti.Matrix.zero(float, 2, 2),
                      lap_u=ti.Vector.zero(float, 2), sigma=ps.volume(i) * w(0.0, ps.h),
                      gs=ti.Vector.zero(float, 2), cnt=0)
            if ps.kind[i] == Kind.FLUID or self._fluid_around(ps.xs[i]) != 0:
                ps.grid.for_each_neighbor(i, ps.xs[i], self._pair_geo, acc)
            ps.pairs.close(i, acc.cnt)
            self.div_r[i] = acc.div_r
            self.sigma[i] = acc.sigma
            Lm = ti.Matrix.identity(float, 2)
            det = acc.M.determinant()
            if ti.abs(det) > 0.1:  # near-singular (sparse / splashed): identity
                Lm = acc.M.inverse()
            self.L[i] = Lm
            self.normal[i] = outward_normal(Lm, acc.gs)
            if ps.kind[i] == Kind.FLUID:
                c = PClass.INTERIOR
                if self.free(acc.div_r):
                    c = PClass.SURFACE
                elif acc.div_r < self.threshold + self.width:
                    c = PClass.BLEND
                self.cls[i] = c
                if ti.static(visc.turbulent):
                    visc.nu_t[i] = visc.eddy(acc.G @ Lm.transpose())
                else:
                    visc.predict(i, acc.lap_u, dt)
            else:
                visc.nu_t[i] = 0.0
                visc.us[i] = ps.boundary_velocity(i)

    # ---- the boundary's classes -----------------------------------------------------------------
    @ti.func
    def _pair_wet(self, i, j, gw, r2, acc: ti.template()):
        # over fluid neighbours f: sum W, sum (1 - alpha_f) W, sum W u*_f (a recorded pair)
        ps = self.ps
        r = ti.sqrt(r2)
        if ps.kind[j] == Kind.FLUID and r < SUPPORT * ps.h:
            wk = w(r, ps.h)
            a = 0.0
            if self.cls[j] != PClass.SURFACE:
                a = self.alpha(self.div_r[j])
            acc.ws += wk
            acc.wsurf += (1.0 - a) * wk
            acc.u += wk * self.visc.us[j]

    @ti.func
    def _pair_wet_grid(self, i, j, acc: ti.template()):
        gw, r2 = self.ps.pair_at(i, j)
        if self.ps.near(i, j, r2):
            self._pair_wet(i, j, gw, r2, acc)

    @ti.func
    def _u_follow(self):
        """sqrt(2 |g| h), the speed of a fall over the kernel's reach, from the live gravity (ps.g): a moving
        wall receding from the water faster lets it go (classify_boundary), since water cannot be pulled,
        and what pushes it after the wall, gravity through its pressure, closes no wider gap within the
        support."""
        return ti.sqrt(2.0 * self.ps.g[None].norm() * self.ps.h)

    @ti.kernel
    def follow_speed(self) -> float:
        """The receding-wall speed classify_boundary reads now (sqrt(2 |g| h) of the live gravity)."""
        return self._u_follow()

    @ti.kernel
    def classify_boundary(self):
        """Boundary classes (IDLE without a fluid neighbour, else BOUNDARY, or DRY when dry, see the module
        docstring) and the boundary's u* for the divergence: free slip, the boundary constrains only the
        normal velocity, its tangential velocity is the fluid's Shepard mean (a no-slip jump would read
        as divergence under a surge tip and blow it into spray)."""
        ps = self.ps
        u_follow = self._u_follow()
        for i in range(ps.n):
            if ps.kind[i] != Kind.FLUID:
                acc = Wet(ws=0.0, wsurf=0.0, u=ti.Vector.zero(float, 2))
                ps.pairs.for_each_pair(i, ps.xs[i], ps.grid, self._pair_wet, self._pair_wet_grid, acc)
                wet = 1 if acc.wsurf <= 0.5 * acc.ws or acc.ws >= self.wet_ws else 0
                c = PClass.IDLE
                if acc.ws > 0.0:
                    c = PClass.BOUNDARY
                    if wet == 0:
                        c = PClass.DRY
                self.cls[i] = c
                ps.wet[i] = wet
                ub = ps.boundary_velocity(i)
                if acc.ws > 0.0:
                    du = acc.u / acc.ws - ub
                    n = ps.nb[i]
                    if ps.moving_wall(i) and du.dot(n) > u_follow:
                        ub += du  # a wall receding from its water faster than it can follow: no pull
                    else:
                        ub += du - du.dot(n) * n
                self.visc.us[i] = ub

    @ti.func
    def _pair_wall_normal(self, i, j, acc: ti.template()):
        ps = self.ps
        rab = ps.xs[i] - ps.xs[j]
        if ps.kind[j] != Kind.FLUID and ps.near(i, j, rab.norm_sqr()):
            acc += ps.volume(j) * grad_w(rab, ps.h)  # points into the wall

    @ti.kernel
    def wall_normals(self):
        """Outward unit normal of each boundary particle, -grad of the boundary kernel sum (at set-up)."""
        ps = self.ps
        for i in range(ps.n):
            if ps.kind[i] != Kind.FLUID:
                acc = ti.Vector.zero(float, 2)
                ps.grid.for_each_neighbor(i, ps.xs[i], self._pair_wall_normal, acc)
                g = -acc
                nrm = g.norm()
                ps.nb[i] = g / nrm if nrm > 1e-12 / ps.h else ti.Vector.zero(float, 2)


@ti.func
def outward_normal(L, gs):
    """The free surface's outward unit normal, eqs. [27, 28]: n = -L g / |L g|, g = sum_b V_b grad W_ab (zero where
    g vanishes)."""
    gpsi = L @ gs
    nrm = gpsi.norm()
    return -gpsi / nrm if nrm > 0 else ti.Vector.zero(float, 2)


def half_space_kernel_sum(h, dx):
    """sum_b W_ab over fluid lattice points for a first-row wall particle under a submerged lattice:
    fluid rows at dx, 2 dx, ... above it (the wall row sits dx / 2 under the fluid's face)."""
    return float(np.sum(w_np(lattice_distances(h, dx, 1), h)))
