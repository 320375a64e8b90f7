"""Particle shifting with free-surface treatment (METHOD.md section 3, eqs. [22-33]).

Called by the fluid step after advection (:meth:`taichi_fsi.fluid.FluidSolver.step`), on r^{n+1}. The
shift is evaluated where it acts, at r^{n+1}: its div r and correction matrix are those of the moved
particles, not the surface geometry's at r* (:mod:`.surface`).

Pass A (one neighbour loop, every fluid particle a, over fluid and boundary neighbours b):
    dr_a      = sum_b V r_ab W_ab                                   mean relative position, eq. [23]
    div r_a   = -sum_b V r_ab . grad W_ab                           eq. [21]
    M_a       = sum_b V grad W_ab (x) (r_b - r_a)                   correction moments, eq. [14]
    grad C_a  = sum_b V grad W_ab                                   (fickian, and the normal)
    count of neighbours inside the support
Pass B (second neighbour loop): classes, normals, the shift and the Taylor-corrected fields
    free surface   div r < chi                          n_a = -grad psi_a / |grad psi_a|, eqs. [27, 28],
                                                        grad psi_a = sum_b V L_a grad W_ab
    splashed       div r < chi and no neighbour         beta = 0: no shift
    near surface   div r >= chi and a free-surface      the normal of its nearest free-surface
                   neighbour closer than h              neighbour
    interior       everything else                      full shift
    Dr_a = eps dr_a (paper, eqs. [24, 25]) or -D grad C_a with D = fickian_D h^2 (Lind et al. 2012);
    |Dr_a| capped at max_shift h; surface and near-surface: dr'_a = (I - n (x) n) Dr_a, eqs. [26, 30-32]
    phi'_a = phi_a + dr'_a . grad phi_a for velocity and pressure, eqs. [22, 33], with the corrected
    difference gradient sum_b V (phi_b - phi_a) L_a grad W_ab
Pass C: move the particles and write the corrected fields.

Neighbour search: pass A walks the step's pairs, the neighbours the geometry pass found inside the
support at the predicted positions r* (the particle set's ``pairs``; a row that overflowed its list walks
the cell grid built on r*), and evaluates each at r^{n+1}, which differs from r* by dt |u^{n+1} - u^n| / 2
per particle: only a pair that enters the support in the step is missed. A particle moves at most
dt^2 a_max / 2 between the two: 0.071 h and 0.077 h in the most violent steps of the DFSPH case and of the
gate, so a missed pair sits at q > 1.85, where the cubic spline is under 9e-4 of W(0). This avoids a second
binning and a second walk of the 3x3 cells per step (on the DFSPH case the pass takes ~0.9 ms instead of
~1.7 ms); the choice is documented here as METHOD.md asks. Pass A overwrites each row with its pairs inside the support at r^{n+1}, with
grad W and r (a row's k-th write never passes its k-th read), and pass B walks that list.

Walls: the Shifter leaves the boundary particles that the fluid solver marks *dry* (above the water
line, air for the fluid's own div r and L) out of every sum, exactly as the fluid does, so both agree on
the free surface: a contact-line particle the pressure solve holds at P = 0 is free surface here too.
Counted as walls, they would make it near surface or interior and shift it along its normal, up the
wall (docs/METHOD.md 7.5). ``shifting.wall_guard`` (off by default) removes the part of a shift that would bring
a particle closer than ``wall_guard * dx`` to any boundary particle (a third neighbour loop, only when on
and only for particles within guard + cap of one, which pass B finds among the boundary particles inside
the support: the scene check keeps ``wall_guard dx + max_shift h`` inside 2h).

The Taylor correction's velocity gradient sees each boundary particle's free-slip velocity of the step
(``visc.us``, :mod:`.surface`: its own normal velocity, the water's Shepard mean along the wall), the
velocity the pressure solve's div u* sees. With its prescribed velocity a fixed floor would read as a
no-slip shear layer under water streaming along it, and every shift off the wall would add speed that
the free-slip momentum equation never takes back (docs/METHOD.md 7.5); a lifted gate's 6 m/s would be
a velocity of the water sliding past it.

Classes are stored in ``cls`` (the :class:`~taichi_fsi.fluid.particles.ShiftClass` values) for the renderer's
particle-class colouring and the detached-particle count. The free-surface test and the normal are the pressure
solve's (``Surface.free``: chi = ``fluid_solver.free_surface.threshold``; ``surface.outward_normal``), evaluated
on the moved particles.
"""
import taichi as ti

from .particles import Kind, PClass, ShiftClass
from .surface import outward_normal
from ..sph_kernel import SUPPORT, grad_w, inverse_or_identity, w
from ..structs import struct


