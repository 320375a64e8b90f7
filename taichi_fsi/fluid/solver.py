"""The ISPH projection step (METHOD.md 2), composed from one module per stage.

With r^n, u^n the state at the start of a step of dt:

0. moving walls at their law's place and velocity of t + dt                      :mod:`.motion`
1. predict ``r* = r^n + dt u^n``, bin r* and permute the state into cell order   :mod:`.particles`  eq. [15]
   (``domain.outflow: remove``: the fluid particles outside the domain are parked out of the run;
   moving walls: their particles outside it too, and the wall normals are recomputed)
2. div r, the correction matrix, the classes at r*, and u*                       :mod:`.surface`,
                                                                                 :mod:`.viscosity`  eqs. [3, 11, 13, 14, 16, 21]
3. the PPE's rows and right-hand side                                            :mod:`.ppe`        eqs. [12, 17, 20]
4. PCG, warm-started from the last pressure                                      :mod:`.pcg`, :mod:`.coarse`
5. P_surf and P = 0 off the unknowns, and the coupling's load on the solid       :mod:`.ppe`, :mod:`taichi_fsi.coupling`  eqs. [21, 47]
6. correct ``u^{n+1} = u* - dt/rho grad P`` and advect                           :mod:`.correction` eqs. [7-10, 18, 19]
7. the damping zones' relaxation of the velocity (scenes with damping_zones)    :mod:`.damping`
8. particle shifting                                                             :mod:`.shifting`   METHOD.md 3

Solid particles are a moving boundary of the same particle set; the coupling (built by the stepper)
attaches itself with :meth:`FluidSolver.couple`.
"""
import dataclasses
import time

import numpy as np
import taichi as ti

from ..timestep import fluid_dt_limits, free_fall_speed, speed_floor
from .coarse import TwoLevel
from .correction import Correction
from .particles import Kind, ParticleSet, pad
from .pcg import PCG, Jacobi
from .ppe import PressurePoisson
from .queries import FluidQueries
from .surface import Surface
from .viscosity import Viscosity


