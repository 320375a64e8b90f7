"""The stepper: builds only the physics a scene has and composes it, one outer step at a time.

A step reads like the paper's algorithm (METHOD.md sections 2, 5):

    fluid scene:  dt_F from CFL / viscous limits (or time.dt)
                  1. fluid projection step (predict, PPE by PCG, correct, advect, shift, re-bin);
                     solid particles enter it as a moving wall; it leaves the pressure load on the solid
                  2. solid sub-steps: n_sub central-difference steps of dt_F / n_sub under that load
    solid-only:   one outer step = n_sub solid steps (n_sub from output.probe_every / dt_S)

After each step the probes are sampled, stability is checked, and output is written at
``output.every``. Physics modules never see YAML or CLI flags: they take the SceneConfig.
"""
import math
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from . import output as io
from .config import SceneConfig, load_scene, resolved_dict
from .geometry import fluid_layout, solid_layout, wall_layout
from .neighbors import DomainError
from .probes import ProbeSet
from .timestep import fluid_dt, free_fall_speed, solid_outer_step, solid_substeps


ENERGY_CHECK_EVERY = 25  # outer steps between runaway-energy checks


class UnstableError(RuntimeError):
    """The run went unstable; the message says what, where and when."""


def planned_stages(cfg: SceneConfig):
    """The physics stages a scene runs (summary.json `stages`): only what it has."""
    s = []
    if cfg.has_fluid:
        s.append("fluid")
        if cfg.shifting.scheme != "none":
            s.append("shifting")
    if cfg.has_solid:
        s.append("solid")
    if cfg.has_fluid and cfg.has_solid:
        s.append("coupling")
    return s


def estimated_limits(cfg: SceneConfig):
    """Time-step limits a scene implies, before running (for `taichi-fsi check`)."""
    out = {"h": cfg.h, "support": 2 * cfg.h}
    if cfg.has_fluid:
        u_est = free_fall_speed(cfg)
        nu = max(b.dynamic_viscosity / b.density for b in cfg.fluids.values())
        out["fluid_u_max_estimate"] = u_est
        out["fluid_dt_cfl"] = cfg.time.cfl * cfg.h / u_est
        out["fluid_dt_viscous"] = cfg.time.viscous_cfl * cfg.h ** 2 / nu if nu > 0 else float("inf")
        out["fluid_dt"] = cfg.time.dt or fluid_dt(cfg.time, cfg.h, u_est, 0.0, nu)
    if cfg.has_solid:
        rho = {n: s.particle_density(cfg.solid_dx) for n, s in cfg.solids.items()}
        cp = max(s.material.p_wave_speed_at(rho[n]) for n, s in cfg.solids.items())
        out["solid_particle_density"] = rho
        out["solid_sound_speed_c0"] = {n: s.material.sound_speed_at(rho[n]) for n, s in cfg.solids.items()}
        out["solid_p_wave_speed"] = cp
        out["solid_dt"] = cfg.solid_solver.dt_safety * cfg.solid_h / cp
        if cfg.has_fluid:
            out["solid_substeps_per_fluid_step"] = solid_substeps(cfg, out["fluid_dt"], out["solid_dt"])
    return out


