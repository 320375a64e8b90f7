"""The stepper: builds only the physics a scene has and composes it, one outer step at a time.

A step reads like the paper's algorithm (METHOD.md sections 2, 5):

    fluid scene:  dt_F from CFL / viscous limits (or time.dt)
                  1. fluid projection step (predict, PPE by PCG, correct, advect, shift, re-bin);
                     solid particles enter it as a moving wall; it leaves the pressure load on the solid
                  2. solid sub-steps: n_sub central-difference steps of dt_F / n_sub under that load
    solid-only:   one outer step = n_sub solid steps (n_sub from output.probe_every / dt_S)

After each step the probes are sampled, stability is checked, and output is written at
``output.every``. Physics modules never see YAML or CLI flags: they take the SceneConfig.

Live keys (``Simulation.set``): the scene keys of ``LIVE_KEYS`` change a running simulation from its
next step on, without a rebuild or a recompile: the kernels read them from fields the solvers own
(gravity, viscosity, shifting coefficients, the solids' moduli, densities, damping and friction), or the
stepper reads them in Python (the time-step rule's keys; the solid's stable step and sub-steps are
re-derived from the new material by timestep.py's rule). Every other key needs a new Simulation:
the resolution and the geometry fix the particle counts, which size every field, and the method
keys (schemes, the fluid's density, the PCG's settings, clamps) are compiled into the kernels.
"""
import fnmatch
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from . import output as io
from .checkpoint import CHECKPOINT, load_checkpoint, save_checkpoint
from .config import SceneConfig, SceneError, apply_overrides, build_scene, load_scene, resolved_dict
from .geometry import fluid_layout, solid_layout, wall_layout
from .neighbors import DomainError
from .probes import ProbeSet
from .stability import StabilityMonitor, UnstableError
from .timestep import fluid_dt_limits, outer_step, speed_floor, solid_p_wave_speed, solid_stable_dt

__all__ = ["LIVE_KEYS", "Simulation", "UnstableError", "estimated_limits", "is_live_key", "live_overrides",
           "planned_stages"]

# scene keys that Simulation.set changes in a running simulation (fnmatch patterns; * a block name)
LIVE_KEYS = ("gravity", "time.end", "time.cfl", "time.viscous_cfl", "time.force_cfl", "time.dt", "time.dt_max",
             "shifting.eps", "shifting.fickian_D", "fluids.*.dynamic_viscosity", "solids.*.material.density",
             "solids.*.material.youngs_modulus", "solids.*.material.bulk_modulus", "solids.*.material.poisson",
             "solids.*.material.model", "solids.*.damping", "solids.*.friction")


def is_live_key(key: str) -> bool:
    """Whether `key` is one Simulation.set takes without a rebuild."""
    return any(fnmatch.fnmatchcase(key, pat) and key.count(".") == pat.count(".") for pat in LIVE_KEYS)


def planned_stages(cfg: SceneConfig):
    """The physics stages a scene runs (summary.json `stages`): only what it has."""
    s = []
    if cfg.has_fluid:
        s.append("fluid")
        if cfg.damping_zones:
            s.append("damping")
        if cfg.shifting.scheme != "none":
            s.append("shifting")
    if cfg.has_solid:
        s.append("solid")
    if cfg.has_fluid and cfg.has_solid:
        s.append("coupling")
    return s


def estimated_limits(cfg: SceneConfig):
    """Time-step limits a scene implies, before running (for `taichi-fsi check`); the fluid step and
    the solid sub-steps are the stepper's first (``timestep.outer_step``) at the speed estimate."""
    out = {"h": cfg.h, "support": 2 * cfg.h}
    cp = solid_p_wave_speed(cfg) if cfg.has_solid else None
    dt_s = solid_stable_dt(cfg, cp) if cfg.has_solid else None
    if cfg.has_fluid:
        u_est = speed_floor(cfg)
        nu = max(b.dynamic_viscosity / b.density for b in cfg.fluids.values())
        lim = fluid_dt_limits(cfg.time, cfg.h, u_est, 0.0, nu)
        out["fluid_u_max_estimate"] = u_est
        out["fluid_dt_cfl"] = lim["cfl"]
        out["fluid_dt_viscous"] = lim.get("viscous", float("inf"))
        out["fluid_dt"], nsub = outer_step(cfg, 0.0, min(lim.values()), dt_s)
    if cfg.has_solid:
        rho = {n: s.particle_density(cfg.solid_dx) for n, s in cfg.solids.items()}
        out["solid_particle_density"] = rho
        out["solid_sound_speed_c0"] = {n: s.material.sound_speed_at(rho[n]) for n, s in cfg.solids.items()}
        out["solid_p_wave_speed"] = cp
        out["solid_dt"] = dt_s
        if cfg.has_fluid:
            out["solid_substeps_per_fluid_step"] = nsub
    return out


