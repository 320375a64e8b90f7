"""The fluid solver's particle set (METHOD.md 1): fluid, wall and solid-boundary particles in one set.

One :class:`~taichi_fsi.neighbors.CellGrid` bins all of them; at every rebuild the integrated state is
permuted into cell order (``oid`` keeps the layout index, so snapshots come back in the layout's
order). Fluid particles come first in the layout (ids ``0 .. n_fluid-1``), then the walls, then the
solid bodies' particles (``solid_offset + k`` is particle k of the SolidSolver), which the fluid sees
as a moving boundary.

Outflow (``domain.outflow: remove``, the default): a fluid particle whose r* is outside the domain is
taken out of the run at the step's rebuild (:meth:`ParticleSet.rebuild` with ``park``). The particle
count is a compile-time constant of every kernel, so it is *parked*, not deleted: its kind becomes
``GONE``, it sits still at :attr:`ParticleSet.park_at` (two grid cells below and left of the domain,
where a neighbour visit finds no cell to walk) with zero velocity and pressure, and the grid bins it
into its parking cell, which no neighbour visit reaches. Every pass that branches on the kind then
sees a boundary particle without neighbours: IDLE, out of the solve, never anyone's neighbour; the
fluid-only passes (correction, shifting, probes, checks) skip it, and snapshots leave it out.
With ``stop`` (and for solid particles, and wall particles of a scene whose walls stand still, always)
a particle outside the domain is a DomainError. In a scene with a moving wall (``walls.<name>.motion``)
a wall particle the motion carries out of the domain (a lifted gate) is parked the same way, whatever
``domain.outflow``, and not counted as outflow: the run goes on without it.

Volumes: every particle holds V = dx^2, a solid particle its own solid_dx^2 (``resolution.solid_dx``):
:meth:`ParticleSet.volume` is the one place that decides it.

The step's pairs (``pairs``, a :class:`~taichi_fsi.neighbors.PairList` with each pair's kernel gradient and
one scalar): the geometry pass (:mod:`.surface`) records every neighbour inside the support at r* with
grad W and r^2, and the passes after it at the same positions (the boundary's classes, the PPE's rows,
the correction, the coupling's right-hand side) read them instead of walking the grid and evaluating the
kernel again. The shift's pass A (:mod:`.shifting`) records its own at r^{n+1} into the same storage (with
r instead of r^2), for its pass B, once the correction has moved the particles; pass C forgets them. A
row not recorded since the last rebuild (or forgotten) is visited through the grid, so a pass never reads
the pairs of another order or other positions.
"""
import math
from enum import IntEnum

import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type

from ..dispatch import light
from ..neighbors import CellGrid, DomainError, PairList
from ..sph_kernel import SUPPORT, grad_w


class Kind(IntEnum):
    """What a particle of the fluid solver's set is."""
    FLUID = 0
    WALL = 1
    SOLID = 2  # a solid body's particle, a moving boundary for the fluid
    GONE = 3  # a fluid particle that left the domain (domain.outflow: remove), or a moving wall's particle
    #           carried out of it, parked out of the run


class PClass(IntEnum):
    """Role of a particle in the pressure solve (snapshot ``cls``)."""
    INTERIOR = 0  # fluid, full unknown
    BLEND = 1  # fluid, unknown, in the free-surface blend band (eq. [21])
    SURFACE = 2  # fluid, Dirichlet P = 0
    BOUNDARY = 3  # wall / solid in the solve
    IDLE = 4  # wall / solid with no fluid neighbour: out of the solve, P = 0
    DRY = 5  # wall / solid whose fluid neighbours are mostly free surface: Dirichlet P = 0


class ShiftClass(IntEnum):
    """Role of a fluid particle in the shift (METHOD.md 3, Fig. 2), from the same free-surface test as PClass
    (``Surface.free``) at the shifted positions r^{n+1}; -1 for a boundary particle (not shifted)."""
    INTERIOR = 0
    NEAR_SURFACE = 1  # not free surface, a free-surface neighbour closer than h: its normal, tangential shift
    FREE_SURFACE = 2  # tangential shift only
    SPLASHED = 3  # free surface with no neighbour: no shift