class Simulation:
    """One scene run. ``Simulation.from_scene(path, overrides)`` is the API entry point."""

    def __init__(self, cfg: SceneConfig, raw: dict = None, out_dir=None, render: bool = True,
                 quiet: bool = True):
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
        self.warnings = []  # run-time findings that do not stop the run (summary.json `warnings`)
        self.wall_penetration_checks = 0  # checks that found a fluid particle through a wall's first row
        self.last_dt = None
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
            self.coupling = Coupling(cfg, self.fluid, self.solid)
        self._probes = ProbeSet(cfg, self)
        self._energy_budget = None
        self._y_ref = None
        self.particle_energy_checks = 0  # checks that found a fluid particle over the particle-energy bound
        self.particle_energy_max_ratio = 0.0  # largest specific energy seen / the start's largest
        self._e_ref = self._particle_energy_reference()
        self._started = False
        self.wall_time = 0.0
        self._next_probe_t = 0.0
        self._frame_index = 0
        self._next_frame_t = 0.0
        self.renderer = None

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
        from . import ensure_taichi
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

    # ---- time step ------------------------------------------------------------------------------
    def _dt_solid_outer(self):
        target = solid_outer_step(self.cfg)
        return target, solid_substeps(self.cfg, target, self.solid.stable_dt())

    def step(self):
        """Advance one outer step. Raises UnstableError / DomainError on failure."""
        cfg = self.cfg
        t_step = time.perf_counter()
        remaining = cfg.time.end - self.t
        if self.fluid is not None:
            dt = cfg.time.dt if cfg.time.dt is not None else self.fluid.max_dt()
            if remaining > 1e-12:
                # land on time.end in equal steps: dt = remaining / ceil(remaining / dt_max), so the
                # step never jumps near the end (a short last step spikes the pressure: the projection
                # carries last step's residual divergence, scaled by rho / dt)
                dt = remaining / math.ceil(remaining / dt - 1e-9)
            nsub = solid_substeps(cfg, dt, self.solid.stable_dt()) if self.solid is not None else 0
            t0 = time.perf_counter()
            stats = self.fluid.step(dt)  # 1. projection step (+ pressure load on the solid)
            for k, v in stats.get("timers", {}).items():
                self.timers[k] += v
            self.timers["fluid"] += time.perf_counter() - t0
            self.pcg_iters.append(stats.get("pcg_iters", 0))
            if not stats.get("pcg_converged", True):
                self.pcg_not_converged += 1
            res = stats.get("pcg_residual", 0.0)
            if not np.isfinite(res) or res > 1.0:
                raise UnstableError(f"PCG failure: relative residual {res:.3g} after {stats.get('pcg_iters')} "
                                    f"iterations (step {self.steps}, t = {self.t:.6g} s)")
            self._check_fluid_cfl(dt)
            if self.solid is not None:  # 2. solid sub-steps under the held load
                self._check_solid_dt(dt / nsub, nsub)
                t0 = time.perf_counter()
                self.solid.advance(dt / nsub, nsub)
                self.coupling.sync_in()  # the solid particles of the fluid set follow
                self.timers["solid"] += time.perf_counter() - t0
                self.substeps_total += nsub
        else:
            dt, nsub = self._dt_solid_outer()
            dt = min(dt, remaining) if remaining > 1e-12 else dt
            self._check_solid_dt(dt / nsub, nsub)
            t0 = time.perf_counter()
            self.solid.advance(dt / nsub, nsub)
            self.timers["solid"] += time.perf_counter() - t0
            self.substeps_total += nsub
        self.t += dt
        if self.steps == 0:  # includes the JIT compilation of the step's kernels
            self.timers["first_step"] = time.perf_counter() - t_step
        self.steps += 1
        self.last_dt = dt
        if self.steps % cfg.stability.check_every == 0:
            self._check_health()
        if self.steps % ENERGY_CHECK_EVERY == 1 or self.steps == 1:
            self._check_energy()

    def _check_solid_dt(self, dt_s, nsub):
        """The central-difference step must stay under the Courant limit h / c_p (dt_safety = 1)."""
        limit = self.solid.stable_dt() / self.cfg.solid_solver.dt_safety
        if dt_s > limit * (1 + 1e-9):
            raise UnstableError(
                f"solid time-step violation: dt_S = {dt_s:.3g} s > h / c_p = {limit:.3g} s "
                f"({nsub} sub-steps per step of {dt_s * nsub:.3g} s; solid_solver.substeps = "
                f"{self.cfg.solid_solver.substeps}) at step {self.steps}, t = {self.t:.6g} s")

    def _check_fluid_cfl(self, dt):
        """With a fixed time.dt the fluid Courant number dt U_max / h must stay <= 1."""
        if self.cfg.time.dt is None or not hasattr(self.fluid, "max_speed"):
            return
        u = self.fluid.max_speed()
        cr = dt * u / self.cfg.h
        if cr > 1.0:
            raise UnstableError(f"CFL violation: dt = {dt:.3g} s with U_max = {u:.3g} m/s gives Courant number "
                                f"{cr:.3g} > 1 (time.dt fixed) at step {self.steps}, t = {self.t:.6g} s")

    def _check_energy(self):
        """Runaway energy: kinetic + elastic energy beyond stability.energy_growth times the
        energy the scene started with (initial kinetic + elastic + the fluid's potential energy
        above its lowest particle)."""
        e = self._energy_now()
        if self._energy_budget is None:
            self._energy_budget = e["kinetic"] + e["elastic"] + e.get("potential", 0.0) + 1e-9
            return
        cur = e["kinetic"] + e["elastic"]
        if cur > self.cfg.stability.energy_growth * self._energy_budget:
            raise UnstableError(f"runaway energy: kinetic + elastic = {cur:.3g} J/m > "
                                f"{self.cfg.stability.energy_growth:g} x the initial budget {self._energy_budget:.3g} J/m "
                                f"at step {self.steps}, t = {self.t:.6g} s")

    def _energy_now(self):
        e = {"kinetic": 0.0, "elastic": 0.0, "potential": 0.0}
        if self.solid is not None:
            se = self.solid.energy()
            e["kinetic"] += se["kinetic"]
            e["elastic"] += se["elastic"]
        if self.fluid is not None:
            f = self.fluid.snapshot()["fluid"]
            m = self.fluid.rho * self.cfg.dx ** 2
            g = np.asarray(self.cfg.gravity, float)
            if self._y_ref is None:  # potential energy relative to the fluid's initial lowest point along g
                self._y_ref = (np.where(g > 0, f["x"].max(axis=0), f["x"].min(axis=0)) if len(f["x"])
                               else np.zeros(2))
            e["kinetic"] += 0.5 * m * float(np.sum(f["v"] ** 2))
            e["potential"] += float(np.sum(-m * (f["x"] - self._y_ref) @ g))
        return e

    def _particle_energy_reference(self):
        """(phi0, e0) for the particle-energy check, from the scene's initial state (so a resumed run
        has the same): phi0 the lowest potential -g . x of a fluid particle, e0 the largest specific
        energy 0.5 |v|^2 - g . x - phi0 of a fluid particle or 0.5 |v|^2 of a solid one. None
        without fluid or when e0 = 0 (no gravity, nothing moving: nothing to scale by)."""
        if self.fluid is None or self.fluid.n_fluid == 0 or self.cfg.stability.particle_energy == "off":
            return None
        f = self.fluid.snapshot()["fluid"]
        g = np.asarray(self.cfg.gravity, float)
        phi = -f["x"] @ g
        phi0 = float(phi.min())
        e0 = float(np.max(0.5 * np.sum(f["v"] ** 2, axis=1) + phi - phi0))
        if self.solid is not None:
            v = self.solid.snapshot()["v"]
            if len(v):
                e0 = max(e0, float(np.max(0.5 * np.sum(v ** 2, axis=1))))
        return (phi0, e0) if e0 > 0.0 else None

    def _check_particle_energy(self):
        """A fluid particle with more than particle_energy_factor times the start's largest specific
        mechanical energy: garbage that the whole-run energy check cannot see (one particle carries
        a negligible share of the total)."""
        st = self.cfg.stability
        if self._e_ref is None:
            return
        phi0, e0 = self._e_ref
        e = self.fluid.max_specific_energy(phi0)
        ratio = e / e0
        self.particle_energy_max_ratio = max(self.particle_energy_max_ratio, ratio)
        if ratio <= st.particle_energy_factor:
            return
        k, (x, y), speed = self.fluid.particle_with_energy(phi0, e)
        msg = (f"fluid particle {k} at ({x:.6g}, {y:.6g}) has a specific energy of {e:.3g} J/kg (speed {speed:.3g} m/s), "
               f"{ratio:.3g} x the largest at the start ({e0:.3g} J/kg; stability.particle_energy_factor = "
               f"{st.particle_energy_factor:g}) at step {self.steps}, t = {self.t:.6g} s")
        self._finding("particle_energy", msg)

    def _finding(self, check, msg):
        """What a warn | stop check found: stop raises; warn keeps the first message in `warnings` (and
        stderr) and counts the checks that found one (`<check>_checks`)."""
        if getattr(self.cfg.stability, check) == "stop":
            raise UnstableError(msg)
        n = getattr(self, f"{check}_checks")
        if n == 0:
            self.warnings.append(msg + f" (first found; stability.{check}: warn)")
            if not self.quiet:
                print(f"taichi-fsi: warning: {msg}", file=sys.stderr)
        setattr(self, f"{check}_checks", n + 1)

    def _check_health(self):
        for part in (self.fluid, self.solid):
            if part is None:
                continue
            msg = part.health()
            if msg:
                raise UnstableError(f"{msg} at step {self.steps}, t = {self.t:.6g} s")
        mode = self.cfg.stability.wall_penetration
        if self.fluid is not None and mode != "off":
            hit = self.fluid.wall_penetration()
            if hit is not None:
                k, (x, y) = hit
                self._finding("wall_penetration", f"fluid particle {k} at ({x:.6g}, {y:.6g}) is through a wall's "
                              f"first particle row at step {self.steps}, t = {self.t:.6g} s")
        if self.fluid is not None:
            self._check_particle_energy()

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
                self.step()
                self._probes.sample(self.t)
                self._output()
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

    def _start(self):
        cfg = self.cfg
        self._started = True
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            if self.raw is not None:
                import yaml
                io.atomic_write_text(self.out_dir / "scene.resolved.yaml",
                                     yaml.safe_dump(resolved_dict(cfg), sort_keys=False))
            if self.render_enabled:
                from .render import RunRenderer
                self.renderer = RunRenderer(cfg, self.out_dir)
        self._probes.sample(self.t)
        self._output(force=True)

    def _output(self, force=False):
        cfg = self.cfg
        if self.t + 1e-12 >= self._next_frame_t or force:
            self._last_good = (self.t, self.steps, self.particles())
            if self.renderer is not None:
                t0 = time.perf_counter()
                self.renderer.frame(self, self._frame_index)
                self.timers["render"] += time.perf_counter() - t0
            if self.out_dir is not None and cfg.output.states:
                io.write_npz(self.out_dir / "states" / f"{self._frame_index:05d}.npz",
                             io.flatten_state(self.particles(), self.t))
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
            "timers_s": dict(self.timers), "metrics": metrics,
            "warnings": list(self.warnings), "wall_penetration_checks": self.wall_penetration_checks,
            "particle_energy_checks": self.particle_energy_checks,
            "particle_energy_max_ratio": self.particle_energy_max_ratio,
        }

    def write_outputs(self, summary):
        cols, rows = self._probes.table()
        io.write_csv(self.out_dir / "probes.csv", cols, rows)
        if summary["status"] != "ok" and getattr(self, "_last_good", None) is not None:
            t, steps, parts = self._last_good
            state = io.flatten_state(parts, t)
            state["step"] = np.int64(steps)
            io.write_npz(self.out_dir / "last_good_state.npz", state)
            summary["last_good_state"] = {"file": "last_good_state.npz", "t": t, "step": steps}
        if self.renderer is not None:
            try:
                self.renderer.close(self, summary)
            except Exception as e:
                summary["warnings"].append(f"rendering: {type(e).__name__}: {e}")
        io.write_json(self.out_dir / "summary.json", summary)


