"""ISPH fluid: projection step with a matrix-free PCG pressure solve (METHOD.md sections 1, 2).

One particle set holds the fluid and the wall particles (later the solid particles, as a moving
boundary), told apart by :class:`Kind`. One :class:`~taichi_fsi.neighbors.CellGrid` bins all of
them; at each rebuild every state field is permuted into cell order (``oid`` keeps the original
index, so snapshots come back in the layout's order).

The step (``FluidSolver.step``), with r^n, u^n the state at the start:

1. predict ``r* = r^n + dt u^n`` (fluid; walls stay), bin ``r*`` and permute          eq. [15]
2. geometry at r*: ``div r``, Oger correction ``L_a`` (eqs. [13, 14]), particle classes, and
   the intermediate velocity ``u* = u^n + dt (nu_eff lap u^n + g)`` (Morris, eq. [11]); with
   Smagorinsky (eq. [3]) ``nu_t`` needs a velocity gradient first, so viscosity is a second pass
3. PPE ``-lap P = -(rho/dt) div u*`` (eqs. [12, 17, 20]) with ``div u*`` from the corrected
   gradient; solved by preconditioned CG, matrix-free (the operator is a neighbour loop over the
   rows' neighbours as the right-hand side's pass recorded them, ``neighbors.PairList``; the pair
   weights are recomputed from the positions at every product), warm-started from the last pressure.
   Preconditioner (``fluid_solver.pcg.preconditioner``): ``jacobi`` by default, METHOD.md's
   baseline; ``two_level`` adds an exact coarse solve on the grid's cells (``taichi_fsi.coarse``),
   6-9 times fewer iterations, which every shipped scene uses (docs/fluid.md, session 13)
4. free-surface blend (eq. [21]), see below
5. correct ``u^{n+1} = u* - dt/rho grad P`` with the symmetric gradient (eqs. [8, 10, 18])
6. advect ``r^{n+1} = r^n + dt (u^n + u^{n+1}) / 2`` (eq. [19])
7. shifting hook (``cfg.shifting.scheme != "none"``: ``taichi_fsi.shifting``), METHOD.md 3

Choices where METHOD.md leaves room (documented here, as it asks):

* **Operator.** For unknown particles a, ``(A P)_a = sum_b w_ab (P_a - P_b) + s_a P_a`` with
  ``w_ab = -2 V (r_ab . grad W_ab) / (r_ab^2 + eta^2) >= 0``, the negative of eq. [12] times rho.
  With one constant particle volume V = dx^2, ``w_ab = w_ba``: a weighted graph Laplacian, and the
  extra diagonal ``s_a >= 0`` keeps it symmetric positive definite once Dirichlet rows are removed.
  Solid particles finer than the fluid (``resolution.solid_dx``) carry their own volume ``V_b``: every
  neighbour sum weights b by ``V_b``, and the PPE pair weight is ``V_a V_b / V`` (row a scaled by
  ``V_a / V``, its right-hand side too), which keeps ``w_ab = w_ba``.
* **Free surface and blend** (``free_surface.blend``). ``div r < threshold`` (1.4): class SURFACE,
  P = 0, the unknown is removed (its neighbours keep the edge on their diagonal). ``threshold <= div r
  < threshold + blend_width``: class BLEND, with ``alpha = 0.5 (1 - cos(pi (div r - threshold) /
  blend_width))``. ``row``: Skillen et al.'s row blend, ``alpha (A P - b)_a + (1 - alpha) A_aa P_a = 0``,
  divided by alpha: row a gets the extra diagonal ``(1 - alpha) / alpha`` times its own, its
  right-hand side stays. Only the diagonal changes, so A stays SPD, and P_a goes to 0 continuously as
  alpha does: a particle crossing the threshold no longer switches its neighbours' solution (the
  ghost extension below and the density-invariance term fade with the same alpha). ``scale``:
  solve the band like interior particles, then multiply their pressure by alpha (SPD too, but the
  solve itself jumps at the threshold: 14 % under a particle crossing it, and in the still tank a
  surface particle flipping between the classes every step was the remaining pressure noise,
  docs/shifting.md). METHOD.md's "multiplies the PPE row by alpha" is the row form.
* **Ghost extension at the surface** (``free_surface.ghost_extension``, on by default): an unknown
  next to a SURFACE particle misses part of its kernel support; that part is taken as ghost
  neighbours holding the linear extension through P = 0, ``P_ghost = -P_a``, i.e. ``s_a = 2 (w_full -
  sum_b w_ab)`` (w_full: the lattice value); with the row blend it is weighted by ``1 - alpha`` of
  the most surface-like neighbour (1 next to a SURFACE particle). Without it the truncated Laplacian puts ~1.5 rho g dx
  under the surface row instead of rho g dx and the surface rows are pushed apart.
* **Walls.** Wall particles are unknowns of the same PPE (Shao & Lo / Koshizuka style). Their u*
  is their prescribed velocity, so the velocity jump at the wall enters ``div u*``; that jump is the
  discrete Neumann condition and gives the hydrostatic pressure. Wall particles with no fluid
  neighbour are IDLE: out of the solve (no edges, not Dirichlet), P = 0. A wall particle whose fluid
  neighbours are mostly free surface (kernel-weighted ``1 - alpha`` > 1/2) is *dry*: it stays in the
  solve (it still stops fluid from entering the wall) but, from the next step on, it counts as air
  in div r and in the correction matrix, so a fluid particle at the contact line is free surface.
  A boundary particle whose fluid kernel sum reaches ``wet_fill`` (default 2.5) times a submerged one's
  is wet whatever its neighbours' classes: a corner can trap itself dry, its fluid surface because its
  walls are dry and the reverse, and pack in at P = 0 (the baffle's upstream foot, docs/fluid.md
  session 10). The switch is abrupt, so the threshold is set where only such packing reaches it (1.5
  threw a gate start open; 0 turns it off).
  Wall rows get ``s_a = boundary_regularization * sum_b w_ab``: a pocket of fluid against a wall
  with no surface particle would otherwise make A singular (seen after the dam-break impact).
  ``wall_pressure: adami`` re-extrapolates the wall pressure for the gradient (Adami et al. 2012);
  it makes the still tank's floor row exact but lets the dam-break toe through the floor, so it is
  off by default. ``adami_strict`` uses the extrapolation alone (``adami`` keeps the solved value
  where it is higher): with the corrected difference gradient, exact for the linear hydrostatic P,
  it is the consistent pair that holds the still tank (the scene's choice). Solid particles will join as moving boundary particles exactly like walls, with
  their own velocity (``_boundary_velocity`` is the one place).
* **Pressure gradient** (``pressure_gradient``): ``symmetric`` (default, eqs. [8, 10]) conserves
  momentum and always pushes particles apart, so nothing enters a wall; on a free surface its
  ``P_a sum_b grad W_ab`` term of a truncated support is wrong (a still surface row falls at ~g/2
  and the row under it rises). ``hybrid`` uses the corrected difference form (eqs. [7, 13], exact for
  linear P; dry walls left out, as in L) on SURFACE particles and their neighbours, symmetric
  elsewhere: it balances a still surface (hydrostatic scene), but in the dam break the corrected
  gradient of the sparse splash particles blew up at t = 0.1 s, so it is not the default.
  A fluid particle closer than ``contact_distance`` to a boundary particle loses the velocity
  component towards it (kinematic no-penetration guard; it matters at the contact line, where the
  pressure, hence the wall's push, is ~0).
* **Optional density invariance** (``density_invariance``, gamma, default 0): Asai et al. (2012)
  add ``gamma rho (sigma - sigma0) / (sigma0 dt^2)`` to the source of interior rows.

Known limit without particle shifting: at Courant numbers ~0.2 the contact line of a still tank
(surface meeting a side wall) develops a growing sloshing within ~0.3 s; at 0.05 it stays bounded.

Probes: ``pressure_at`` interpolates fluid and in-solve boundary pressure, Shepard-normalised by
``max(sum V W, 0.5)`` so that a point outside the water reads ~0 instead of a far particle's value.
"""
import math
from enum import IntEnum

import numpy as np
import taichi as ti

from .config import PRESSURE_PROBE_METHODS
from .neighbors import CellGrid, PairList, DomainError
from .sph_kernel import SUPPORT, dw_dr_np, grad_w, r_dw_dr, w, w_np
from .timestep import fluid_dt, free_fall_speed


class Kind(IntEnum):
    """What a particle of the fluid solver's set is."""
    FLUID = 0
    WALL = 1
    SOLID = 2  # coupling (later): solid particles as a moving boundary