@ti.data_oriented
class ParticleSet:
    """Owns the integrated state (permuted into cell order at every rebuild) and the neighbour grid."""

    def __init__(self, cfg, fluid_layout, wall_layout, solid=None):
        self.h = float(cfg.h)
        self.dx = float(cfg.dx)
        self.V = self.dx * self.dx
        self.Vs = float(cfg.solid_dx) ** 2
        self.eta2 = (0.1 * self.h) ** 2  # eq. [11]'s regularisation, shared by every Laplacian pair weight
        blocks = list(cfg.fluids.values())
        rhos = {b.density for b in blocks}
        if len(rhos) != 1:
            raise ValueError(f"fluid blocks with different densities {sorted(rhos)}: one rho per scene")
        self.rho = float(blocks[0].density)
        # gravity g and rho g: fields, so that they change live (set_gravity; written after the first
        # upload below, so that they share its SNode tree: Taichi allows a few hundred per process)
        self.g = ti.Vector.field(2, float, ())
        self.rho_g = ti.Vector.field(2, float, ())
        self.gnorm = float(np.hypot(*cfg.gravity))
        self.solid = solid
        self.n_fluid = int(fluid_layout.n)
        self.n_wall = int(wall_layout.n)
        self.n_solid = int(solid.n) if solid is not None else 0
        self.solid_offset = self.n_fluid + self.n_wall  # oid of solid particle k: solid_offset + k
        self.n = self.n_fluid + self.n_wall + self.n_solid
        self.block_names = list(fluid_layout.names)
        n = max(self.n, 1)
        self.light_serial = light(n)  # light loops over the particles on one thread (taichi_fsi/dispatch.py)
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
        self.gp = ti.Vector.field(2, float, n)  # the last step's pressure gradient (fluid)
        self.sym = ti.field(float, n)  # the symmetric form's share in a fluid particle's pressure gradient
        self.state = [self.x, self.xs, self.v, self.p, self.kind, self.oid, self.blk, self.vb, self.wet, self.nb, self.gp, self.sym]
        # wall particles behind the first row (all eight lattice neighbours are wall particles), by
        # wall index (layout id - n_fluid): a fluid particle in one of their cells is through the wall
        self.wall_inner = ti.field(ti.i32, max(self.n_wall, 1))
        self.grid = CellGrid(cfg.domain.min, cfg.domain.max, SUPPORT * self.h, n)
        # a row's list holds twice the lattice count inside the support at the finest spacing (a row with
        # more neighbours is visited through the grid)
        dmin = min(self.dx, float(cfg.solid_dx)) if self.n_solid else self.dx
        self.per_row = int(math.ceil(2.0 * math.pi * (SUPPORT * self.h / dmin) ** 2)) + 8
        self.pairs = PairList(n, self.per_row, weighted=True, gradient=True)  # the step's pairs at r*
        self.remove = cfg.domain.outflow == "remove"
        self.moving = any(w.motion is not None for w in cfg.walls.values())  # walls with a motion
        if self.moving:  # 1 for each wall block (``blk`` of a wall particle) with a motion
            self.moves = ti.field(ti.i32, len(cfg.walls))
            self.moves.from_numpy(np.array([w.motion is not None for w in cfg.walls.values()], np.int32))
        cs = self.grid.cell_size
        self.park_at = (self.grid.lo[0] - 2.0 * cs, self.grid.lo[1] - 2.0 * cs)
        self.out = ti.field(ti.i32, ())  # the rebuild's parking: the largest slot of a fluid particle out
        self.out_x = ti.Vector.field(2, float, ())  # its r*
        self.load_layout(cfg, fluid_layout, wall_layout)
        self.set_gravity(cfg.gravity)

    def load_layout(self, cfg, fl, wl):
        """The state of a start: positions, kinds, blocks, boundary velocities, initial pressure."""
        xs_, blk_ = np.zeros((0, 2)), np.zeros(0, np.int32)
        if self.n_solid:
            xs_ = self.solid.X0.to_numpy()[:self.n_solid]
            blk_ = self.solid.block.to_numpy()[:self.n_solid]
        x = np.concatenate([fl.x, wl.x, xs_]).reshape(-1, 2)
        if wl.n:
            self.wall_inner.from_numpy(pad(inner_lattice_points(wl.x, self.dx), self.wall_inner.shape[0]))
        kind = np.concatenate([np.full(fl.n, int(Kind.FLUID)), np.full(wl.n, int(Kind.WALL)),
                               np.full(self.n_solid, int(Kind.SOLID))]).astype(np.int32)
        blk = np.concatenate([fl.block, wl.block, blk_]).astype(np.int32)
        vb = np.zeros((self.n, 2))
        if wl.n:
            vb[fl.n:fl.n + wl.n] = wl.extra["velocity"]
        if self.n_solid:
            vb[self.solid_offset:] = self.solid.v.to_numpy()[:self.n_solid]
        p = initial_pressure(cfg, fl, x, self.rho, self.gnorm)
        gp = np.zeros((self.n, 2))
        for i, b in enumerate(cfg.fluids.values()):
            if b.initial_pressure == "hydrostatic":
                gp[:fl.n][fl.block == i] = self.rho * np.asarray(cfg.gravity, float)
        m = self.x.shape[0]
        fp = to_numpy_type(self.p.dtype)  # the run's precision
        flt = lambda a: np.ascontiguousarray(pad(a, m), fp)  # noqa: E731
        i32 = lambda a: np.ascontiguousarray(pad(a, m), np.int32)  # noqa: E731
        self._load(flt(x), flt(vb), flt(p), i32(kind), i32(np.arange(self.n)), i32(blk),
                   i32(kind != int(Kind.FLUID)), flt(gp))

    @ti.kernel
    def _load(self, x: ti.types.ndarray(), vb: ti.types.ndarray(), p: ti.types.ndarray(), kind: ti.types.ndarray(),
              oid: ti.types.ndarray(), blk: ti.types.ndarray(), wet: ti.types.ndarray(), gp: ti.types.ndarray()):
        """The start's per-particle state from host arrays of the fields' length: one kernel for all the
        fields (a field's from_numpy compiles a kernel of its own)."""
        for i in range(self.x.shape[0]):
            xi = ti.Vector([x[i, 0], x[i, 1]])
            self.x[i] = xi
            self.xs[i] = xi
            vi = ti.Vector([vb[i, 0], vb[i, 1]])
            self.v[i] = vi
            self.vb[i] = vi
            self.p[i] = p[i]
            self.kind[i] = kind[i]
            self.oid[i] = oid[i]
            self.blk[i] = blk[i]
            self.wet[i] = wet[i]
            self.gp[i] = ti.Vector([gp[i, 0], gp[i, 1]])
            self.sym[i] = 0.0

    def set_gravity(self, g):
        """The body force of u* and of the walls' extrapolated pressure from the next step on."""
        self.g[None] = (float(g[0]), float(g[1]))
        self.rho_g[None] = (self.rho * float(g[0]), self.rho * float(g[1]))
        self.gnorm = float(np.hypot(*g))

    # ---- per-particle quantities ----------------------------------------------------------------
    @ti.func
    def volume(self, j):
        """Volume of particle j: V = dx^2, a solid particle's solid_dx^2 (the one place it is decided)."""
        v = self.V
        if ti.static(self.n_solid > 0):  # fluid-only scenes: a constant, no lookup
            if self.kind[j] == Kind.SOLID:
                v = self.Vs
        return v

    @ti.func
    def vij(self, i, j):
        """Volume weight of the PPE pair (i, j): V_i V_j / V. Row i is the Laplacian row with neighbour
        volumes V_j, scaled by V_i / V (its right-hand side too), so the operator stays symmetric when
        solid particles are finer than the fluid's (resolution.solid_dx); V_i = V_j = V otherwise."""
        return self.volume(i) * self.volume(j) / self.V

    @ti.func
    def boundary_velocity(self, j):
        """Velocity a boundary particle j shows the fluid (walls: prescribed; solid: synced each step)."""
        return self.vb[j]

    @ti.func
    def moving_wall(self, j):
        """j is a particle of a wall with a motion (False, at compile time, in a scene without one)."""
        m = False
        if ti.static(self.moving):
            m = self.kind[j] == Kind.WALL and self.moves[self.blk[j]] != 0
        return m

    @ti.func
    def solid_rho(self, j):
        """Density of the solid particle j (fluid-set index)."""
        k = self.oid[j] - self.solid_offset
        return self.solid.rho0[self.solid.block[k]]

    @ti.func
    def pair_at(self, i, j):
        """(grad W_ij, r_ij^2) at r*, what the geometry pass records for a neighbour (a visit of the grid
        where a row's list overflowed)."""
        rab = self.xs[i] - self.xs[j]
        return grad_w(rab, self.h), rab.norm_sqr()

    @ti.func
    def near(self, i, j, r2):
        """j is a neighbour of i: another particle inside the kernel support (r2 = |r_ij|^2)."""
        return j != i and r2 < (SUPPORT * self.h) ** 2

    # ---- the step's bookkeeping -----------------------------------------------------------------
    @ti.kernel
    def predict(self, dt: float):
        """r* = r^n + dt u^n for the fluid, eq. [15]; boundaries stay."""
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID:
                self.xs[i] = self.x[i] + dt * self.v[i]
            else:
                self.xs[i] = self.x[i]

    @ti.func
    def _outside(self, xi):
        """xi is finite and outside the domain (a non-finite position is no outflow: the grid's
        DomainError names it)."""
        lo, hi = self.grid.lo, self.grid.hi
        inside = xi[0] >= lo[0] and xi[0] <= hi[0] and xi[1] >= lo[1] and xi[1] <= hi[1]
        finite = ti.abs(xi[0]) < 1e30 and ti.abs(xi[1]) < 1e30
        return finite and not inside

    @ti.kernel
    def _park(self) -> ti.i32:
        """Park the fluid particles whose r* is outside the domain (Kind.GONE at park_at, v = p = 0);
        returns their number, ``out`` / ``out_x`` the largest slot among them and its r* (the
        particle a DomainError would name)."""
        self.out[None] = -1
        m = 0
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID and self._outside(self.xs[i]):
                ti.atomic_max(self.out[None], i)
                m += 1
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n):
            if self.kind[i] == Kind.FLUID and self._outside(self.xs[i]):
                if i == self.out[None]:
                    self.out_x[None] = self.xs[i]
                self._park_one(i)
        return m

    @ti.func
    def _park_one(self, i):
        """Particle i out of the run: Kind.GONE at park_at, v = vb = nb = p = 0, dry."""
        at = ti.Vector([self.park_at[0], self.park_at[1]])
        self.kind[i] = Kind.GONE
        self.x[i] = at
        self.xs[i] = at
        self.v[i] = ti.Vector.zero(float, 2)
        self.vb[i] = ti.Vector.zero(float, 2)
        self.nb[i] = ti.Vector.zero(float, 2)
        self.p[i] = 0.0
        self.wet[i] = 0

    @ti.kernel
    def _park_walls(self):
        """Park the wall particles whose position is outside the domain (a moving wall carried out of
        it): Kind.GONE at park_at, v = vb = p = 0; never counted as outflow."""
        ti.loop_config(serialize=self.light_serial)
        for i in range(self.n):
            if self.kind[i] == Kind.WALL and self._outside(self.xs[i]):
                self._park_one(i)

    def rebuild(self, park=False):
        """Bin r* and permute the state into cell order; a particle outside the domain is a DomainError
        naming it by its layout id. With ``park`` (the step's rebuild under ``domain.outflow: remove``)
        the fluid particles outside the domain are parked instead (see the module docstring); returns
        (the number parked, (layout id, (x, y)) of the one a DomainError would have named, or None).
        With a moving wall, ``park`` also parks the wall particles outside the domain (uncounted)."""
        removed, first = 0, None
        if park and self.moving:
            self._park_walls()
        if park and self.remove and self.n_fluid:
            removed = int(self._park())
            if removed:
                x = self.out_x[None]
                first = (int(self.oid[int(self.out[None])]), (float(x[0]), float(x[1])))
        try:
            self.grid.build(self.xs, self.n, parked=(self.kind, Kind.GONE))
        except DomainError as e:
            k = int(self.oid[e.index])
            what = Kind(int(self.kind[e.index])).name.lower()
            if k >= self.solid_offset:
                what, k = "solid", k - self.solid_offset
            elif k >= self.n_fluid:
                k -= self.n_fluid
            raise DomainError(k, e.position, f"{what} particle") from None
        self.grid.permute(self.state, self.n)
        self.pairs.clear()  # recorded in the old order: the grid until the geometry pass records them
        return removed, first

    def gone(self):
        """Mask, in layout order, of the fluid particles taken out of the run (first n_fluid entries)."""
        return self.numpy(self.kind)[:self.n_fluid] == int(Kind.GONE)

    # ---- host side ------------------------------------------------------------------------------
    def ordered(self):
        """Slot of each layout id (particles sit in cell order): arrays[:n][ordered()] is in layout order."""
        oid = self.oid.to_numpy()[:self.n]
        inv = np.empty(self.n, np.int64)
        inv[oid] = np.arange(self.n)
        return inv

    def numpy(self, field):
        """A per-particle field in layout order."""
        return field.to_numpy()[:self.n][self.ordered()]

    def state_of(self, k):
        """((x, y), (vx, vy)) of the particle with layout id k."""
        slot = int(np.flatnonzero(self.oid.to_numpy()[:self.n] == k)[0])
        x, v = self.x[slot], self.v[slot]
        return (float(x[0]), float(x[1])), (float(v[0]), float(v[1]))