CHECKPOINT = "checkpoint.npz"


def _solvers(sim):
    return [(name, part) for name, part in (("fluid", sim.fluid), ("solid", sim.solid)) if part is not None]


def save_checkpoint(sim, path):
    """Everything needed to continue the run as if unbroken: each solver's integrated state
    (``state_fields()``: Taichi fields, saved whole, in their current particle order, plus
    ``state_scalars()``), and the stepper's counters, probe rows and output schedule."""
    st = {"t": np.float64(sim.t), "steps": np.int64(sim.steps), "substeps": np.int64(sim.substeps_total),
          "frame_index": np.int64(sim._frame_index), "next_frame_t": np.float64(sim._next_frame_t),
          "probe_rows": np.asarray(sim._probes.rows, float).reshape(-1, len(sim._probes.columns)),
          "probe_next_t": np.float64(sim._probes._next_t),
          "pcg_iters": np.asarray(sim.pcg_iters, np.int64), "pcg_not_converged": np.int64(sim.pcg_not_converged),
          "warnings": np.asarray(sim.warnings, dtype=str), "wall_penetration_checks": np.int64(sim.wall_penetration_checks),
          "particle_energy_checks": np.int64(sim.particle_energy_checks),
          "particle_energy_max_ratio": np.float64(sim.particle_energy_max_ratio),
          # the runaway-energy check's budget, set at its first check (a resumed run must not re-set it)
          "energy_budget": np.float64(np.nan if sim._energy_budget is None else sim._energy_budget),
          "y_ref": np.asarray(np.full(2, np.nan) if sim._y_ref is None else sim._y_ref, float),
          "wall_time": np.float64(sim.wall_time)}
    for name, part in _solvers(sim):
        for k, f in part.state_fields().items():
            st[f"{name}/{k}"] = f.to_numpy()
        for k, v in getattr(part, "state_scalars", lambda: {})().items():
            st[f"{name}/scalar/{k}"] = np.asarray(v)
    io.write_npz(path, st)