def _monitored(name):
    """A Simulation attribute that is the StabilityMonitor's `name` (read and set through it)."""
    return property(lambda sim: getattr(sim.stability, name), lambda sim, v: setattr(sim.stability, name, v))


def live_overrides(items: dict) -> dict:
    """The overrides that set the live keys `items` (a SceneError for a key that needs a rebuild): one of
    youngs_modulus / bulk_modulus replaces the other."""
    for key in items:
        if not is_live_key(key):
            raise SceneError(f"{key}: not a live key (needs a rebuild: resolution, geometry and method keys "
                             f"size or compile the kernels); live: {', '.join(LIVE_KEYS)}")
    out = dict(items)
    for key in items:
        head, _, leaf = key.rpartition(".")
        pair = {"youngs_modulus": "bulk_modulus", "bulk_modulus": "youngs_modulus"}.get(leaf)
        if pair is not None:
            out.setdefault(f"{head}.{pair}", None)
    return out


class Simulation:
    """One scene run. ``Simulation.from_scene(path, overrides)`` is the API entry point."""

    builds = 0  # Simulations built in this process (a live change, Simulation.set, builds none)

    def __init__(self, cfg: SceneConfig, raw: dict = None, out_dir=None, render: bool = True,
                 quiet: bool = True):
        Simulation.builds += 1
        self.cfg = cfg
        self.raw = raw
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.render_enabled = render
        self.quiet = quiet
        self.t = 0.0
        self.steps = 0
        self.substeps_total = 0
        self.timers = defaultdict(float)
        self.pcg_iters = []
        self.pcg_not_converged = 0
        self.dt_limit_steps = {}  # fluid steps each limit of the time-step rule set (summary's fluid_dt_limits)
        self.last_dt = None
        self.particles_removed = 0  # fluid particles that left the domain (domain.outflow: remove)
        self.first_removal = None  # {"t", "step", "x", "y", "particle"} of the first one out
        self.solid = None
        self.fluid = None
        if cfg.has_solid:
            from .solid import SolidSolver
            self.solid = SolidSolver(cfg, solid_layout(cfg))
        if cfg.has_fluid:
            from .fluid import FluidSolver
            self.fluid = FluidSolver(cfg, fluid_layout(cfg), wall_layout(cfg), solid=self.solid)
        self.coupling = None
        if self.fluid is not None and self.solid is not None:  # METHOD.md 5
            from .coupling import Coupling
            self.coupling = Coupling(self.fluid, self.solid)
        self._probes = ProbeSet(cfg, self)
        self.stability = StabilityMonitor(cfg, self)
        self._started = False
        self.wall_time = 0.0
        self._next_probe_t = 0.0
        self._frame_index = 0
        self._next_frame_t = 0.0
        self.renderer = None
        self._vtk = None  # vtk_output.VtkSeries, made at the first frame it writes (output.vtk)

    @classmethod
    def resume(cls, run_dir, **kwargs):
        """Continue a run from RUN_DIR/checkpoint.npz (scene from RUN_DIR/scene.resolved.yaml); the
        result is that of an unbroken run."""
        from .config import build_scene, load_raw
        run_dir = Path(run_dir)
        if not (run_dir / CHECKPOINT).exists():
            raise FileNotFoundError(f"{run_dir / CHECKPOINT}: no checkpoint (run with --checkpoint-every)")
        raw = load_raw(run_dir / "scene.resolved.yaml")
        sim = cls(build_scene(raw), raw, out_dir=run_dir, **kwargs)
        load_checkpoint(sim, run_dir / CHECKPOINT)
        if sim.render_enabled:
            from .render import RunRenderer
            sim.renderer = RunRenderer(sim.cfg, run_dir)
        return sim

    @classmethod
    def from_scene(cls, path, overrides=None, **kwargs):
        """Load a scene file, apply overrides ({"a.b": value} or ["a.b=value"]) and build it.

        ti.init must have been called (taichi_fsi.init or the CLI does it)."""
        from .runtime import ensure_taichi
        ensure_taichi()
        cfg, raw = load_scene(path, overrides)
        return cls(cfg, raw, **kwargs)

    # ---- what runs ------------------------------------------------------------------------------
    @property
    def stages(self):
        return planned_stages(self.cfg)

    def particle_counts(self):
        return {"fluid": self.fluid.n_fluid if self.fluid else 0,
                "wall": self.fluid.n_wall if self.fluid else int(wall_layout(self.cfg).n),
                "solid": self.solid.n if self.solid else 0}

    # ---- the stability checks' counters (summary.json, checkpoints; owned by self.stability) -----
    warnings = _monitored("warnings")
    wall_penetration_checks = _monitored("wall_penetration_checks")
    particle_energy_checks = _monitored("particle_energy_checks")
    particle_energy_max_ratio = _monitored("particle_energy_max_ratio")
    _energy_budget = _monitored("energy_budget")
    _y_ref = _monitored("y_ref")

    # ---- live parameters ------------------------------------------------------------------------
    def set(self, key: str, value):
        """Change the live scene key `key` (``LIVE_KEYS``, e.g. ``gravity``,
        ``solids.plate.material.youngs_modulus``) to `value` from the next step on, without a rebuild.
        The scene is validated as a whole (a SceneError names the key, the value and the rule), and
        ``cfg`` / ``raw`` become the changed scene (``scene.resolved.yaml`` of a run reproduces it)."""
        self.set_many({key: value})

    def set_many(self, items: dict):
        """``set`` for several keys at once (one validation)."""
        raw = apply_overrides(self.raw if self.raw is not None else resolved_dict(self.cfg), live_overrides(items))
        cfg = build_scene(raw)
        old = self.cfg
        if self.fluid is not None:
            if cfg.gravity != old.gravity:
                self.fluid.set_gravity(cfg.gravity)
            if cfg.fluids != old.fluids:
                self.fluid.set_viscosity(cfg)
            if cfg.shifting != old.shifting:
                self.fluid.set_shifting(cfg.shifting)
            if cfg.time != old.time:
                self.fluid.set_time_rule(cfg.time)
        if self.solid is not None:
            if cfg.solids != old.solids:
                self.solid.set_material(cfg)
            if cfg.gravity != old.gravity:
                self.solid.set_gravity(cfg.gravity)
        self.cfg, self.raw = cfg, raw
        self.stability.rebase(cfg)

    def pull(self, at=None, velocity=(0.0, 0.0), grip=0.0):
        """The hand in the flow: from the next step on, the fluid within a few h of `at` is dragged towards
        the hand's `velocity` [m/s] with `grip` [1/s], a body force in u* that the pressure solve sees
        (``Viscosity.pull``); ``pull()`` lets go. The runaway-energy check measures its budget again (the
        hand adds energy)."""
        if self.fluid is None:
            return
        self.fluid.set_pull(at, velocity, grip)
        self.stability.rebase(self.cfg)

    # ---- time step ------------------------------------------------------------------------------
    def step(self):
        """Advance one outer step. Raises UnstableError / DomainError on failure."""
        cfg = self.cfg
        t_step = time.perf_counter()
        dt_f = None
        if self.fluid is not None:
            lim = self.fluid.dt_limits(self.t)
            key = min(lim, key=lim.get) if cfg.time.dt is None else "time.dt"
            self.dt_limit_steps[key] = self.dt_limit_steps.get(key, 0) + 1
            dt_f = lim.get(key)  # None with a fixed time.dt
        dt, nsub = outer_step(cfg, self.t, dt_f,
                              self.solid.stable_dt() if self.solid is not None else None)
        if self.fluid is not None:
            t0 = time.perf_counter()
            stats = self.fluid.step(dt, self.t)  # 1. projection step (+ pressure load on the solid)
            for k, v in stats.get("timers", {}).items():
                self.timers[k] += v
            self.timers["fluid"] += time.perf_counter() - t0
            if stats.get("removed"):
                self._removed(stats["removed"], stats["removed_first"])
            self.pcg_iters.append(stats.get("pcg_iters", 0))
            if not stats.get("pcg_converged", True):
                self.pcg_not_converged += 1
            self.stability.check_pcg(stats)
            self.stability.check_fluid_cfl(dt)
            if self.solid is not None:  # 2. solid sub-steps under the held load
                self.stability.check_solid_dt(dt / nsub, nsub)
                t0 = time.perf_counter()
                self.solid.advance(dt / nsub, nsub)
                self.coupling.sync_in()  # the solid particles of the fluid set follow
                self.timers["solid"] += time.perf_counter() - t0
                self.substeps_total += nsub
        else:
            self.stability.check_solid_dt(dt / nsub, nsub)
            t0 = time.perf_counter()
            self.solid.advance(dt / nsub, nsub)
            self.timers["solid"] += time.perf_counter() - t0
            self.substeps_total += nsub
        self.t += dt
        if self.steps == 0:  # includes the JIT compilation of the step's kernels
            self.timers["first_step"] = time.perf_counter() - t_step
        self.timers["stepping"] += time.perf_counter() - t_step
        self.steps += 1
        self.last_dt = dt
        self.stability.after_step()

    def _removed(self, count, first):
        """Count the fluid particles the step took out of the run; the first one's step and time are
        those a DomainError would give (the step's index and start), its place its r*."""
        self.particles_removed += int(count)
        if self.first_removal is None:
            k, (x, y) = first
            self.first_removal = {"t": self.t, "step": self.steps, "x": x, "y": y, "particle": k}

    # ---- data access (API) ----------------------------------------------------------------------
    def particles(self):
        """Numpy snapshot: {"fluid": {...}, "wall": {...}, "solid": {...}} (phases present)."""
        out = {}
        if self.fluid is not None:
            out.update(self.fluid.snapshot())
        if self.solid is not None:
            out["solid"] = self.solid.snapshot()
            if "solid_boundary" in out:  # the fluid pressure the solid particles carry
                out["solid"]["p"] = out.pop("solid_boundary")["p"]
        if self.fluid is None:
            wl = wall_layout(self.cfg)
            if wl.n:
                out["wall"] = {"x": wl.x}
        return out

    def probes(self):
        """Probe time series so far: dict column -> numpy array ("t" first)."""
        return self._probes.arrays()

    probe_arrays = probes  # the renderer's name for it

    def render(self, path=None, field="auto", title=None):
        """Draw the current particles to a PNG (path) and return the path; for notebooks."""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from .render import draw_particles
        path = Path(path or (self.out_dir or Path(".")) / f"{self.cfg.name}_t{self.t:.4f}.png")
        fig, ax = plt.subplots(figsize=(8, 5), dpi=100)
        (x0, y0), (x1, y1) = self.cfg.domain.min, self.cfg.domain.max
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        if field == "auto":
            field = "pressure" if self.fluid is not None else "uy"
        draw_particles(ax, self.particles(), field, self.cfg.dx)
        ax.set_title(title or f"{self.cfg.name}  t = {self.t:.4f} s")
        path.parent.mkdir(parents=True, exist_ok=True)
        from .render import save_figure
        save_figure(fig, path, dpi=fig.dpi)  # atomic: temporary name, then rename
        return path

    # ---- the run loop ---------------------------------------------------------------------------
    def run(self, until=None, progress=None, checkpoint_every=None):
        """Step until `until` (default time.end). Returns the summary dict (also written to
        summary.json when an output folder is set). With `checkpoint_every` (simulated seconds)
        the run folder's checkpoint.npz is refreshed at that interval (see `resume`)."""
        cfg = self.cfg
        end = cfg.time.end if until is None else min(until, cfg.time.end)
        status, message = "ok", ""
        wall0 = time.perf_counter()
        if not self._started:
            self._start()
        bar = progress
        every = checkpoint_every
        next_ckpt = (np.floor(self.t / every + 1e-9) + 1) * every if every else None
        try:
            while self.t < end - 1e-12:
                self.advance()
                if next_ckpt is not None and self.t + 1e-12 >= next_ckpt and self.out_dir is not None:
                    save_checkpoint(self, self.out_dir / CHECKPOINT)
                    next_ckpt = (np.floor(self.t / every + 1e-9) + 1) * every
                if bar is not None:
                    bar.update(self)
        except (UnstableError, DomainError) as e:
            status, message = "unstable", str(e)
            if isinstance(e, DomainError):
                message = f"{e} at step {self.steps}, t = {self.t:.6g} s"
        except KeyboardInterrupt:
            status, message = "error", "interrupted"
        finally:
            if bar is not None:
                bar.close()
        self.wall_time += time.perf_counter() - wall0
        self.status, self.message = status, message
        summary = self.summary(status, message)
        if self.out_dir is not None and (status != "ok" or self.t >= cfg.time.end - 1e-12):
            self.write_outputs(summary)
        return summary

    def advance(self):
        """One step of the run loop: the step, then the probes and the output at their times (what
        ``run`` does per step; the playground steps through it)."""
        if not self._started:
            self._start()
        self.step()
        self._probes.sample(self.t)
        self._output()

    def save_scene(self, path):
        """Write the scene as it is now (live changes included, every default filled in) as YAML:
        ``taichi-fsi run`` on it, or ``Simulation.from_scene``, runs it from t = 0 with these values."""
        import yaml
        io.atomic_write_text(Path(path), yaml.safe_dump(resolved_dict(self.cfg), sort_keys=False))
        return Path(path)

    def write_probes(self, path):
        """The probes so far as probes.csv is written (``t``, then one column per probe value)."""
        cols, rows = self._probes.table()
        io.write_csv(Path(path), cols, rows)

    def _start(self):
        cfg = self.cfg
        self._started = True
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            if self.raw is not None:
                self.save_scene(self.out_dir / "scene.resolved.yaml")
            if self.render_enabled:
                from .render import RunRenderer
                self.renderer = RunRenderer(cfg, self.out_dir)
        self._probes.sample(self.t)
        self._output(force=True)

    def _output(self, force=False):
        cfg = self.cfg
        if self.t + 1e-12 >= self._next_frame_t or force:
            parts = self.particles()
            self._last_good = (self.t, self.steps, parts)
            if self.renderer is not None:
                t0 = time.perf_counter()
                self.renderer.frame(self, self._frame_index)
                self.timers["render"] += time.perf_counter() - t0
            if self.out_dir is not None and cfg.output.states:
                io.write_npz(self.out_dir / "states" / f"{self._frame_index:05d}.npz", io.flatten_state(parts, self.t))
            if self.out_dir is not None and cfg.output.vtk:
                t0 = time.perf_counter()
                if self._vtk is None:  # a resumed run keeps the series' frames under its first
                    from .vtk_output import VtkSeries
                    self._vtk = VtkSeries(self.out_dir / "vtk", self.solid.names if self.solid else (),
                                          first_frame=self._frame_index)
                self._vtk.write(self._frame_index, self.t, parts)
                self.timers["vtk"] += time.perf_counter() - t0
            self._frame_index += 1
            self._next_frame_t = self._frame_index * cfg.output.every
        if self.renderer is not None:
            self.renderer.maybe_snapshot(self)

    def summary(self, status="ok", message=""):
        from .benchmarks import compute_metrics
        metrics = {}
        if status == "ok":
            try:
                metrics = compute_metrics(self.cfg, self.probes(), self)
            except Exception as e:  # a metric failure must not lose the run's files
                metrics = {"error": f"{type(e).__name__}: {e}"}
        it = np.asarray(self.pcg_iters, float)
        tm = self.timers
        later = (tm["stepping"] - tm["first_step"]) / (self.steps - 1) if self.steps > 1 else 0.0
        return {
            "status": status, "message": message, "scene": self.cfg.name,
            "wall_time_s": self.wall_time, "sim_time": self.t, "steps": self.steps,
            "solid_substeps": self.substeps_total, "particles": self.particle_counts(),
            "stages": self.stages, "h": self.cfg.h, "dx": self.cfg.dx,
            "pcg": {"mean_iters": float(it.mean()) if len(it) else 0.0,
                    "max_iters": int(it.max()) if len(it) else 0,
                    "not_converged": self.pcg_not_converged,
                    "preconditioner": self.cfg.fluid_solver.pcg.preconditioner if self.fluid else None,
                    # two_level: steps whose coarse solve could not be set up (Jacobi alone then)
                    "coarse_fallbacks": self.fluid.pcg.M.fallbacks if self.fluid else 0},
            # fluid steps each limit of the time-step rule set: cfl, speed_floor (the cfl at the free-fall or a
            # moving wall's speed), force, viscous, dt_max, time.dt
            "fluid_dt_limits": dict(self.dt_limit_steps),
            "timers_s": dict(self.timers), "metrics": metrics,
            # the JIT compilation of the step's kernels: the first step's wall time less a later step's mean
            "compile_s": max(tm["first_step"] - later, 0.0) if self.steps else 0.0,
            "warnings": list(self.warnings), "wall_penetration_checks": self.wall_penetration_checks,
            "particle_energy_checks": self.particle_energy_checks,
            "particle_energy_max_ratio": self.particle_energy_max_ratio,
            "particles_removed": self.particles_removed, "first_removal": self.first_removal,
        }

    def write_outputs(self, summary):
        self.write_probes(self.out_dir / "probes.csv")
        if summary["status"] != "ok" and getattr(self, "_last_good", None) is not None:
            t, steps, parts = self._last_good
            state = io.flatten_state(parts, t)
            state["step"] = np.int64(steps)
            io.write_npz(self.out_dir / "last_good_state.npz", state)
            summary["last_good_state"] = {"file": "last_good_state.npz", "t": t, "step": steps}
        if self.renderer is not None:
            from .benchmarks import make_figures
            try:
                self.renderer.close(self, summary, figures=make_figures)
            except Exception as e:
                summary["warnings"].append(f"rendering: {type(e).__name__}: {e}")
        io.write_json(self.out_dir / "summary.json", summary)