def initial_pressure(cfg, fl, x, rho, g):
    """Hydrostatic start (fluids.<name>.initial_pressure): rho g (top - y) in each such block, and the
    boundary particles under the highest top; zero elsewhere."""
    p = np.zeros(len(x))
    blocks = list(cfg.fluids.values())
    for i, b in enumerate(blocks):
        if b.initial_pressure == "hydrostatic":
            m = np.flatnonzero(fl.block == i)
            p[m] = rho * g * (b.shape.bounds().max[1] - fl.x[m, 1])
    if len(x) > fl.n and any(b.initial_pressure == "hydrostatic" for b in blocks):
        top = max(b.shape.bounds().max[1] for b in blocks)
        p[fl.n:] = rho * g * np.clip(top - x[fl.n:, 1], 0.0, None)
    return p


def inner_lattice_points(x, dx):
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


def pad(a, n):
    """a, zero-padded (or as it is) to n rows: host arrays into fields of at least one entry."""
    a = np.asarray(a)
    if len(a) == n:
        return a
    out = np.zeros((n,) + a.shape[1:], a.dtype)
    out[:len(a)] = a
    return out


def lattice_distances(h, dx, first_row=None):
    """Distances (0 < r < support) from the origin to the points (i dx, j dx) of a square lattice,
    rows j >= first_row (None: the full lattice)."""
    m = int(np.ceil(SUPPORT * h / dx)) + 1
    i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m if first_row is None else first_row, m + 1))
    r = np.hypot(i, j).ravel() * dx
    return r[(r > 0) & (r < SUPPORT * h)]