def load_checkpoint(sim, path):
    d = np.load(path)
    sim.t = float(d["t"])
    sim.steps = int(d["steps"])
    sim.substeps_total = int(d["substeps"])
    sim._frame_index = int(d["frame_index"])
    sim._next_frame_t = float(d["next_frame_t"])
    sim._probes.rows = [list(r) for r in d["probe_rows"]]
    sim._probes._next_t = float(d["probe_next_t"])
    sim.pcg_iters = list(d["pcg_iters"])
    sim.pcg_not_converged = int(d["pcg_not_converged"])
    if "warnings" in d.files:  # checkpoints from before the wall-penetration check have none
        sim.warnings = [str(w) for w in d["warnings"]]
        sim.wall_penetration_checks = int(d["wall_penetration_checks"])
    if "energy_budget" in d.files:  # checkpoints from before session 8 have none (the budget was then re-set)
        sim.particle_energy_checks = int(d["particle_energy_checks"])
        sim.particle_energy_max_ratio = float(d["particle_energy_max_ratio"])
        b = float(d["energy_budget"])
        sim._energy_budget = None if np.isnan(b) else b
        y = np.asarray(d["y_ref"], float)
        sim._y_ref = None if np.isnan(y).any() else y
    sim.wall_time = float(d["wall_time"])
    for name, part in _solvers(sim):
        for k, f in part.state_fields().items():
            f.from_numpy(d[f"{name}/{k}"])
        sc = {k.split("/", 2)[2]: d[k][()] for k in d.files if k.startswith(f"{name}/scalar/")}
        if sc:
            part.load_state_scalars(sc)
    sim._started = True
    sim._resumed = True