PassA = struct(dr=ti.types.vector(2, float), div_r=float, M=ti.types.matrix(2, 2, float),
                        gc=ti.types.vector(2, float), nnb=ti.i32, cnt=ti.i32)
PassB = struct(near=float, n=ti.types.vector(2, float), gv=ti.types.matrix(2, 2, float),
                        gp=ti.types.vector(2, float), rb=float)


@ti.data_oriented
class Shifter:
    """Owns the shifting scratch fields; reads and writes the particle set's state fields."""

    def __init__(self, cfg, ps, surf):
        sc = cfg.shifting
        self.f = ps
        self.surf = surf
        fluid = ps
        self.scheme = sc.scheme
        self.h = fluid.h
        self.cap = float(sc.max_shift) * fluid.h
        self.eps = ti.field(float, ())  # the coefficients are fields: they change live (set_coefficients;
        self.D = ti.field(float, ())  # FluidSolver writes them)
        self.guard = float(sc.wall_guard) * fluid.dx
        self._allocated = False

    def set_coefficients(self, sc):
        """eps (paper) and D = fickian_D h^2 (fickian) of the ShiftingConfig `sc`, from the next step on."""
        self.eps[None] = float(sc.eps)
        self.D[None] = float(sc.fickian_D) * self.h ** 2

    def _allocate(self):
        """Scratch fields, sized like the particle set's."""
        if self._allocated:
            return
        self._allocated = True
        n = self.f.x.shape[0]
        self.dr = ti.Vector.field(2, float, n)  # Dr (then dr')
        self.div_r = ti.field(float, n)
        self.L = ti.Matrix.field(2, 2, float, n)
        self.gc = ti.Vector.field(2, float, n)
        self.nnb = ti.field(ti.i32, n)
        self.cls = ti.field(ti.i32, n)
        self.normal = ti.Vector.field(2, float, n)
        self.v_new = ti.Vector.field(2, float, n)
        self.p_new = ti.field(float, n)
        self.stat = ti.field(float, 2)  # 0: max |dr'|, 1: splashed count

    @ti.func
    def _seen(self, j):
        """Whether neighbour j takes part in the shift's sums (a dry boundary particle is air)."""
        return self.f.kind[j] == Kind.FLUID or self.f.wet[j] != 0

    # ---- pass A ---------------------------------------------------------------------------------
    @ti.func
    def _pair_a(self, i, j, acc: ti.template()):
        f = self.f
        rab = f.x[i] - f.x[j]
        r = rab.norm()
        if j != i and r < SUPPORT * f.h:
            gw = grad_w(rab, f.h)
            f.pairs.put_pair(i, acc.cnt, j, gw, r)  # pass B's pairs, at r^{n+1}
            acc.cnt += 1
            if self._seen(j):
                Vj = f.volume(j)
                acc.dr += Vj * w(r, f.h) * rab  # eq. [23]
                acc.div_r += -Vj * rab.dot(gw)
                acc.M += Vj * gw.outer_product(-rab)
                acc.gc += Vj * gw
                acc.nnb += 1

    @ti.func
    def _pass_a(self):
        f = self.f
        for i in range(f.n):
            if f.kind[i] == Kind.FLUID:
                acc = PassA(dr=ti.Vector.zero(float, 2), div_r=0.0, M=ti.Matrix.zero(float, 2, 2),
                            gc=ti.Vector.zero(float, 2), nnb=0, cnt=0)
                f.pairs.for_each(i, f.xs[i], f.grid, self._pair_a, acc)  # the step's pairs at r*, in place
                f.pairs.close(i, acc.cnt)
                self.div_r[i] = acc.div_r
                Lm = inverse_or_identity(acc.M, 0.1)
                self.L[i] = Lm
                self.gc[i] = acc.gc
                self.nnb[i] = acc.nnb
                if ti.static(self.scheme == "paper"):
                    self.dr[i] = self.eps[None] * acc.dr  # eqs. [24, 25]
                else:  # fickian, Lind et al. 2012: dr = -D grad C, grad C = sum V grad W
                    self.dr[i] = -self.D[None] * acc.gc
                c = ShiftClass.INTERIOR
                if self.surf.free(acc.div_r):  # the pressure solve's rule, at r^{n+1}
                    c = ShiftClass.FREE_SURFACE if acc.nnb > 0 else ShiftClass.SPLASHED
                self.cls[i] = c
                self.normal[i] = outward_normal(Lm, acc.gc)
            else:
                self.cls[i] = -1  # boundary particles are not shifted
                self.dr[i] = ti.Vector.zero(float, 2)

    # ---- pass B ---------------------------------------------------------------------------------
    @ti.func
    def _pair_b_grid(self, i, j, acc: ti.template()):
        f = self.f
        rab = f.x[i] - f.x[j]
        r = rab.norm()
        if j != i and r < SUPPORT * f.h:
            self._pair_b(i, j, grad_w(rab, f.h), r, acc)

    @ti.func
    def _pair_b(self, i, j, gw, r, acc: ti.template()):
        # a pair pass A recorded (grad W, r)
        f = self.f
        if self._seen(j):
            gc = self.L[i] @ gw
            vj = f.v[j]
            if f.kind[j] != Kind.FLUID:
                vj = self.surf.visc.us[j]  # its free-slip velocity of the solve, as the PPE sees it
            acc.gv += f.volume(j) * (vj - f.v[i]).outer_product(gc)
            acc.gp += f.volume(j) * (f.p[j] - f.p[i]) * gc
            if self.cls[j] == ShiftClass.FREE_SURFACE and r < f.h and r < acc.near:
                acc.near = r
                acc.n = self.normal[j]
        if ti.static(self.guard > 0.0):
            if f.kind[j] != Kind.FLUID and r < acc.rb:  # nearest boundary particle, dry ones too
                acc.rb = r

    @ti.func
    def _pair_guard(self, i, j, d: ti.template()):
        # a shift may close the gap to boundary particle j down to `guard`, no further
        f = self.f
        if f.kind[j] != Kind.FLUID:
            rab = f.x[j] - f.x[i]
            r = rab.norm()
            if r < self.guard + self.cap and r > 0.0:
                n = rab / r  # towards j
                allowed = ti.max(r - self.guard, 0.0)
                dn = d.dot(n)
                if dn > allowed:
                    d -= (dn - allowed) * n

    @ti.func
    def _pass_b(self):
        f = self.f
        self.stat[0] = 0.0
        self.stat[1] = 0.0
        for i in range(f.n):
            if f.kind[i] == Kind.FLUID:
                acc = PassB(near=1e30, n=ti.Vector.zero(float, 2), gv=ti.Matrix.zero(float, 2, 2),
                            gp=ti.Vector.zero(float, 2), rb=1e30)
                f.pairs.for_each_pair(i, f.xs[i], f.grid, self._pair_b, self._pair_b_grid, acc)
                c = self.cls[i]
                d = self.dr[i]
                dn = d.norm()
                if dn > self.cap:  # Lind et al.: |Dr| <= 0.2 h
                    d *= self.cap / dn
                nrm = self.normal[i]
                if c == ShiftClass.INTERIOR and acc.near < 1e29:
                    c = ShiftClass.NEAR_SURFACE
                    nrm = acc.n
                    self.normal[i] = nrm
                    self.cls[i] = c
                if c == ShiftClass.SPLASHED:
                    d = ti.Vector.zero(float, 2)  # beta = 0
                    self.stat[1] += 1.0
                elif c != ShiftClass.INTERIOR:
                    d = d - nrm * nrm.dot(d)  # tangential only, eqs. [26, 30-32]
                if ti.static(self.guard > 0.0):
                    if acc.rb < self.guard + self.cap:  # only particles a shift could bring that close
                        f.grid.for_each_neighbor(i, f.xs[i], self._pair_guard, d)
                self.dr[i] = d
                self.v_new[i] = f.v[i] + acc.gv @ d  # eq. [22]
                self.p_new[i] = f.p[i] + acc.gp.dot(d)  # eq. [33]
                ti.atomic_max(self.stat[0], d.norm())

    @ti.func
    def _pass_c(self):
        f = self.f
        ti.loop_config(serialize=f.light_serial)
        for i in range(f.n):
            if f.kind[i] == Kind.FLUID:
                f.pairs.forget(i)  # pass A's pairs were at r^{n+1} before the shift
                f.x[i] += self.dr[i]
                f.v[i] = self.v_new[i]
                if self.surf.cls[i] != PClass.SURFACE:  # Dirichlet particles keep P = 0
                    f.p[i] = self.p_new[i]

    @ti.kernel
    def _classify(self):
        self._pass_a()
        self._pass_b()

    @ti.kernel
    def _shift(self):
        self._pass_a()
        self._pass_b()
        self._pass_c()

    def apply(self, dt=None):
        """Shift the fluid particles in place (positions, velocity, pressure): passes A, B and C, one launch."""
        self._allocate()
        self._shift()

    def classify(self):
        """Passes A and B: classes, normals, the shift dr' and the corrected fields (nothing moves)."""
        self._allocate()
        self._classify()

    # ---- queries --------------------------------------------------------------------------------
    def max_shift(self) -> float:
        return float(self.stat[0])

    def splashed(self) -> int:
        return int(self.stat[1])