class PClass(IntEnum):
    """Role of a particle in the pressure solve (snapshot ``cls``)."""
    INTERIOR = 0  # fluid, full unknown
    BLEND = 1  # fluid, unknown, solved pressure scaled by alpha (eq. [21])
    SURFACE = 2  # fluid, Dirichlet P = 0
    BOUNDARY = 3  # wall / solid in the solve
    IDLE = 4  # wall / solid with no fluid neighbour: out of the solve, P = 0
    DRY = 5  # wall / solid whose fluid neighbours are mostly free surface: Dirichlet P = 0 (dry_boundary)


Geo = ti.types.struct(div_r=float, M=ti.types.matrix(2, 2, float), G=ti.types.matrix(2, 2, float),
                      lap_u=ti.types.vector(2, float), sigma=float)
Div = ti.types.struct(div=float, diag=float, bdir=float, n_surf=ti.i32, near=float, cnt=ti.i32)
Sum = ti.types.struct(s=float, v=ti.types.vector(2, float))
CG_BLOCK = 1  # CG iterations per kernel launch (unrolled: 4 cost 35 s of compile time, 1 costs ~9 s)
# Dot products of the PCG are summed in a fixed order: each particle's term into a field, chunks of
# RED_CHUNK particles summed in parallel, the chunk sums serially. A parallel `red[k] += term` adds
# in the order the threads happen to run, so two runs of the same scene differed in the last bits
# and, in a chaotic flow (the elastic gate), by millimetres after 0.1 s.
RED_CHUNK = 64
Wet = ti.types.struct(ws=float, wsurf=float, u=ti.types.vector(2, float))
Grad = ti.types.struct(form=float, g=ti.types.vector(2, float), rmin=float)
Ext = ti.types.struct(pw=float, rw=ti.types.vector(2, float), ws=float)