class FluidSolver:
    """The fluid's state and its step. ``ps`` (particles), ``surface``, ``visc``, ``ppe``, ``pcg``,
    ``correction``, ``damping`` (None without damping zones), ``shift`` (None without shifting) and ``query``
    are its stages."""

    def __init__(self, cfg, fluid_layout, wall_layout, solid=None):
        self.cfg = cfg
        self.ps = ps = ParticleSet(cfg, fluid_layout, wall_layout, solid)
        self.visc = Viscosity(cfg, ps)
        self.surface = Surface(cfg, ps, self.visc)
        self.ppe = PressurePoisson(cfg, ps, self.surface, self.visc)
        pc = cfg.fluid_solver.pcg
        precond = TwoLevel(self.ppe) if pc.preconditioner == "two_level" else Jacobi(self.ppe)
        self.pcg = PCG(self.ppe, precond, pc.tol, pc.max_iter)
        self.correction = Correction(cfg, ps, self.surface, self.ppe, self.visc)
        self.damping = None
        if cfg.damping_zones:
            from .damping import DampingZones
            self.damping = DampingZones(cfg, ps)
        self.shift = None
        if cfg.shifting.scheme != "none":
            from .shifting import Shifter
            self.shift = Shifter(cfg, ps, self.surface)
        self.motion = None
        if ps.moving:
            from .wall_motion import WallMotion
            self.motion = WallMotion(cfg, ps, wall_layout)
        self.query = FluidQueries(ps, self.surface, self.ppe)
        self.coupling = None
        from ..motion import PeakSpeed, wall_points
        self.walls = PeakSpeed(wall_points(cfg))  # the moving walls' speed, for the time-step rule
        self.u_floor = free_fall_speed(cfg)
        self.last_stats = {"pcg_iters": 0, "pcg_converged": True, "pcg_residual": 0.0}
        # the live parameters' fields, written once every stage has allocated its own: a write from Python
        # closes the SNode tree of the fields allocated so far, and Taichi allows a few hundred per process
        self.visc.set_viscosity(self.visc.nu)
        if self.shift is not None:
            self.shift.set_coefficients(cfg.shifting)
        self._settle()

    def _settle(self):
        """Cell order, wall normals, classes and div r of the start (twice: dry walls settle), and P = 0 on
        the particles the classes make Dirichlet."""
        if self.ps.n:
            self.ps.rebuild()
            self.surface.wall_normals()
            for _ in range(2):
                self.surface.geometry(0.0)
                self.surface.classify_boundary()
            self.ppe.clear_dirichlet()

    def restart(self, fluid_layout, wall_layout):
        """Back to a start from these layouts (the same particle counts), without recompiling."""
        self.ps.load_layout(self.cfg, fluid_layout, wall_layout)
        if self.motion is not None:
            self.motion.set_reference(wall_layout)
        self._settle()

    # ---- the particle set's sizes (the stepper's and the probes' view) --------------------------
    @property
    def n(self):
        return self.ps.n

    @property
    def n_fluid(self):
        return self.ps.n_fluid

    @property
    def n_wall(self):
        return self.ps.n_wall

    @property
    def rho(self):
        return self.ps.rho

    def couple(self, coupling):
        """Attach the coupling (before the first step): its load runs after the solve, and its mobile
        solid's term enters the PPE."""
        self.coupling = coupling
        self.ppe.solid_term = coupling.mobile
        self.ppe.with_solid = True

    # ---- the step -------------------------------------------------------------------------------
    def prepare(self, dt: float):
        """Stages 2-3: geometry, classes, u*, the PPE's rows."""
        self.surface.geometry(dt)
        if self.visc.turbulent:
            self.visc.turbulent_predict(dt)
        if self.visc.pulling:  # the playground's hand, a body force in u* (viscosity.py)
            self.visc.pull(dt)
        self.surface.classify_boundary()
        self.ppe.surface_values()
        self.ppe.t_u = self.ps.h / max(self.correction.u_max, self.u_floor)  # the density source's time scale
        # the dynamic stabilisation's (gradient.form: difference_ds)
        self.correction.t_u = self.ppe.t_u * self.cfg.fluid_solver.gradient.ds_time
        self.ppe.assemble(dt)

    def finish_pressure(self):
        """Stage 5 (fluid part): P_surf on the surface, P = 0 off the unknowns, the walls' hydrostatic pressure."""
        self.ppe.finish()
        self.ppe.hydrostatic_walls()

    def step(self, dt: float, t: float = 0.0) -> dict:
        """One projection step of dt from the simulated time t (the moving walls' laws read it). Returns
        the PCG's record, the stage timers, and the outflow: ``removed`` (fluid particles taken out in
        this step) and ``removed_first`` ((layout id, (x, y)) of one of them, the one ``domain.outflow:
        stop`` would name, or None)."""
        t0 = time.perf_counter()
        if self.motion is not None:
            self.motion.place(t + dt)
        self.ps.predict(dt)
        removed, first = self.ps.rebuild(park=True)
        if self.motion is not None:
            self.surface.wall_normals()
        t1 = time.perf_counter()
        self.prepare(dt)
        t2 = time.perf_counter()
        iters, rel, ok = self.pcg.solve()
        self.finish_pressure()
        if self.coupling is not None:
            self.coupling.load()  # eq. [47], held over the solid's sub-steps
        t3 = time.perf_counter()
        self.correction.apply(dt)
        if self.damping is not None:
            self.damping.apply(dt)
        if self.shift is not None:
            self.shift.apply(dt)
        ti.sync()
        t4 = time.perf_counter()
        self.correction.read_limits()
        if self.visc.turbulent:
            self.visc.nu_t_max = float(self.visc.nu_t_top[None])
        tm = {"fluid_rebuild": t1 - t0, "fluid_prepare": t2 - t1, "fluid_pcg": t3 - t2, "fluid_correct": t4 - t3}
        self.last_stats = {"pcg_iters": iters, "pcg_converged": ok, "pcg_residual": rel, "timers": tm,
                           "removed": removed, "removed_first": first}
        return self.last_stats

    # ---- live parameters: read by the kernels from fields, so they act at the next step, no recompile ----
    def set_gravity(self, g):
        """Gravity [m/s^2] from the next step on; the time step's speed floor (free_fall_speed) follows."""
        self.cfg = dataclasses.replace(self.cfg, gravity=(float(g[0]), float(g[1])))
        self.ps.set_gravity(g)
        self.u_floor = free_fall_speed(self.cfg)

    def set_viscosity(self, cfg):
        """The fluid blocks' viscosity of `cfg` (its fluids section) from the next step on."""
        self.cfg = dataclasses.replace(self.cfg, fluids=cfg.fluids)
        self.visc.set_viscosity(max(b.dynamic_viscosity / b.density for b in cfg.fluids.values()))

    def set_shifting(self, shifting):
        """The shifting coefficients (shifting.eps, shifting.fickian_D) from the next step on."""
        self.cfg = dataclasses.replace(self.cfg, shifting=shifting)
        if self.shift is not None:
            self.shift.set_coefficients(shifting)

    def set_time_rule(self, time_cfg):
        """The time-step rule's keys (time.cfl, ...): ``dt_limits`` reads them at the next step."""
        self.cfg = dataclasses.replace(self.cfg, time=time_cfg)

    def set_pull(self, at=None, velocity=(0.0, 0.0), grip=0.0):
        """The hand in the flow (``Viscosity.set_pull``)."""
        self.visc.set_pull(at, velocity, grip)

    # ---- time step, checkpoint ------------------------------------------------------------------
    @property
    def u_max(self):
        return self.correction.u_max

    def dt_limits(self, t: float = 0.0) -> dict:
        """Each limit of the fluid step from time t (``timestep.fluid_dt_limits``), with ``cfl`` named
        ``speed_floor`` where the floor, not the flow's speed, sets it; the step's limit is their minimum.
        The floor is the free-fall speed, or the moving walls' peak speed over the step the other limits
        allow (``timestep.speed_floor``), where that is larger."""
        c, v = self.correction, self.visc
        nu = v.nu + v.nu_t_max
        if self.cfg.time.free_fall_floor:
            floor, a = self.u_floor, c.a_max
        else:  # the flow's own speed, the force limit at least |g| (a step from rest is bounded)
            floor, a = 1e-9, max(c.a_max, float(np.hypot(*self.cfg.gravity)))
        lim = fluid_dt_limits(self.cfg.time, self.ps.h, max(c.u_max, floor), a, nu)
        if self.walls:
            stop = t + (self.cfg.time.dt if self.cfg.time.dt is not None else min(lim.values()))
            floor = speed_floor(self.cfg, self.walls, t, stop) if self.cfg.time.free_fall_floor \
                else max(floor, self.walls(t, stop))
            lim = fluid_dt_limits(self.cfg.time, self.ps.h, max(c.u_max, floor), a, nu)
        if c.u_max < floor and floor > 1e-9:
            lim["speed_floor"] = lim.pop("cfl")
        return lim

    def state_fields(self) -> dict:
        """The integrated state (in its current cell order) for checkpoint / resume; scratch fields
        are recomputed by the next step."""
        return {f"state{i}": f for i, f in enumerate(self.ps.state)}

    def state_scalars(self) -> dict:
        return {"u_max": self.correction.u_max, "nu_t_max": self.visc.nu_t_max, "a_max": self.correction.a_max}

    def load_state_scalars(self, d):
        self.correction.u_max = float(d["u_max"])
        self.visc.nu_t_max = float(d["nu_t_max"])
        self.correction.a_max = float(d.get("a_max", 0.0))

    # ---- queries --------------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """Numpy copies in layout order; "fluid" holds the particles still in the run (the removed
        ones, domain.outflow: remove, are left out)."""
        ps = self.ps
        x, v, p, kind, cls, div_r = self.query.gather()
        f = np.flatnonzero(kind[:ps.n_fluid] != int(Kind.GONE))
        wl = ps.n_fluid + np.flatnonzero(kind[ps.n_fluid:ps.solid_offset] != int(Kind.GONE))
        out = {"fluid": {"x": x[f], "v": v[f], "p": p[f], "cls": cls[f], "div_r": div_r[f]},
               "wall": {"x": x[wl], "p": p[wl]}}
        if ps.n_solid:
            out["solid_boundary"] = {"p": p[ps.solid_offset:ps.n]}  # fluid pressure on the solid particles
        return out

    def health(self):
        return self.query.health()

    def wall_penetration(self):
        return self.query.wall_penetration()

    def max_specific_energy(self, phi0: float) -> float:
        return self.query.max_specific_energy(phi0)

    def particle_with_energy(self, phi0: float, e: float):
        return self.query.particle_with_energy(phi0, e)

    def apply_operator(self, values: np.ndarray) -> np.ndarray:
        """A x for x given per particle in the solver's current (cell) order; zero off the unknowns
        (tests: the operator against a dense assembly)."""
        self.pcg.z.from_numpy(pad(np.asarray(values, float), self.pcg.z.shape[0]))
        self.pcg.apply(0.0)
        return self.pcg.q.to_numpy()[:self.ps.n]
