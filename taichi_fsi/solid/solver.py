"""The TLSPH solid solver: ``SolidSolver``, the elastic bodies of a scene (METHOD.md 4, eqs. [34-45]).

One solid step (central difference; two parallel passes, several steps per kernel launch):

1. ``_stress``: ``F_a = I + sum_b (U_b - U_a) (x) G_ab``  (eq. [40]); the material gives the first
   Piola-Kirchhoff stress P(F) (eqs. [35-39], ``materials``); the kernel stores it, the cofactor
   ``J F^-T`` and a copy of the current positions and velocities for step 2.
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

The fluid solver and its coupling read the fields ``n``, ``X0``, ``u``, ``v``, ``block``, ``clamped``,
``rho0`` and write ``f_fluid``.
"""
import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type

from .. import sph_kernel as K
from ..config import SceneConfig, SceneError
from ..dispatch import light
from ..neighbors import CellGrid
from ..timestep import solid_p_wave_speed, solid_stable_dt
from .contact import Contact
from .materials import MODELS, material_pk1
from .queries import SolidQueries
from .reference import ReferencePairs, initial_velocity, mirror_partners

# Bodies of at most this many particles run all the sub-steps of a fluid step in one launch on one
# thread (SolidSolver._steps_serial); larger ones one launch per sub-step, each pass parallel on every
# core. A parallel pass costs some tens of microseconds to launch and dispatch: on 2 cores the plate's
# 1,040 particles take 4.5-4.8 ms an outer step serial against 9.3-10.7 in parallel, its 4,160 the same
# either way (27-31 ms).
SERIAL_PARTICLES = 4000