@ti.data_oriented
class FluidSolver:
    def __init__(self, cfg, fluid_layout, wall_layout, solid=None):
        self.cfg = cfg
        fs = cfg.fluid_solver
        self.h = float(cfg.h)
        self.dx = float(cfg.dx)
        self.V = self.dx * self.dx
        self.Vs = float(cfg.solid_dx) ** 2  # volume of a solid particle (resolution.solid_dx), see volume()
        self.eta2 = (0.1 * self.h) ** 2
        blocks = list(cfg.fluids.values())
        rhos = {b.density for b in blocks}
        if len(rhos) != 1:
            raise ValueError(f"fluid blocks with different densities {sorted(rhos)}: one rho per scene")
        self.rho = float(blocks[0].density)
        self.nu = max(b.dynamic_viscosity / b.density for b in blocks)
        self.g = ti.Vector([float(cfg.gravity[0]), float(cfg.gravity[1])])
        self.gnorm = float(np.hypot(*cfg.gravity))
        self.fs_threshold = float(fs.free_surface.threshold)
        self.fs_width = float(fs.free_surface.blend_width)
        self.correct = bool(fs.kernel_correction)
        self.jacobi = fs.pcg.preconditioner in ("jacobi", "two_level")
        self.two_level = fs.pcg.preconditioner == "two_level"
        self.turbulent = fs.turbulence.model == "smagorinsky"
        self.smag = (fs.turbulence.z * self.h) ** 2
        self.pcg_tol = float(fs.pcg.tol)
        self.pcg_max = int(fs.pcg.max_iter)
        self.warm = bool(fs.pcg.warm_start)
        self.wall_extrapolate = fs.wall_pressure in ("adami", "adami_strict")
        self.wall_strict = fs.wall_pressure == "adami_strict"
        self.reg = float(fs.boundary_regularization)
        self.contact = float(fs.contact_distance)
        self.dry_dirichlet = fs.dry_boundary == "dirichlet"
        self.clip_negative = fs.negative_pressure == "clip"
        self.ghost = fs.free_surface.ghost_extension
        self.row_blend = fs.free_surface.blend == "row"
        self.w_full, self.sigma0 = _full_support_weight(self.h, self.dx, self.eta2)
        fill = float(fs.wet_fill)
        self.wet_ws = fill * _half_space_kernel_sum(self.h, self.dx) if fill > 0 else 1e300  # see _classify_boundary
        self.gamma = float(fs.density_invariance)

        self.grad_form = fs.pressure_gradient
        self.kappa = float(fs.gradient_kappa)
        self.solid = solid  # coupling hook: unused until solid particles join as Kind.SOLID
        # coupling.ppe_solid: mobile, the solid particles move by the pressure being solved (_mobility)
        self.mobile = solid is not None and cfg.coupling.ppe_solid == "mobile"
        self.shift = None
        if cfg.shifting.scheme != "none":
            try:
                from . import shifting
            except ImportError as e:
                raise NotImplementedError(
                    f"shifting.scheme = {cfg.shifting.scheme!r}: taichi_fsi.shifting is not written yet; "
                    f"set shifting: {{scheme: none}}") from e
            self.shift = shifting.make(cfg, self)

        self.n_fluid = int(fluid_layout.n)
        self.n_wall = int(wall_layout.n)
        self.n_solid = int(solid.n) if solid is not None else 0
        self.solid_offset = self.n_fluid + self.n_wall  # oid of solid particle k: solid_offset + k
        self.n = self.n_fluid + self.n_wall + self.n_solid
        self.block_names = list(fluid_layout.names)
        self.u_floor = free_fall_speed(cfg)
        self.u_max = 0.0
        self.a_max = 0.0  # largest |u^{n+1} - u^n| / dt of the last step (force condition of max_dt)
        self.nu_t_max = 0.0
        n = max(self.n, 1)
        # integrated state (permuted into cell order at every rebuild)
        self.x = ti.Vector.field(2, float, n)  # r^n
        self.xs = ti.Vector.field(2, float, n)  # r*, where the step's operators are evaluated
        self.v = ti.Vector.field(2, float, n)
        self.p = ti.field(float, n)
        self.kind = ti.field(ti.i32, n)
        self.oid = ti.field(ti.i32, n)
        self.blk = ti.field(ti.i32, n)
        self.vb = ti.Vector.field(2, float, n)  # prescribed boundary velocity
        self.wet = ti.field(ti.i32, n)  # boundary particle below the free surface (last step's verdict)
        self.nb = ti.Vector.field(2, float, n)  # boundary outward normal (zero for fluid)
        self._state = [self.x, self.xs, self.v, self.p, self.kind, self.oid, self.blk, self.vb, self.wet, self.nb]
        # per-step scratch (recomputed every step, never permuted)
        self.us = ti.Vector.field(2, float, n)
        self.div_r = ti.field(float, n)
        self.L = ti.Matrix.field(2, 2, float, n)
        self.cls = ti.field(ti.i32, n)
        self.nu_t = ti.field(float, n)
        self.b = ti.field(float, n)
        self.diag = ti.field(float, n)
        self.near_fs = ti.field(ti.i32, n)  # free-surface particle or a neighbour of one
        self.sigma = ti.field(float, n)  # kernel sum sum_b V W_ab (fluid + wet boundary)
        self.dshift = ti.field(float, n)  # diagonal terms beyond the neighbour sum (see _divergence)
        self.r = ti.field(float, n)
        self.z = ti.field(float, n)
        self.q = ti.field(float, n)
        self.d = ti.field(float, n)  # CG direction
        self.dn = ti.field(float, n)  # next direction (written by the apply loop, copied to d by the update loop)
        self.red = ti.field(float, 6)  # reductions, see _cg_block
        # coupling.ppe_solid: mobile: sum_k V_k dn_k grad W_sk at each solid particle (zero elsewhere)
        self.gs = ti.Vector.field(2, float, n) if self.mobile else None
        self.n_chunks = (n + RED_CHUNK - 1) // RED_CHUNK
        self.term = ti.Vector.field(2, float, n)  # per-particle terms of the dot products (summed in order)
        self.part = ti.Vector.field(2, float, self.n_chunks)  # their chunk sums
        self.stat = ti.field(float, 4)  # 0 u_max, 1 nu_t max, 2 count of non-finite, 3 a_max
        self.bad = ti.field(ti.i32, ())
        self.e_max = ti.field(float, ())  # largest specific mechanical energy (max_specific_energy)
        # wall particles behind the first row (all eight lattice neighbours are wall particles), by
        # wall index (layout id - n_fluid): a fluid particle in one of their cells is through the wall
        self.wall_inner = ti.field(ti.i32, max(self.n_wall, 1))
        lo, hi = cfg.domain.min, cfg.domain.max
        self.grid = CellGrid(lo, hi, SUPPORT * self.h, n)
        # the PPE rows' neighbours, recorded by _divergence_rows and walked by every CG product; sized
        # for twice the lattice count inside the support at the finest spacing (a row with more uses the grid)
        dmin = min(self.dx, float(cfg.solid_dx)) if solid is not None else self.dx
        self.pairs = PairList(n, int(math.ceil(2.0 * math.pi * (SUPPORT * self.h / dmin) ** 2)) + 8)
        self.coarse = None
        if self.two_level:
            from .coarse import CellCoarse
            self.coarse = CellCoarse(self)
        self._probe_cache = {}
        self.coupling = None
        if solid is not None:  # METHOD.md 5: solid particles as a moving boundary
            from .coupling import Coupling
            self.coupling = Coupling(self, solid, Kind.FLUID, Kind.SOLID, PClass.IDLE, cfg.coupling.relaxation,
                                     cfg.coupling.load_neighbours)
        self._init_state(fluid_layout, wall_layout)
        self.last_stats = {"pcg_iters": 0, "pcg_converged": True, "pcg_residual": 0.0}

    # ---- set-up ---------------------------------------------------------------------------------
    def _init_state(self, fl, wl):
        cfg = self.cfg
        xs_, blk_ = np.zeros((0, 2)), np.zeros(0, np.int32)
        if self.n_solid:
            xs_ = self.solid.X0.to_numpy()[:self.n_solid]
            blk_ = self.solid.block.to_numpy()[:self.n_solid]
        x = np.concatenate([fl.x, wl.x, xs_]).reshape(-1, 2)
        if wl.n:
            self.wall_inner.from_numpy(_pad(_inner_lattice_points(wl.x, self.dx), self.wall_inner.shape[0]))
        kind = np.concatenate([np.full(fl.n, int(Kind.FLUID)), np.full(wl.n, int(Kind.WALL)),
                               np.full(self.n_solid, int(Kind.SOLID))]).astype(np.int32)
        blk = np.concatenate([fl.block, wl.block, blk_]).astype(np.int32)
        vb = np.zeros((self.n, 2))
        if wl.n:
            vb[fl.n:fl.n + wl.n] = wl.extra["velocity"]
        if self.n_solid:
            vb[self.solid_offset:] = self.solid.v.to_numpy()[:self.n_solid]
        p = np.zeros(self.n)
        tops = [b.shape.box.max[1] for b in cfg.fluids.values()]
        for i, b in enumerate(cfg.fluids.values()):
            if b.initial_pressure == "hydrostatic":
                m = np.flatnonzero(fl.block == i)
                p[m] = self.rho * self.gnorm * (b.shape.box.max[1] - fl.x[m, 1])
        if self.n > fl.n and any(b.initial_pressure == "hydrostatic" for b in cfg.fluids.values()):
            p[fl.n:] = self.rho * self.gnorm * np.clip(max(tops) - x[fl.n:, 1], 0.0, None)
        self.x.from_numpy(_pad(x, self.x.shape[0]))
        self.xs.from_numpy(_pad(x, self.x.shape[0]))
        self.v.from_numpy(_pad(vb.copy(), self.x.shape[0]))
        self.p.from_numpy(_pad(p, self.x.shape[0]))
        self.kind.from_numpy(_pad(kind, self.x.shape[0]))
        self.oid.from_numpy(_pad(np.arange(self.n, dtype=np.int32), self.x.shape[0]))
        self.blk.from_numpy(_pad(blk, self.x.shape[0]))
        self.vb.from_numpy(_pad(vb, self.x.shape[0]))
        self.wet.from_numpy(_pad((kind != int(Kind.FLUID)).astype(np.int32), self.x.shape[0]))
        if self.n:
            self._rebuild()
            self._wall_normals()
            for _ in range(2):  # classes and div r for the first snapshot (twice: dry walls settle)
                self._geometry(0.0)
                self._classify_boundary()

    def describe(self) -> dict:
        """Derived quantities of the scene (printed at build by the CLI)."""
        return {"h": self.h, "dx": self.dx, "n_fluid": self.n_fluid, "n_wall": self.n_wall,
                "u_floor": self.u_floor, "dt_initial": self.max_dt(), "rho": self.rho, "nu": self.nu}

    # ---- neighbour tasks (pair terms) -----------------------------------------------------------
    @ti.func
    def _boundary_velocity(self, j):
        """Velocity a boundary particle j shows the fluid (walls: prescribed; solid: later its own)."""
        return self.vb[j]

    @ti.func
    def _pair_geo(self, i, j, acc: ti.template()):
        rab = self.xs[i] - self.xs[j]
        r2 = rab.norm_sqr()
        if j != i and r2 < (SUPPORT * self.h) ** 2:
            gw = grad_w(rab, self.h)
            Vj = self.volume(j)
            if self.kind[j] == Kind.FLUID or self.wet[j] != 0:  # dry boundary particles count as air
                acc.div_r += -Vj * rab.dot(gw)  # div r, eq. [21]
                acc.M += -Vj * rab.outer_product(gw)  # eq. [14]
                acc.sigma += Vj * w(ti.sqrt(r2), self.h)
            vj = self.v[j]
            if self.kind[j] != Kind.FLUID:
                vj = self._boundary_velocity(j)
            acc.G += Vj * (vj - self.v[i]).outer_product(gw)
            if ti.static(not self.turbulent):  # Morris viscosity, eq. [11]
                acc.lap_u += Vj * 2.0 * self.nu * rab.dot(gw) / (r2 + self.eta2) * (self.v[i] - vj)

    @ti.func
    def _alpha(self, div_r):
        """Free-surface blend coefficient of eq. [21]: 0 below the threshold, 1 above the band."""
        s = ti.min(ti.max((div_r - self.fs_threshold) / ti.max(self.fs_width, 1e-12), 0.0), 1.0)
        return 0.5 * (1.0 - ti.cos(math.pi * s))

    @ti.func
    def _pair_wet(self, i, j, acc: ti.template()):
        # over fluid neighbours f: sum W, sum (1 - alpha_f) W, sum W u*_f
        rab = self.xs[i] - self.xs[j]
        r = rab.norm()
        if self.kind[j] == Kind.FLUID and r < SUPPORT * self.h:
            wk = w(r, self.h)
            a = 0.0
            if self.cls[j] != PClass.SURFACE:
                a = self._alpha(self.div_r[j])
            acc.ws += wk
            acc.wsurf += (1.0 - a) * wk
            acc.u += wk * self.us[j]

    @ti.func
    def _pair_wall_normal(self, i, j, acc: ti.template()):
        rab = self.xs[i] - self.xs[j]
        if j != i and self.kind[j] != Kind.FLUID and rab.norm_sqr() < (SUPPORT * self.h) ** 2:
            acc.v += self.volume(j) * grad_w(rab, self.h)  # points into the wall

    @ti.func
    def _pair_visc(self, i, j, acc: ti.template()):
        rab = self.xs[i] - self.xs[j]
        r2 = rab.norm_sqr()
        if j != i and r2 < (SUPPORT * self.h) ** 2:
            gw = grad_w(rab, self.h)
            vj = self.v[j]
            nu_t = self.nu_t[j]
            if self.kind[j] != Kind.FLUID:
                vj = self._boundary_velocity(j)
                nu_t = self.nu_t[i]
            nu_eff = self.nu + 0.5 * (self.nu_t[i] + nu_t)
            acc.v += self.volume(j) * 2.0 * nu_eff * rab.dot(gw) / (r2 + self.eta2) * (self.v[i] - vj)

    @ti.func
    def _pair_div(self, i, j, acc: ti.template()):
        rab = self.xs[i] - self.xs[j]
        r2 = rab.norm_sqr()
        if j != i and r2 < (SUPPORT * self.h) ** 2:
            gw = grad_w(rab, self.h)
            gc = self.L[i] @ gw if ti.static(self.correct) else gw
            if self.kind[i] == Kind.FLUID or self.kind[j] == Kind.FLUID:
                # eq. [17], corrected; a boundary row sees only its fluid neighbours: the relative
                # motion of two boundary particles (an elastic body's own strain rate) is not the
                # fluid's divergence and must not drive the fluid pressure
                acc.div += self.volume(j) * (self.us[j] - self.us[i]).dot(gc)
            cj = self.cls[j]
            if cj != PClass.IDLE:
                self.pairs.put(i, acc.cnt, j)  # the pairs of row i that _pair_apply acts on
                acc.cnt += 1
                wab = self._wab(i, j, r2)
                acc.diag += wab
                if self._dirichlet(cj):
                    acc.bdir += wab * self.p[j]  # Dirichlet value (0 in a run; tests set others)
                    if cj == PClass.SURFACE:
                        acc.n_surf += 1
                        acc.near = 1.0
                if ti.static(self.row_blend):
                    if cj == PClass.BLEND:  # how close to Dirichlet the nearest-to-surface neighbour is
                        acc.near = ti.max(acc.near, 1.0 - self._alpha(self.div_r[j]))

    @ti.func
    def _pair_apply(self, i, j, acc: ti.template()):
        # acc.s += w_ab (dn_a - dn_b), dn = z + beta d (the CG direction update, fused); acc.v = (dn_a, beta)
        rab = self.xs[i] - self.xs[j]
        r2 = rab.norm_sqr()
        cj = self.cls[j]
        if j != i and r2 < (SUPPORT * self.h) ** 2 and cj != PClass.IDLE:
            dj = 0.0
            if not self._dirichlet(cj):
                dj = self.z[j] + acc.v[1] * self.d[j]
            acc.s += self._wab(i, j, r2) * (acc.v[0] - dj)
            if ti.static(self.mobile):
                if self.kind[i] == Kind.FLUID and self.kind[j] == Kind.SOLID:
                    gw = grad_w(rab, self.h)
                    acc.s -= self.rho / self._solid_rho(j) * self.volume(j) * gw.dot(self.gs[j])

    @ti.func
    def _wab(self, i, j, r2):
        """PPE pair weight w_ab = -2 V_ab r dW/dr / (r^2 + eta^2) >= 0 (the Laplacian of eq. [12]; V_ab: _vij)."""
        return -2.0 * self._vij(i, j) * r_dw_dr(ti.sqrt(r2), self.h) / (r2 + self.eta2)

    @ti.func
    def _solid_rho(self, j):
        """Density of the solid particle j (fluid-set index)."""
        k = self.oid[j] - self.solid_offset
        return self.solid.rho0[self.solid.block[k]]

    @ti.func
    def _pair_mob(self, i, j, acc: ti.template()):
        # acc.v += V_j dn_j grad W_ij over fluid unknowns j, dn = z + beta d (acc.s carries beta)
        rab = self.xs[i] - self.xs[j]
        if self.kind[j] == Kind.FLUID and self._unknown(j) and rab.norm_sqr() < (SUPPORT * self.h) ** 2:
            acc.v += self.volume(j) * (self.z[j] + acc.s * self.d[j]) * grad_w(rab, self.h)

    @ti.func
    def _mobility(self, beta, act):
        """coupling.ppe_solid: mobile. The pressure being solved also moves each wetted solid particle s as a
        free particle of its own mass, dv_s = -(dt/rho_s) sum_k V_k (p_k - p_k_old) grad W_sk (its fluid
        neighbours' half of the eq. [47] load, the change over the step: _mobility_rhs), and the fluid rows
        see that motion in their divergence: row i gains
        B_i = -(rho/rho_s) sum_s V_s grad W_is . (sum_k V_k p_k grad W_sk). With equal fluid volumes B is
        symmetric and x.Bx = (rho/rho_s) sum_s (V_s/V) |sum_k V x_k grad W_sk|^2 >= 0, so A + B stays SPD.
        This pass stores sum_k V_k dn_k grad W_sk (dn = z + beta d, the direction the apply loop builds)
        at each solid particle (act = 0: an inactive CG iteration, skipped): a top-level loop, called before
        the apply loop."""
        for i in range(self.n):
            if act == 1 and self.kind[i] == Kind.SOLID:
                acc = Sum(s=beta, v=ti.Vector.zero(float, 2))
                if self._unknown(i):  # its listed neighbours hold every fluid unknown near it
                    self.pairs.for_each(i, self.xs[i], self.grid, self._pair_mob, acc)
                elif self.cls[i] != PClass.IDLE:  # dry (Dirichlet): no list of its own
                    self.grid.for_each_neighbor(i, self.xs[i], self._pair_mob, acc)
                self.gs[i] = acc.v

    @ti.func
    def _pair_wallp(self, i, j, acc: ti.template()):
        rab = self.xs[i] - self.xs[j]
        r = rab.norm()
        if self.kind[j] == Kind.FLUID and r < SUPPORT * self.h:
            wk = w(r, self.h)
            acc.pw += wk * self.p[j]
            acc.rw += wk * rab
            acc.ws += wk

    @ti.func
    def _pair_gradp(self, i, j, acc: ti.template()):
        rab = self.xs[i] - self.xs[j]
        r2 = rab.norm_sqr()
        if j != i and r2 < (SUPPORT * self.h) ** 2:
            gw = grad_w(rab, self.h)
            if acc.form > 1.5:  # plain difference form, eq. [7] (Lind et al. 2012); dry / idle boundary as air
                if self.kind[j] == Kind.FLUID or self.cls[j] == PClass.BOUNDARY:
                    acc.g += self.volume(j) * (self.p[j] - self.p[i]) * gw
            elif acc.form > 0.5:  # corrected difference form, eqs. [7, 13]: exact for linear P, blind to truncation
                if self.kind[j] == Kind.FLUID or self.wet[j] != 0:  # the support L was built on
                    acc.g += self.volume(j) * (self.p[j] - self.p[i]) * (self.L[i] @ gw)
            elif ti.static(self.grad_form == "weighted"):  # self term weighted by kappa (2: symmetric)
                acc.g += self.volume(j) * (self.p[j] + (self.kappa - 1.0) * self.p[i]) * gw
            else:  # symmetric form, eqs. [8, 10]: momentum-conserving, always repulsive for P > 0
                acc.g += self.volume(j) * (self.p[i] + self.p[j]) * gw
            if self.kind[j] != Kind.FLUID and r2 < acc.rmin * acc.rmin:  # nearest boundary particle
                acc.rmin = ti.sqrt(r2)

    @ti.func
    def _pair_guard(self, i, j, acc: ti.template()):
        if self.kind[j] != Kind.FLUID:
            rab = self.xs[i] - self.xs[j]
            r = rab.norm()
            dc = self.contact * 0.5 * (self.dx + ti.sqrt(self.volume(j)))  # mean spacing of the pair
            if r < dc and r > 0.0:
                n = -rab / r  # towards the boundary particle
                un = (acc.v - self._boundary_velocity(j)).dot(n)
                # not only no approach: a particle already inside dc moves back out by 5 % of the
                # overlap per step (Baumgarte-style), else the predictor's dt u^n lets it creep into
                # a dry corner by ~0.01 dx per step and finally slip between the wall particles
                target = -0.05 * (dc - r) / acc.s
                if un > target:
                    acc.v -= (un - target) * n

    # ---- kernels --------------------------------------------------------------------------------
    @ti.kernel
    def _predict(self, dt: float):
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID:
                self.xs[i] = self.x[i] + dt * self.v[i]  # eq. [15]
            else:
                self.xs[i] = self.x[i]

    @ti.kernel
    def _geometry(self, dt: float):
        """div r, correction matrix, classes, velocity gradient (nu_t) and, laminar, u*."""
        self.stat[1] = 0.0
        for i in range(self.n):
            acc = Geo(div_r=0.0, M=ti.Matrix.zero(float, 2, 2), G=ti.Matrix.zero(float, 2, 2),
                      lap_u=ti.Vector.zero(float, 2), sigma=self.volume(i) * w(0.0, self.h))
            self.grid.for_each_neighbor(i, self.xs[i], self._pair_geo, acc)
            self.div_r[i] = acc.div_r
            self.sigma[i] = acc.sigma
            Lm = ti.Matrix.identity(float, 2)
            if ti.static(self.correct):
                det = acc.M.determinant()
                if ti.abs(det) > 0.1:  # near-singular (sparse / splashed): identity
                    Lm = acc.M.inverse()
            self.L[i] = Lm
            if self.kind[i] == Kind.FLUID:
                c = PClass.INTERIOR
                if acc.div_r < self.fs_threshold:
                    c = PClass.SURFACE
                elif acc.div_r < self.fs_threshold + self.fs_width:
                    c = PClass.BLEND
                self.cls[i] = c
                if ti.static(self.turbulent):  # Smagorinsky, eq. [3]
                    G = acc.G @ Lm.transpose()
                    S = 0.5 * (G + G.transpose())
                    nt = self.smag * ti.sqrt(2.0 * (S * S).sum())
                    self.nu_t[i] = nt
                    ti.atomic_max(self.stat[1], nt)
                else:
                    self.us[i] = self.v[i] + dt * (acc.lap_u + self.g)  # eq. [16]
            else:
                self.nu_t[i] = 0.0
                self.us[i] = self._boundary_velocity(i)

    @ti.kernel
    def _classify_boundary(self):
        """Boundary classes: IDLE without a fluid neighbour, else BOUNDARY (an unknown of the solve).
        A boundary particle is *dry* when the kernel-weighted surface fraction (1 - alpha) of its
        fluid neighbours exceeds one half (at or above the water line): from the next step on it
        counts as air in the fluid's div r, in the correction matrix and in the corrected gradient,
        so a fluid particle at a wall's contact line is free surface. Unless its fluid kernel sum
        reaches ``wet_fill`` times a submerged wall particle's: fluid packed that densely is no contact
        line (a corner whose walls were dry because its fluid was surface, and the reverse, packed in;
        ``wet_fill`` = 0 turns this off). (Making dry particles
        Dirichlet P = 0 instead was tried: the still tank's contact line became unstable sooner.)
        Also sets the boundary's u* for the divergence (free slip, see below)."""
        for i in range(self.n):
            if self.kind[i] != Kind.FLUID:
                acc = Wet(ws=0.0, wsurf=0.0, u=ti.Vector.zero(float, 2))
                self.grid.for_each_neighbor(i, self.xs[i], self._pair_wet, acc)
                wet = 1 if acc.wsurf <= 0.5 * acc.ws or acc.ws >= self.wet_ws else 0
                c = PClass.IDLE
                if acc.ws > 0.0:
                    c = PClass.BOUNDARY
                    if ti.static(self.dry_dirichlet):
                        if wet == 0:
                            c = PClass.DRY
                self.cls[i] = c
                self.wet[i] = wet
                ub = self._boundary_velocity(i)
                if acc.ws > 0.0:
                    # free slip for the PPE: the boundary constrains only the normal velocity, its
                    # tangential velocity in div u* is the fluid's (Shepard mean); a no-slip jump
                    # would read as divergence under a surge tip and blow it into spray
                    du = acc.u / acc.ws - ub
                    n = self.nb[i]
                    ub += du - du.dot(n) * n
                self.us[i] = ub

    @ti.kernel
    def _wall_normals(self):
        """Outward unit normal of each boundary particle, -grad of the boundary kernel sum (fixed walls:
        once, at set-up; a moving solid boundary would recompute it)."""
        for i in range(self.n):
            if self.kind[i] != Kind.FLUID:
                acc = Sum(s=0.0, v=ti.Vector.zero(float, 2))
                self.grid.for_each_neighbor(i, self.xs[i], self._pair_wall_normal, acc)
                g = -acc.v
                nrm = g.norm()
                self.nb[i] = g / nrm if nrm > 1e-12 / self.h else ti.Vector.zero(float, 2)

    @ti.kernel
    def _viscosity(self, dt: float):
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID:
                acc = Sum(s=0.0, v=ti.Vector.zero(float, 2))
                self.grid.for_each_neighbor(i, self.xs[i], self._pair_visc, acc)
                self.us[i] = self.v[i] + dt * (acc.v + self.g)

    def _divergence(self, dt: float):
        """Right-hand side, Jacobi diagonal, and |b|^2 into red[3] (ordered sum)."""
        self._divergence_rows(dt)
        self._reduce_into(3, -1)

    @ti.func
    def _mobility_rhs(self):
        """coupling.ppe_solid: mobile. b += B p_old: the solid motion the solve sees is that of the pressure's
        change over the step, -(dt/rho_s) G (p - p_old) (p_old: last step's pressure, the warm start). At
        rest p = p_old: the static load is the prescribed scheme's (with B p alone the solve would take a
        solid that its elastic forces hold still to recede under the water's pressure every step: a light
        plate's static load came out 14 % low)."""
        for i in range(self.n):
            self.z[i] = self.p[i] if self._unknown(i) else 0.0
        self._mobility(0.0, 1)
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID and self._unknown(i):
                acc = Sum(s=0.0, v=ti.Vector.zero(float, 2))
                self.grid.for_each_neighbor(i, self.xs[i], self._pair_mob_rhs, acc)
                self.b[i] += acc.s

    @ti.func
    def _pair_mob_rhs(self, i, j, acc: ti.template()):
        rab = self.xs[i] - self.xs[j]
        if self.kind[j] == Kind.SOLID and self.cls[j] != PClass.IDLE and rab.norm_sqr() < (SUPPORT * self.h) ** 2:
            acc.s -= self.rho / self._solid_rho(j) * self.volume(j) * grad_w(rab, self.h).dot(self.gs[j])

    @ti.kernel
    def _divergence_rows(self, dt: float):
        """Right-hand side b = -(rho/dt) div u* (+ Dirichlet values) and the Jacobi diagonal."""
        for i in range(self.n):
            c = self.cls[i]
            self.near_fs[i] = 1 if c == PClass.SURFACE else 0
            if not self._unknown(i):
                self.b[i] = 0.0
                self.diag[i] = 1.0
            else:
                acc = Div(div=0.0, diag=0.0, bdir=0.0, n_surf=0, near=0.0, cnt=0)
                self.grid.for_each_neighbor(i, self.xs[i], self._pair_div, acc)
                self.pairs.close(i, acc.cnt)
                bi = -self.rho / dt * acc.div * (self.volume(i) / self.V) + acc.bdir  # row scaled by V_i / V
                extra = 0.0
                if c == PClass.BOUNDARY:
                    extra = self.reg * acc.diag  # weak pin: no Dirichlet-free (singular) component
                ai = self._alpha(self.div_r[i])  # 1 for interior particles
                if ti.static(self.gamma > 0.0):
                    if ti.static(self.row_blend):  # fades out towards the surface, as the blend does
                        if c != PClass.BOUNDARY:
                            wd = ai * (1.0 - acc.near)
                            bi += wd * self.gamma * self.rho * (self.sigma[i] - self.sigma0) / (self.sigma0 * dt * dt)
                    elif c == PClass.INTERIOR and acc.n_surf == 0:
                        # relaxed density invariance (Asai et al. 2012): compressed -> more pressure
                        bi += self.gamma * self.rho * (self.sigma[i] - self.sigma0) / (self.sigma0 * dt * dt)
                if ti.static(self.ghost):
                    if ti.static(self.row_blend):
                        if c != PClass.BOUNDARY and acc.near > 0.0:
                            # ghosts weighted by how Dirichlet the nearest surface neighbour is
                            extra = 2.0 * acc.near * ti.max(self.w_full - acc.diag, 0.0)
                    elif c != PClass.BOUNDARY and acc.n_surf > 0:
                        # missing support next to the free surface: ghost neighbours carrying the
                        # linear extension through P = 0 at the surface particles, P_ghost = -P_a
                        extra = 2.0 * ti.max(self.w_full - acc.diag, 0.0)
                if ti.static(self.row_blend):
                    if c == PClass.BLEND:
                        # Skillen et al.'s row blend alpha (Poisson row) + (1 - alpha) (P = 0 row), divided
                        # by alpha: an extra diagonal (1 - alpha) / alpha times the row's own (SPD); P -> 0
                        # continuously as the particle nears the surface class
                        a = ti.max(ai, 1e-6)
                        extra += (1.0 - a) / a * (acc.diag + extra)
                self.b[i] = bi
                self.dshift[i] = extra
                if acc.n_surf > 0:
                    self.near_fs[i] = 1
                self.diag[i] = ti.max(acc.diag + extra, 1e-30)
        if ti.static(self.mobile):
            self._mobility_rhs()  # top-level loops of their own, after every row's b
        for i in range(self.n):
            self.term[i] = ti.Vector([self.b[i] ** 2, 0.0])  # b = 0 off the unknowns; red[3]: _reduce_into

    @ti.func
    def volume(self, j):
        """Volume of particle j: V = dx^2, a solid particle's solid_dx^2 (the one place it is decided)."""
        v = self.V
        if ti.static(self.n_solid > 0):  # fluid-only scenes: a constant, no lookup
            if self.kind[j] == Kind.SOLID:
                v = self.Vs
        return v

    @ti.func
    def _vij(self, i, j):
        """Volume weight of the PPE pair (i, j): V_i V_j / V. Row i is the Laplacian row with neighbour
        volumes V_j, scaled by V_i / V (its right-hand side too), so the operator stays symmetric when
        solid particles are finer than the fluid's (resolution.solid_dx); V_i = V_j = V otherwise."""
        return self.volume(i) * self.volume(j) / self.V

    @ti.func
    def _dirichlet(self, c):
        """Class c holds P = 0 (a value its neighbours' rows see): free surface, dry boundary."""
        return c == PClass.SURFACE or c == PClass.DRY

    @ti.func
    def _unknown(self, i):
        c = self.cls[i]
        return not self._dirichlet(c) and c != PClass.IDLE

    @ti.func
    def _apply_row(self, i, beta):
        """Row i of the matrix-free product: dn_i = z_i + beta d_i, q_i = (A dn)_i; returns dn_i q_i."""
        di = self.z[i] + beta * self.d[i]
        self.dn[i] = di
        acc = Sum(s=0.0, v=ti.Vector([di, beta]))
        self.pairs.for_each(i, self.xs[i], self.grid, self._pair_apply, acc)
        acc.s += self.dshift[i] * di
        self.q[i] = acc.s
        return di * acc.s

    def _apply(self, beta: float):
        """q = A (z + beta d) on the unknowns and red[0] = dn . q (ordered sum)."""
        self._apply_rows(beta)
        self._reduce_into(0, -1)

    @ti.kernel
    def _apply_rows(self, beta: float):
        """dn = z + beta d on unknowns; q = A dn; red[0] = dn . q (matrix-free, eq. [12])."""
        if ti.static(self.mobile):
            self._mobility(beta, 1)
        for i in range(self.n):
            if self._unknown(i):
                self.term[i] = ti.Vector([self._apply_row(i, beta), 0.0])
            else:
                self.dn[i] = 0.0
                self.q[i] = 0.0
                self.term[i] = ti.Vector([0.0, 0.0])

    @ti.func
    def _sum_terms(self):
        """Chunk sums of the per-particle terms, each chunk by one thread in an order fixed at compile time (a top-level loop: parallel)."""
        for c in range(self.n_chunks):
            s = ti.Vector([0.0, 0.0])
            for i in range(c * RED_CHUNK, ti.min((c + 1) * RED_CHUNK, self.n)):
                s += self.term[i]
            self.part[c] = s

    @ti.func
    def _total(self):
        """The chunk sums added in chunk order (call inside a one-iteration loop: serial)."""
        t = ti.Vector([0.0, 0.0])
        for c in range(self.n_chunks):
            t += self.part[c]
        return t

    @ti.kernel
    def _reduce_into(self, k0: ti.i32, k1: ti.i32):
        """red[k0], red[k1] = the ordered sums of term[:, 0], term[:, 1] (k < 0: not stored). A kernel of
        its own for the once-per-solve sums, so that each caller does not compile its own copy."""
        self._sum_terms()
        for _ in range(1):
            t = self._total()
            if k0 >= 0:
                self.red[k0] = t[0]
            if k1 >= 0:
                self.red[k1] = t[1]

    def _residual0(self):
        """r = b - q, z = M^-1 r; red[1] = r.z, red[2] = r.r (ordered sums)."""
        self._residual0_rows()
        self._reduce_into(2, 1)  # the terms are (r.r, r.z), as _cg_block's update loop writes them

    @ti.kernel
    def _residual0_rows(self):
        """r = b - q (q = A p0), z = M^-1 r; red[1] = r.z, red[2] = r.r."""
        for i in range(self.n):
            if self._unknown(i):
                self.r[i] = self.b[i] - self.q[i]
        if ti.static(self.two_level):
            self.coarse.correct(1)
        for i in range(self.n):
            if self._unknown(i):
                ri = self.r[i]
                zi = self._precondition(i, ri)
                self.z[i] = zi
                self.term[i] = ti.Vector([ri * ri, ri * zi])  # as _cg_block's update loop writes them
            else:
                self.r[i] = 0.0
                self.z[i] = 0.0
                self.term[i] = ti.Vector([0.0, 0.0])  # stays 0 for the whole solve (the unknowns are fixed)

    @ti.func
    def _precondition(self, i, ri):
        """z_i = (M^-1 r)_i: Jacobi r_i / A_ii, plus the coarse correction (two_level, after coarse.correct)."""
        zi = ri
        if ti.static(self.jacobi):
            zi = ri / self.diag[i]
        if ti.static(self.two_level):
            zi += self.coarse.value(i)
        return zi

    @ti.kernel
    def _cg_block(self, first: ti.i32, tol2: float, max_iter: ti.i32):
        """CG_BLOCK preconditioned-CG iterations in one launch (alpha, beta and the stopping test on
        the device; red: 0 d.q, 1 r.z, 2 r.r, 3 |b|^2, 4 previous r.z, 5 iterations)."""
        for k in ti.static(range(CG_BLOCK)):
            act = 0
            if self.red[2] > tol2 * self.red[3] and self.red[5] < max_iter:
                act = 1
            beta = 0.0
            if ti.static(k == 0):
                if first == 0 and self.red[4] != 0.0:
                    beta = self.red[1] / self.red[4]
            else:
                if self.red[4] != 0.0:
                    beta = self.red[1] / self.red[4]
            if ti.static(self.mobile):
                self._mobility(beta, act)
            for i in range(self.n):  # q = A (z + beta d)
                if act == 1 and self._unknown(i):
                    self.term[i][0] = self._apply_row(i, beta)
            self._sum_terms()
            for _ in range(1):
                self.red[0] = self._total()[0]  # d.q (inactive: unused)
            alpha = 0.0
            if act == 1:
                if self.red[0] > 0.0:
                    alpha = self.red[1] / self.red[0]
                self.red[4] = self.red[1]
                self.red[5] += 1.0
            for i in range(self.n):  # p += alpha d, r -= alpha q, z = M^-1 r
                if act == 1 and self._unknown(i):
                    dn = self.dn[i]
                    self.d[i] = dn
                    self.p[i] += alpha * dn
                    ri = self.r[i] - alpha * self.q[i]
                    self.r[i] = ri
                    if ti.static(not self.two_level):
                        zi = self._precondition(i, ri)
                        self.z[i] = zi
                        self.term[i][1] = ri * zi
                    self.term[i][0] = ri * ri
            if ti.static(self.two_level):  # the coarse part needs every r first
                self.coarse.correct(act)
                for i in range(self.n):
                    if act == 1 and self._unknown(i):
                        ri = self.r[i]
                        zi = self._precondition(i, ri)
                        self.z[i] = zi
                        self.term[i][1] = ri * zi
            self._sum_terms()  # (inactive: the terms are unchanged, so are r.z and r.r)
            for _ in range(1):
                t = self._total()
                self.red[1] = t[1]
                self.red[2] = t[0]

    @ti.kernel
    def _finish_pressure(self):
        for i in range(self.n):
            c = self.cls[i]
            if c == PClass.BLEND and not ti.static(self.row_blend):  # eq. [21], on the solved pressure (keeps A SPD)
                self.p[i] *= self._alpha(self.div_r[i])
            elif not self._unknown(i):
                self.p[i] = 0.0
            if ti.static(self.clip_negative):
                self.p[i] = ti.max(self.p[i], 0.0)  # fluid_solver.negative_pressure: clip

    @ti.kernel
    def _boundary_pressure(self):
        """Boundary pressure seen by the fluid's gradient: Adami et al. (2012) extrapolation
        P_w = (sum_f P_f W_wf + rho (g - a_w) . sum_f (r_w - r_f) W_wf) / sum_f W_wf (a_w = 0 for walls)."""
        for i in range(self.n):
            if self.cls[i] == PClass.BOUNDARY:
                acc = Ext(pw=0.0, rw=ti.Vector.zero(float, 2), ws=0.0)
                self.grid.for_each_neighbor(i, self.xs[i], self._pair_wallp, acc)
                if acc.ws > 0.0:
                    # clamped at 0: above the water line the extrapolation would suck the fluid up
                    # never below the solved value: the solve's wall pressure is what stops a
                    # particle at the contact line from entering the wall
                    pe = (acc.pw + self.rho * self.g.dot(acc.rw)) / acc.ws
                    if ti.static(self.wall_strict):
                        self.p[i] = ti.max(pe, 0.0)  # adami_strict: the extrapolation alone
                    else:
                        self.p[i] = ti.max(pe, self.p[i], 0.0)

    @ti.kernel
    def _correct_advect(self, dt: float):
        self.stat[0] = 0.0
        self.stat[3] = 0.0
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID:
                form = 0.0  # 1: corrected difference, 0: symmetric
                if ti.static(self.grad_form == "corrected_difference"):
                    form = 1.0
                elif ti.static(self.grad_form == "difference"):
                    form = 2.0
                elif ti.static(self.grad_form == "hybrid"):
                    if self.near_fs[i] != 0:
                        form = 1.0
                acc = Grad(form=form, g=ti.Vector.zero(float, 2), rmin=self.contact * self.dx)
                self.grid.for_each_neighbor(i, self.xs[i], self._pair_gradp, acc)
                vn = self.us[i] - dt / self.rho * acc.g  # eq. [18]
                if acc.rmin < self.contact * self.dx:
                    # closer than contact_distance to boundary particles and approaching them: the
                    # approaching component towards each of them is removed in turn (a kinematic
                    # no-penetration guard; one constraint per neighbour, so that a corner, where the
                    # nearest particle's direction is diagonal, does not let the other wall through;
                    # inside the contact distance it also moves the particle back out, see _pair_guard)
                    gd = Sum(s=dt, v=vn)
                    self.grid.for_each_neighbor(i, self.xs[i], self._pair_guard, gd)
                    vn = gd.v
                self.x[i] += 0.5 * dt * (self.v[i] + vn)  # eq. [19]
                ti.atomic_max(self.stat[3], (vn - self.v[i]).norm() / dt)
                self.v[i] = vn
                ti.atomic_max(self.stat[0], vn.norm())

    @ti.kernel
    def _nonfinite(self) -> ti.i32:
        self.bad[None] = -1
        for i in range(self.n):
            ok = True
            for k in ti.static(range(2)):
                if not (ti.abs(self.v[i][k]) < 1e30 and ti.abs(self.x[i][k]) < 1e30):
                    ok = False
            if not (ti.abs(self.p[i]) < 1e30):
                ok = False
            if not ok:
                ti.atomic_max(self.bad[None], i)
        return self.bad[None]

    @ti.kernel
    def _front(self, block: ti.i32) -> float:
        m = -1e30
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID and (block < 0 or self.blk[i] == block):
                ti.atomic_max(m, self.x[i][0])
        return m

    @ti.kernel
    def _interp(self, pts: ti.template(), mode: ti.template(), out: ti.template(), wsum: ti.template(), k: ti.i32):
        # mode 0 (shepard): fluid and in-solve boundary particles, their own pressure;
        # mode 1 (wall_extrapolated): fluid particles only, each carried hydrostatically to the point
        for m in range(k):
            out[m] = 0.0
            wsum[m] = 0.0
        for m, i in ti.ndrange(k, self.n):
            c = self.cls[i]
            fluid = self.kind[i] == Kind.FLUID
            if fluid or (mode[m] == 0 and c == PClass.BOUNDARY):
                d = pts[m] - self.x[i]
                r = d.norm()
                if r < SUPPORT * self.h:
                    wk = self.volume(i) * w(r, self.h)
                    pv = self.p[i]
                    if mode[m] == 1:
                        pv += self.rho * self.g.dot(d)  # Adami et al. 2012's wall formula, at the sensor
                    out[m] += wk * pv
                    wsum[m] += wk

    # ---- the step -------------------------------------------------------------------------------
    def _rebuild(self):
        try:
            self.grid.build(self.xs, self.n)
        except DomainError as e:  # name the particle by its layout id, not its cell-order slot
            k = int(self.oid[e.index])
            what = Kind(int(self.kind[e.index])).name.lower()
            if k >= self.solid_offset:
                what, k = "solid", k - self.solid_offset
            elif k >= self.n_fluid:
                k -= self.n_fluid
            raise DomainError(k, e.position, f"{what} particle") from None
        self.grid.permute(self._state, self.n)

    def solve_pressure(self):
        """PCG on A p = b over the unknowns, warm-started from p. Returns (iters, rel_res, ok)."""
        if not self.warm:
            self._zero_unknowns()
        if self.coarse is not None:
            self.coarse.prepare()  # A_c of this step's rows, factorised (Jacobi alone if it cannot be)
        self._copy(self.p, self.z)
        self._apply(0.0)  # q = A p0 (d is irrelevant with beta = 0)
        self._residual0()
        bb = float(self.red[3])
        if bb == 0.0:
            bb = 1.0
            self.red[3] = bb
        self.red[5] = 0.0
        tol2 = self.pcg_tol ** 2
        rr = float(self.red[2])
        first = 1
        it = 0
        while rr > tol2 * bb and it < self.pcg_max:
            self._cg_block(first, tol2, self.pcg_max)
            first = 0
            rr = float(self.red[2])
            it_new = int(self.red[5])
            if it_new == it:  # no progress possible (breakdown): stop and report
                break
            it = it_new
        rel = math.sqrt(rr / bb)
        tol = self.pcg_tol
        return it, rel, rel <= tol

    @ti.kernel
    def _copy(self, src: ti.template(), dst: ti.template()):
        for i in range(self.n):
            dst[i] = src[i]

    @ti.kernel
    def _zero_unknowns(self):
        for i in range(self.n):
            self.p[i] = 0.0

    def step(self, dt: float) -> dict:
        import time
        tm = {}
        t0 = time.perf_counter()
        self._predict(dt)  # 1. r* = r^n + dt u^n
        self._rebuild()  # bin r*, permute the state into cell order
        t1 = time.perf_counter()
        self._geometry(dt)  # 2. div r, L, classes, (laminar) u*
        if self.turbulent:
            self._viscosity(dt)  # 2b. u* with nu + nu_t
        self._classify_boundary()  # 2c. boundary classes, dry/wet, boundary u* (free slip)
        self._divergence(dt)  # 3. b = -(rho/dt) div u*, Jacobi diagonal
        t2 = time.perf_counter()
        iters, rel, ok = self.solve_pressure()  # 3. PCG
        self._finish_pressure()  # 4. free-surface blend
        if self.wall_extrapolate:
            self._boundary_pressure()  # boundary pressure for the gradient (see the module docstring)
        if self.coupling is not None:
            self.coupling.load()  # 4b. pressure load on the solid, eq. [47], held over the sub-steps
        t3 = time.perf_counter()
        self._correct_advect(dt)  # 5-6. u^{n+1}, r^{n+1}
        if self.shift is not None:
            self.shift.apply(dt)  # 7. particle shifting (METHOD.md 3)
        ti.sync()
        t4 = time.perf_counter()
        self.u_max = float(self.stat[0])
        self.a_max = float(self.stat[3])
        if self.turbulent:
            self.nu_t_max = float(self.stat[1])
        tm = {"fluid_rebuild": t1 - t0, "fluid_prepare": t2 - t1, "fluid_pcg": t3 - t2,
              "fluid_correct": t4 - t3}
        self.last_stats = {"pcg_iters": iters, "pcg_converged": ok, "pcg_residual": rel, "timers": tm}
        return self.last_stats

    def after_solid_advance(self):
        """Coupling (METHOD.md 5): the solid moved; its particles in this set follow."""
        if self.coupling is not None:
            self.coupling.sync_in()

    # ---- checkpoint ----------------------------------------------------------------------------
    def state_fields(self) -> dict:
        """The integrated state (in its current cell order) for checkpoint / resume; scratch fields
        are recomputed by the next step."""
        return {f"state{i}": f for i, f in enumerate(self._state)}  # the fields rebuild() permutes

    def state_scalars(self) -> dict:
        return {"u_max": self.u_max, "nu_t_max": self.nu_t_max, "a_max": self.a_max}

    def load_state_scalars(self, d):
        self.u_max = float(d["u_max"])
        self.nu_t_max = float(d["nu_t_max"])
        self.a_max = float(d.get("a_max", 0.0))

    # ---- queries --------------------------------------------------------------------------------
    def max_dt(self) -> float:
        return fluid_dt(self.cfg.time, self.h, max(self.u_max, self.u_floor), self.a_max, self.nu + self.nu_t_max)

    @ti.func
    def _pair_in_wall(self, i, j, c: ti.template()):
        if self.kind[j] == Kind.WALL:
            d = ti.abs(self.x[i] - self.x[j])
            if d.norm_sqr() < (0.25 * self.dx) ** 2:  # on top of a wall particle (any row)
                c += 1
            elif self.wall_inner[self.oid[j] - self.n_fluid] != 0:
                if d[0] < 0.5 * self.dx and d[1] < 0.5 * self.dx:  # in inner wall particle j's lattice cell
                    c += 1

    @ti.kernel
    def _in_wall(self) -> ti.i32:
        """Largest layout id of a fluid particle through a wall's first particle row, in the lattice
        cell of a wall particle behind it, or within dx / 4 of any wall particle (-1: none)."""
        self.bad[None] = -1
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID:
                c = 0
                self.grid.for_each_neighbor(i, self.x[i], self._pair_in_wall, c)
                if c > 0:
                    ti.atomic_max(self.bad[None], self.oid[i])
        return self.bad[None]

    def wall_penetration(self):
        """(layout id, (x, y)) of a fluid particle through a wall's first particle row (in the cell of
        a wall particle whose eight lattice neighbours are all wall particles, or within dx / 4 of any
        wall particle), or None. Resting water stays dx from the first row, a corner pressed at 5 g
        0.75 dx; the run-up along a wall can brush past the face into the first row's cells, which is
        not counted. The dam break's impact
        put one into the floor's second row, and no other check saw it (docs/fluid.md, session 6)."""
        k = int(self._in_wall()) if self.n else -1
        if k < 0:
            return None
        x, _ = self._state_of(k)
        return k, x

    @ti.kernel
    def _max_energy(self, phi0: float) -> float:
        """Largest 0.5 |v|^2 - g . x - phi0 over the fluid particles [J/kg]."""
        self.e_max[None] = -1e300
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID:
                ti.atomic_max(self.e_max[None], 0.5 * self.v[i].norm_sqr() - self.g.dot(self.x[i]) - phi0)
        return self.e_max[None]

    @ti.kernel
    def _energy_above(self, phi0: float, e: float) -> ti.i32:
        """Largest layout id of a fluid particle whose specific energy is at least e (-1: none)."""
        self.bad[None] = -1
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID:
                if 0.5 * self.v[i].norm_sqr() - self.g.dot(self.x[i]) - phi0 >= e:
                    ti.atomic_max(self.bad[None], self.oid[i])
        return self.bad[None]

    def max_specific_energy(self, phi0: float) -> float:
        """Largest specific mechanical energy e = 0.5 |v|^2 - g . x - phi0 of a fluid particle [J/kg]
        (phi0: the potential reference; -inf without fluid particles). One reduction: cheap enough
        for every step."""
        return float(self._max_energy(phi0)) if self.n_fluid else float("-inf")

    def particle_with_energy(self, phi0: float, e: float):
        """(layout id, (x, y), |v|) of a fluid particle with specific energy >= e (the largest id)."""
        k = int(self._energy_above(phi0, e))
        x, v = self._state_of(k)
        return k, x, float(np.hypot(*v))

    def _state_of(self, k):
        """((x, y), (vx, vy)) of the particle with layout id k (particles sit in cell order)."""
        slot = int(np.flatnonzero(self.oid.to_numpy()[:self.n] == k)[0])
        x, v = self.x[slot], self.v[slot]
        return (float(x[0]), float(x[1])), (float(v[0]), float(v[1]))

    def health(self):
        bad = self._nonfinite()
        if bad >= 0:
            o = int(self.oid[bad])
            what = Kind(int(self.kind[bad])).name.lower()
            return f"non-finite state of {what} particle {o} (x = {self.x[bad]}, p = {self.p[bad]})"
        return None

    def front(self, block=None) -> float:
        b = -1 if block is None else self.block_names.index(block)
        return float(self._front(b))

    def pressure_at(self, points, methods=None) -> np.ndarray:
        """Pressure at points. Per point ``methods`` (default all ``shepard``):
        ``shepard``: sum_b V W_b P_b / max(sum_b V W_b, 0.5) over fluid and in-solve boundary particles
        (a point outside the water reads ~0 instead of a far particle's value);
        ``wall_extrapolated``: fluid particles only, each value carried to the point hydrostatically,
        sum_f V W_f (P_f + rho g . (x - x_f)) / max(sum_f V W_f, 0.1) (a sensor on a wall face: the fluid's
        own pressure there, not the boundary particles' solver values; about half a support is
        fluid at a face, a quarter in a corner)."""
        pts = np.asarray(points, float).reshape(-1, 2)
        k = len(pts)
        if k == 0:
            return np.zeros(0)
        codes = np.zeros(k, np.int32) if methods is None else np.array(
            [PRESSURE_PROBE_METHODS.index(m) for m in methods], np.int32)
        if k not in self._probe_cache:
            self._probe_cache[k] = (ti.Vector.field(2, float, k), ti.field(ti.i32, k), ti.field(float, k),
                                    ti.field(float, k))
        fp, fm, fo, fw = self._probe_cache[k]
        fp.from_numpy(pts)
        fm.from_numpy(codes)
        self._interp(fp, fm, fo, fw, k)
        floor = np.where(codes == 1, 0.1, 0.5)
        return fo.to_numpy() / np.maximum(fw.to_numpy(), floor)

    def water_level(self, gauges, gap=2.5) -> np.ndarray:
        """Wave gauges: for each (x0, base), the height above base of the water column standing at x0.
        The fluid particles within dx of x = x0, taken upwards from the lowest: the column ends at the
        first vertical gap wider than ``gap`` dx (spray above it and drops falling through the air are
        not water at the gauge), and its top is the last particle's centre + dx / 2 (the particle's own
        half spacing: a resting block of height H reads H). 0 where no water stands at x0 (the lowest
        particle more than ``gap`` dx above base)."""
        g = np.asarray(gauges, float).reshape(-1, 2)
        x = self.x.to_numpy()[:self.n]
        xf = x[self.kind.to_numpy()[:self.n] == int(Kind.FLUID)]
        out = np.zeros(len(g))
        for k, (x0, base) in enumerate(g):  # a few gauges; the particles are numpy arrays
            ys = np.sort(xf[np.abs(xf[:, 0] - x0) < self.dx, 1])
            ys = ys[ys >= base - 0.5 * self.dx]
            if len(ys) == 0 or ys[0] - base > gap * self.dx:
                continue
            breaks = np.flatnonzero(np.diff(ys) > gap * self.dx)
            top = ys[breaks[0]] if len(breaks) else ys[-1]
            out[k] = max(top + 0.5 * self.dx - base, 0.0)
        return out

    def _ordered(self):
        oid = self.oid.to_numpy()[:self.n]
        inv = np.empty(self.n, np.int64)
        inv[oid] = np.arange(self.n)
        return inv

    def snapshot(self) -> dict:
        inv = self._ordered()
        x = self.x.to_numpy()[:self.n][inv]
        p = self.p.to_numpy()[:self.n][inv]
        f, wl = slice(0, self.n_fluid), slice(self.n_fluid, self.solid_offset)
        out = {"fluid": {"x": x[f], "v": self.v.to_numpy()[:self.n][inv][f], "p": p[f],
                         "cls": self.cls.to_numpy()[:self.n][inv][f],
                         "div_r": self.div_r.to_numpy()[:self.n][inv][f]},
               "wall": {"x": x[wl], "p": p[wl]}}
        if self.n_solid:
            out["solid_boundary"] = {"p": p[self.solid_offset:self.n]}  # fluid pressure on the solid particles
        return out

    # ---- test helpers (operator level) ----------------------------------------------------------
    def apply_operator(self, values: np.ndarray) -> np.ndarray:
        """A x for x given per particle in the solver's current (cell) order; zero off the unknowns."""
        self.z.from_numpy(_pad(np.asarray(values, float), self.z.shape[0]))
        self._apply(0.0)
        return self.q.to_numpy()[:self.n]


