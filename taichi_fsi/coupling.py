"""Fluid-structure coupling (METHOD.md section 5, eqs. [46-48]).

The solid particles also live in the fluid solver's particle set, as ``Kind.SOLID`` boundary
particles (their ``oid - solid_offset`` is the index in the SolidSolver). Per fluid step:

1. ``sync_in``: copy the solid's current positions ``X0 + U`` and velocities into the fluid set.
   The fluid step sees them as a moving wall: their velocity enters ``div u*`` and the viscous
   term, and they are unknowns of the pressure Poisson equation exactly like wall particles.
2. (fluid projection step, in FluidSolver.step)
3. ``load``: after the PPE, the pressure load on each solid particle s (eq. [47])
       a_(F->S),s = -(1/rho_s) sum_k V_k (p_s + p_k) grad W_sk,
   k over the fluid neighbours (``coupling.load_neighbours: fluid``, default) or, as METHOD.md
   writes it, over fluid U solid neighbours (``fluid_and_solid``). The solid-solid terms cancel in
   a body's net force but push the wet surface layer against the dry interior, whose particles
   carry no pressure (out of the solve); with them a plate in still water rings at the particle
   scale and goes unstable within 0.05 s (tests/test_coupling.py), so the default keeps the
   pressure on the wetted surface only. The load is written into ``solid.f_fluid`` and held over the solid sub-steps (multi-rate stepping, eq. [48]).
   The fluid particle i receives ``-(1/rho) V (p_i + p_s) grad W_is`` from each solid neighbour in
   its own symmetric pressure gradient, so the pair forces are equal and opposite
   (m_i = rho V, m_s = rho_s V): the momentum exchange balances to rounding (normal stress
   continuity, eq. [46]). Solid-solid pair terms cancel in the net force on a body.

   Added mass. This loosely coupled (staggered) scheme is unstable for a light body: the PPE
   answers the solid's velocity with a pressure impulse of the water's added mass m_a, so a body
   with m_a / m_s > 2 (the rubber gate: ~5) overshoots by that factor every fluid step. The load is
   therefore under-relaxed in time, ``f_fluid = omega a_new + (1 - omega) f_fluid`` (scene key
   ``coupling.relaxation``; a one-mode model is stable for omega < 4 / (2 + m_a/m_s)). The filter
   has unit gain at steady state, so the impulse given to the solid over a few steps equals the
   fluid's; it lags the load by ~ dt_F / omega (under a millisecond in the benchmarks).

   ``coupling.ppe_solid: mobile`` takes the added mass into the solve instead. Each wetted solid
   particle s moves, in the PPE, with the change of pressure over the step, as a free particle of its own
   mass: dv_s = -(dt/rho_s) sum_k V_k (p_k - p_k_old) grad W_sk, and the fluid rows' divergence sees that
   motion (FluidSolver._mobility: an extra symmetric positive semi-definite term of the matrix-free
   operator, one more neighbour pass over the solid particles per CG iteration). The solid's real response
   is still the sub-stepped one under the eq. [47] load; the solve only stops treating it as a wall of
   fixed velocity, so the load can go unrelaxed (relaxation 1) where the prescribed solid needs a small
   omega. The change, not the pressure itself: with p alone, a solid that its elastic forces hold still
   would be taken to recede under the water's pressure every step (a light plate's static thrust came out
   14 % low). Measured (docs/fluid.md, session 12): a 300 kg/m^3 plate, relaxation 1: prescribed blows up
   within 0.03 s, mobile carries the thrust (tests/test_coupling.py).

``exchange()`` returns the net force the fluid exerts on the solids and the net force the solids
exert on the fluid (pair sums from the same pressures), for the coupling test.
"""
import taichi as ti

from .sph_kernel import SUPPORT, grad_w


@ti.data_oriented
class Coupling:
    def __init__(self, fluid, solid, kind_fluid, kind_solid, idle_class, relaxation=1.0, load_neighbours="fluid"):
        self.omega = float(relaxation)
        self.with_solid = load_neighbours == "fluid_and_solid"
        self.f = fluid
        self.s = solid
        self.KF = int(kind_fluid)
        self.KS = int(kind_solid)
        self.IDLE = int(idle_class)
        self.offset = int(fluid.solid_offset)
        self.net = ti.Vector.field(2, float, 2)  # 0: fluid -> solid, 1: solid -> fluid

    @ti.kernel
    def sync_in(self):
        f, s = self.f, self.s
        for i in range(f.n):
            if f.kind[i] == self.KS:
                k = f.oid[i] - self.offset
                xk = s.X0[k] + s.u[k]
                f.x[i] = xk
                f.xs[i] = xk
                f.v[i] = s.v[k]
                f.vb[i] = s.v[k]

    @ti.func
    def _pair_load(self, i, j, acc: ti.template()):
        f = self.f
        rab = f.xs[i] - f.xs[j]
        near = j != i and rab.norm_sqr() < (SUPPORT * f.h) ** 2
        if near and (f.kind[j] == self.KF or (ti.static(self.with_solid) and f.kind[j] == self.KS)):
            acc += f.volume(j) * (f.p[i] + f.p[j]) * grad_w(rab, f.h)  # eq. [47]

    @ti.kernel
    def load(self):
        """Pressure acceleration on every solid particle, into solid.f_fluid (eq. [47])."""
        f, s = self.f, self.s
        for i in range(f.n):
            if f.kind[i] == self.KS:
                k = f.oid[i] - self.offset
                acc = ti.Vector.zero(float, 2)
                if f.cls[i] != self.IDLE:
                    f.grid.for_each_neighbor(i, f.xs[i], self._pair_load, acc)
                rho_s = s.rho0[s.block[k]]
                a = -acc / rho_s
                if s.clamped[k]:
                    a = ti.Vector.zero(float, 2)
                s.f_fluid[k] = self.omega * a + (1.0 - self.omega) * s.f_fluid[k]

    @ti.func
    def _pair_cross(self, i, j, acc: ti.template()):
        f = self.f
        rab = f.xs[i] - f.xs[j]
        if j != i and rab.norm_sqr() < (SUPPORT * f.h) ** 2:
            if (f.kind[i] == self.KS and f.kind[j] == self.KF) or (f.kind[i] == self.KF and f.kind[j] == self.KS):
                acc += f.volume(j) * (f.p[i] + f.p[j]) * grad_w(rab, f.h)

    @ti.kernel
    def _exchange(self):
        f = self.f
        self.net[0] = ti.Vector.zero(float, 2)
        self.net[1] = ti.Vector.zero(float, 2)
        for i in range(f.n):
            if f.kind[i] == self.KS or f.kind[i] == self.KF:
                acc = ti.Vector.zero(float, 2)
                f.grid.for_each_neighbor(i, f.xs[i], self._pair_cross, acc)
                force = -f.volume(i) * acc  # m_a * (-(1/rho_a) acc) with m_a = rho_a V_a
                if f.kind[i] == self.KS:
                    self.net[0] += force
                else:
                    self.net[1] += force

    def exchange(self):
        """(net force fluid -> solids, net force solids -> fluid) per unit depth [N/m], from the
        pressures of the last solve."""
        self._exchange()
        n = self.net.to_numpy()
        return n[0], n[1]