@ti.data_oriented
class SolidSolver:
    """TLSPH elastic bodies of a scene. Particle order is the cell order of the reference layout
    (``layout_order[k]`` is the layout index of particle k)."""

    def __init__(self, cfg: SceneConfig, layout):
        self.cfg = cfg
        self.names = list(layout.names)
        n = self.n = int(layout.n)
        self.light_serial = light(n)  # taichi_fsi/dispatch.py
        self.h = float(cfg.solid_h)
        self.vol = float(cfg.solid_dx) ** 2  # reference volume V0 of every particle (2D)
        av = cfg.solid_solver.artificial_viscosity
        self.alpha, self.beta = float(av.alpha), float(av.beta)
        self.viscous = self.alpha > 0.0 or self.beta > 0.0
        self._body_constants(cfg)
        self._allocate(n)
        x, blk, clamp = self._reference_layout(cfg, layout)
        self._mirror_clamps(cfg, x, blk, clamp)
        self._reference_pairs(cfg, x)
        self.v.from_numpy(initial_velocity(cfg, x, blk, clamp))
        self._contact(cfg)
        self.t = 0.0
        self.steps = 0
        self.energy_history = []  # (t, kinetic, elastic) at the end of every advance()
        self.diagnose()
        self._record()

    # ---- set-up (once) --------------------------------------------------------------------------
    def _contact(self, cfg):
        """The contact of the free bodies with the still walls and of the bodies with each other
        (``contact.Contact``; none in a scene of one clamped body)."""
        walls = None
        if cfg.walls and any(s.clamp is None for s in cfg.solids.values()):
            from ..geometry import wall_layout  # geometry reads the config package: imported where used
            walls = wall_layout(cfg)
        self.contact = Contact(self, cfg, walls)
        self.contact_on = self.contact.on
        self.contact.rebuild()

    def _body_constants(self, cfg):
        """Per-body constants (small fields, indexed by block, filled by ``set_material``), c_p (the
        fastest P-wave speed, for the time step and the runaway check) and the body force: fields and
        kernel arguments, so that a live change acts at the next step without a recompile."""
        nb = len(cfg.solids)
        self.lam = ti.field(float, nb)
        self.mu = ti.field(float, nb)
        self.rho0 = ti.field(float, nb)
        self.c0 = ti.field(float, nb)
        self.xi = ti.field(float, nb)
        self.model = ti.field(ti.i32, nb)
        self.c_p_top = ti.field(float, ())  # c_p as the runaway check reads it
        self.set_material(cfg)
        self.set_gravity(cfg.gravity)

    def set_material(self, cfg):
        """Each body's material and damping from `cfg` (the same bodies, in the same order): moduli,
        particle density, sound speed, damping, and c_p, which ``stable_dt`` (timestep.py's rule) and so
        the next step's sub-steps follow."""
        if list(cfg.solids) != self.names:
            raise ValueError(f"set_material: bodies {list(cfg.solids)} are not the solver's {self.names}")
        self.cfg = cfg
        mats = [s.material for s in cfg.solids.values()]
        # the density each body's particles carry: the box's mass shared out (SolidBlock.particle_density)
        rho = [s.particle_density(cfg.solid_dx) for s in cfg.solids.values()]
        self.c_p = solid_p_wave_speed(cfg)
        self.c_p_top[None] = self.c_p
        props = np.array([[m.lame_lambda, m.shear_modulus, r, m.sound_speed_at(r), s.damping]
                          for m, r, s in zip(mats, rho, cfg.solids.values())], to_numpy_type(self.lam.dtype))
        self._load_bodies(np.array([MODELS.index(m.model) for m in mats], np.int32), props)
        self._rho0_np = np.array(rho, float)
        if hasattr(self, "_block_np"):
            self._mass_np = self._rho0_np[self._block_np] * self.vol
        if hasattr(self, "contact"):
            self.contact.set_material(cfg)

    def set_gravity(self, g):
        """The body force [m/s^2] from the next step on (an argument of the step kernel: a field read there
        moves the last bits of the gate's runs, an argument does not)."""
        self.gravity = (float(g[0]), float(g[1]))

    def _allocate(self, n):
        """The per-particle fields."""
        # reference configuration (set once)
        self.X0 = ti.Vector.field(2, float, n)
        self.block = ti.field(ti.i32, n)
        self.clamped = ti.field(ti.i32, n)
        self.elastic = ti.field(ti.i32, n)  # 0: a stress-free clamp particle (mirror clamps)
        self.ghost_of = ti.field(ti.i32, n)  # mirror clamps: the body particle a ghost copies (-1: none)
        self.mirror_of = ti.field(ti.i32, n)  # the ghost of a body particle (-1: none)
        # integrated state
        self.u = ti.Vector.field(2, float, n)
        self.v = ti.Vector.field(2, float, n)
        # per-step scratch
        self.F = ti.Matrix.field(2, 2, float, n)
        self.P = ti.Matrix.field(2, 2, float, n)  # first Piola-Kirchhoff stress
        self.cof = ti.Matrix.field(2, 2, float, n)  # J F^-T
        self.xs = ti.Vector.field(2, float, n)
        self.vs = ti.Vector.field(2, float, n)
        # coupling: acceleration from the fluid, held over a fluid step
        self.f_fluid = ti.Vector.field(2, float, n)
        self.query = SolidQueries(self, n)  # diagnostics, snapshots, probes (queries.py): its fields
        self.done = ti.field(ti.i32, ())  # steps taken by _steps_serial_fresh

    def _reference_layout(self, cfg, layout):
        """Sort the layout into cell order once (``layout_order``), fill X0, block, clamped and bin
        them in ``grid``; returns the sorted positions, blocks and clamp flags (numpy)."""
        n = self.n
        x = np.asarray(layout.x, float)
        self._load_reference(*self._host(x, np.zeros(n, np.int32), np.zeros(n, np.int32)))
        self.grid = CellGrid(cfg.domain.min, cfg.domain.max, K.SUPPORT * self.h, n)
        self.grid.build(self.X0, n, "solid particle")
        order = self.grid.order_numpy(n).astype(np.int64)
        self.layout_order = order
        x = x[order]
        blk = np.asarray(layout.block, np.int32)[order]
        clamp = np.asarray(layout.extra["clamped"], np.int32)[order]
        self._load_reference(*self._host(x, blk, clamp))
        self.grid.build(self.X0, n, "solid particle")
        self._X0_np, self._block_np, self._clamped_np = x, blk, clamp
        self._mass_np = self._rho0_np[blk] * self.vol  # particle masses (momentum, fluid_force)
        return x, blk, clamp

    def _mirror_clamps(self, cfg, x, blk, clamp):
        """Ghost / mirror partners of the mirror clamps; their clamp particles carry no stress."""
        ghost_of, mirror_of = mirror_partners(cfg, x, blk, clamp, error=SceneError)
        mirror_blocks = [i for i, s in enumerate(cfg.solids.values()) if s.clamp_condition == "mirror"]
        elastic = ~((clamp != 0) & np.isin(blk, mirror_blocks))
        self._load_partners(*self._host(ghost_of, mirror_of, elastic))
        self._elastic_np = elastic
        self.has_mirror = bool(mirror_blocks)

    # ---- host arrays into the fields: one kernel per group (a field's from_numpy compiles one of its own) ----
    def _host(self, *arrays):
        """Contiguous copies of per-particle host arrays (n rows, as the fields) in the fields' dtypes: floats
        in the run's precision, integers and flags as i32."""
        fp = to_numpy_type(self.lam.dtype)
        return [np.ascontiguousarray(a, fp if np.asarray(a).dtype.kind == "f" else np.int32) for a in arrays]

    @ti.kernel
    def _load_bodies(self, model: ti.types.ndarray(), props: ti.types.ndarray()):
        """Each body's model and (lambda, mu, rho0, c0, damping)."""
        for b in range(self.lam.shape[0]):
            self.model[b] = model[b]
            self.lam[b] = props[b, 0]
            self.mu[b] = props[b, 1]
            self.rho0[b] = props[b, 2]
            self.c0[b] = props[b, 3]
            self.xi[b] = props[b, 4]

    @ti.kernel
    def _load_reference(self, x: ti.types.ndarray(), blk: ti.types.ndarray(), clamp: ti.types.ndarray()):
        for a in range(self.X0.shape[0]):
            self.X0[a] = ti.Vector([x[a, 0], x[a, 1]])
            self.block[a] = blk[a]
            self.clamped[a] = clamp[a]

    @ti.kernel
    def _load_partners(self, ghost_of: ti.types.ndarray(), mirror_of: ti.types.ndarray(), elastic: ti.types.ndarray()):
        for a in range(self.X0.shape[0]):
            self.ghost_of[a] = ghost_of[a]
            self.mirror_of[a] = mirror_of[a]
            self.elastic[a] = elastic[a]

    def _reference_pairs(self, cfg, x):
        """The fixed neighbour lists and corrected gradient weights (``ReferencePairs``)."""
        p = ReferencePairs(self.X0, x, self.block, self.grid, self.h, self.vol, cfg.solid_solver.gradient_order)
        self.n_pairs = p.n_pairs
        self.nb_start, self.nb, self.g, self.G, self.Gr, self.Gsum = p.start, p.nb, p.g, p.G, p.Gr, p.Gsum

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
        if ti.static(self.contact_on):  # the contact pressures step 2 reads
            self.contact.pressures_at(a)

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
    def _momentum_at(self, a, dt, gx, gy):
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
            acc = acc / rho + self.f_fluid[a] + ti.Vector([gx, gy])  # body force: gravity
            if ti.static(self.contact_on):
                acc += self.contact.force_at(a, dt) / (rho * self.vol)
            hx = 0.5 * self.xi[blk] * dt
            v = ((1.0 - hx) * self.v[a] + dt * acc) / (1.0 + hx)  # eq. [45]
            self.v[a] = v
            self.u[a] += dt * v
            if ti.static(self.contact_on):
                self.contact.track(a)

    @ti.kernel
    def _stress(self):
        for a in range(self.n):
            self._stress_at(a)

    @ti.kernel
    def _step(self, dt: float, gx: float, gy: float):
        """One solid step of dt under the body force (gx, gy): each top-level loop is one parallel pass, and
        Taichi runs the passes of a kernel in order (the barrier between steps 1 and 2)."""
        for a in range(self.n):
            self._stress_at(a)  # 1. F, P(F)
        for a in range(self.n):
            self._momentum_at(a, dt, gx, gy)  # 2. momentum, update
        if ti.static(self.contact_on):
            self.contact.tick(dt)

    @ti.kernel
    def _steps_serial(self, dt: float, gx: float, gy: float, nsub: ti.i32):
        """nsub solid steps of dt in one launch, on one thread: the same passes as _step, in the same order
        (the same numbers, bit for bit)."""
        ti.loop_config(serialize=True)
        for _ in range(nsub):
            for a in range(self.n):
                self._stress_at(a)
            for a in range(self.n):
                self._momentum_at(a, dt, gx, gy)
            if ti.static(self.contact_on):
                self.contact.tick(dt)

    @ti.kernel
    def _steps_serial_fresh(self, dt: float, gx: float, gy: float, nsub: ti.i32) -> ti.i32:
        """_steps_serial while the body contact's bins hold (``Contact.stale``): the steps it took."""
        self.done[None] = 0
        ti.loop_config(serialize=True)
        for _ in range(nsub):
            if self.contact.drift[None] <= 0.5 * self.contact.skin:
                for a in range(self.n):
                    self._stress_at(a)
                for a in range(self.n):
                    self._momentum_at(a, dt, gx, gy)
                self.contact.tick(dt)
                self.done[None] += 1
        return self.done[None]

    def stable_dt(self) -> float:
        """dt_S = dt_safety h / c_p, c_p the plane-strain P-wave speed of the stiffest body."""
        return solid_stable_dt(self.cfg, self.c_p)

    def advance(self, dt_s: float, nsub: int):
        """nsub central-difference steps of dt_s: one launch for all of them (a body of at most
        SERIAL_PARTICLES particles), else one per step."""
        nsub = int(nsub)
        if self.contact_on:  # the moving walls' places and velocities at the start of these sub-steps
            self.contact.place_moving(self.t)
        if self.contact_on and self.contact.bodies_on:  # the body contact's bins are rebuilt as the bodies move
            left = nsub
            while left > 0:
                if self.contact.stale():
                    self.contact.rebuild()
                if self.n <= SERIAL_PARTICLES:
                    left -= int(self._steps_serial_fresh(dt_s, *self.gravity, left))
                else:
                    self._step(dt_s, *self.gravity)
                    left -= 1
        elif self.n <= SERIAL_PARTICLES:
            self._steps_serial(dt_s, *self.gravity, nsub)
        else:
            for _ in range(nsub):
                self._step(dt_s, *self.gravity)
        self.t += dt_s * nsub
        self.steps += int(nsub)
        self.diagnose()
        self._record()

    # ---- diagnostics ----------------------------------------------------------------------------
    def diagnose(self):
        """Kinetic and elastic energy and max |U| now (``diag``), and the largest index of a non-finite or
        runaway particle (|v| above the P-wave speed, ``health``): one launch and one host read."""
        self.diag, self._bad = self.query.diagnose()

    def _record(self):
        ke, ee, umax = self.diag
        self.energy_history.append((self.t, ke, ee))
        self.query.record_peak(self.t, umax)

    @property
    def peak(self):
        """{"t", "umax", "parts"}: the snapshot (``snapshot``'s dict) at the first maximum of max |U| (benchmark
        figures; the maximum is frozen once max |U| falls under half of it), None before the first record."""
        return self.query.peak

    def health(self):
        bad = self._bad  # of the last diagnose()
        if bad < 0:
            return None
        x = self.X0[bad] + self.u[bad]
        v = self.v[bad]
        return (f"solid particle {bad} at ({x[0]:.6g}, {x[1]:.6g}) has velocity ({v[0]:.6g}, {v[1]:.6g}) "
                f"(non-finite or above the P-wave speed {self.c_p:.4g} m/s)")

    def energy(self):
        self.diagnose()
        return {"kinetic": self.diag[0], "elastic": self.diag[1]}

    # ---- checkpoints (simulation.save_checkpoint / load_checkpoint) -----------------------------
    def state_fields(self):
        """The integrated state: restoring these fields continues the run unbroken."""
        return {"u": self.u, "v": self.v, "f_fluid": self.f_fluid}

    def state_scalars(self):
        return {"t": self.t, "steps": self.steps}

    def load_state_scalars(self, sc):
        self.t = float(sc["t"])
        self.steps = int(sc["steps"])
        self.contact.rebuild()
        self.diagnose()

    # ---- queries (SolidQueries, queries.py) -----------------------------------------------------
    def snapshot(self) -> dict:
        """Host copies: "x", "X0", "u", "v", "sigma" (Cauchy stress now), "block", "clamped"."""
        return self.query.snapshot()

    def nearest_particle(self, block_name, at) -> int:
        """Index of the particle of `block_name` nearest `at` in the reference configuration."""
        return self.query.nearest_particle(block_name, at)

    def add_points(self, idx, at) -> int:
        """Register material points for ``point_displacements``: one per particle ``idx[q]``, at the
        reference point ``at[q]``. The offsets X - X_a are uploaded once; returns the slot to read
        them by."""
        return self.query.add_points(idx, at)

    def point_displacements(self, slot) -> np.ndarray:
        """Displacement of the material points of ``slot`` (``add_points``), carried from each particle by
        its deformation gradient (eq. [40], evaluated now): U(X) = U_a + (F_a - I)(X - X_a). That is exact
        for an affine deformation (a rigid rotation included), so a probe on a body's corner reads the
        corner, not the particle half a spacing inside it. Shape (k, 2)."""
        return self.query.point_displacements(slot)

    def fluid_force(self, block_names) -> np.ndarray:
        """Net fluid load on each named body, sum of m f_fluid over its particles (the relaxed eq. [47]
        load the sub-steps apply; zero on clamp particles), per unit depth [N/m]: shape (len, 2)."""
        return self.query.fluid_force(block_names)

    def momentum(self) -> np.ndarray:
        """Total linear momentum sum m v (tests, diagnostics)."""
        return self.query.momentum()