def _inner_lattice_points(x, dx):
    """1 for each point of x (a lattice of spacing dx, n x 2) whose eight lattice neighbours
    (+-dx on each axis, and the diagonals: in a concave corner the corner particle has its four
    axis neighbours in the walls but faces the water diagonally) are points of x too, else 0."""
    x = np.asarray(x, float)
    key = np.round((x - x[0]) / dx * 4.0).astype(np.int64)  # a quarter-spacing grid: exact keys
    have = set(map(tuple, key.tolist()))
    out = np.zeros(len(key), np.int32)
    for k, (a, b) in enumerate(key.tolist()):
        out[k] = int(all((a + 4 * i, b + 4 * j) in have for i in (-1, 0, 1) for j in (-1, 0, 1)))
    return out


def _lattice_distances(h, dx, first_row=None):
    """Distances (0 < r < support) from the origin to the points (i dx, j dx) of a square lattice,
    rows j >= first_row (None: the full lattice)."""
    m = int(np.ceil(SUPPORT * h / dx)) + 1
    i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m if first_row is None else first_row, m + 1))
    r = np.hypot(i, j).ravel() * dx
    return r[(r > 0) & (r < SUPPORT * h)]


def _full_support_weight(h, dx, eta2):
    """Over a full square lattice of spacing dx: sum_b w_ab (the PPE diagonal of an interior
    particle) and the kernel sum sum_b V W_ab (self included), the rest state of sigma."""
    r = _lattice_distances(h, dx)
    dw, wk = dw_dr_np(r, h), w_np(r, h)
    return float(np.sum(-2.0 * dx * dx * r * dw / (r * r + eta2))), float(dx * dx * (np.sum(wk) + w_np(0.0, h)))


def _half_space_kernel_sum(h, dx):
    """sum_b W_ab over fluid lattice points for a first-row wall particle under a submerged lattice:
    fluid rows at dx, 2 dx, ... above it (the wall row sits dx / 2 under the fluid's face)."""
    return float(np.sum(w_np(_lattice_distances(h, dx, 1), h)))


def _pad(a, n):
    a = np.asarray(a)
    if len(a) == n:
        return a
    out = np.zeros((n,) + a.shape[1:], a.dtype)
    out[:len(a)] = a
    return out
