"""The time-step rules (one place): the fluid step's limits, the solid's stable step and sub-steps, and
the outer step a run takes.

Used by the stepper (`Simulation.step`), the solvers (`FluidSolver.dt_limits`, `SolidSolver.stable_dt`), by
`taichi-fsi check` (`Simulation`-free estimates) and by the playground, so that what a scene prints
before it runs is what it runs with.

Fluid (METHOD.md 2):  dt_F = min(cfl h / max(u, u_floor),  force_cfl sqrt(h / a),  viscous_cfl h^2 / nu,  dt_max)
with u the largest fluid speed of the last step, a its largest |u^{n+1} - u^n| / dt, nu the kinematic
viscosity plus the largest eddy viscosity, u_floor the larger of the free-fall speed sqrt(2 g H) of the
tallest fluid block (1 mm/s without gravity), so that the first step from rest is not unbounded, and the
moving walls' peak speed from the step's start t to time.end (``walls.<name>.motion``), so that no wall
particle crosses more than cfl h in a step (a gate lifted fast and then stopped limits the steps only
while it moves). A fixed
``time.dt`` replaces dt_F; either way the steps are shortened to land on ``time.end`` in equal steps.

Solid (METHOD.md 4):  n_sub = ceil(dt_outer / dt_S) (``solid_solver.substeps: auto``), 100 (``paper``:
dt_S = 0.01 dt_F, as the paper) or a fixed N; dt_S = dt_safety h_S / c_p is the solver's stable step,
c_p the plane-strain P-wave speed of the stiffest body at its particle density.
"""
import math


def free_fall_speed(cfg) -> float:
    """sqrt(2 g H) of the tallest fluid block (1e-3 m/s without gravity): the speed floor of dt_F."""
    g = math.hypot(*cfg.gravity)
    height = max(b.shape.bounds().max[1] - b.shape.bounds().min[1] for b in cfg.fluids.values())
    return math.sqrt(2.0 * g * height) if g > 0 else 1e-3


def speed_floor(cfg, walls=None, t: float = 0.0) -> float:
    """u_floor of dt_F at time t: the free-fall speed, or the moving walls' peak speed over [t, time.end]
    where that is larger. walls: ``taichi_fsi.motion.PeakSpeed`` of the scene (None: made here)."""
    if walls is None:
        from .motion import PeakSpeed, wall_points  # reads the wall layout: imported where it is used
        walls = PeakSpeed(wall_points(cfg), cfg.time.end)
    return max(free_fall_speed(cfg), walls(t))


def fluid_dt_limits(time_cfg, h: float, u: float, a: float, nu: float) -> dict:
    """Each limit of the fluid step that applies: cfl, force (force_cfl > 0 and a > 0), viscous (nu > 0),
    dt_max (time.dt_max set); the step's limit is their minimum (``Simulation.step``).

    u: largest fluid speed (already floored by the caller with speed_floor); a: largest acceleration of
    the last step (0: none yet); nu: kinematic viscosity, eddy viscosity included."""
    lim = {"cfl": time_cfg.cfl * h / u}
    if time_cfg.force_cfl > 0 and a > 0:
        lim["force"] = time_cfg.force_cfl * math.sqrt(h / a)
    if nu > 0:
        lim["viscous"] = time_cfg.viscous_cfl * h ** 2 / nu
    if time_cfg.dt_max is not None:
        lim["dt_max"] = time_cfg.dt_max
    return lim


def solid_p_wave_speed(cfg) -> float:
    """c_p: the plane-strain P-wave speed of the stiffest solid body at its particle density."""
    return max(s.material.p_wave_speed_at(s.particle_density(cfg.solid_dx)) for s in cfg.solids.values())


def solid_stable_dt(cfg, c_p: float) -> float:
    """dt_S = dt_safety h_S / c_p, the solid's stable central-difference step."""
    return cfg.solid_solver.dt_safety * float(cfg.solid_h) / c_p


def solid_substeps(cfg, dt_outer: float, dt_solid_stable: float) -> int:
    """Solid sub-steps per outer step of dt_outer (solid_solver.substeps: auto | paper | N)."""
    mode = cfg.solid_solver.substeps
    if mode == "auto":
        return max(1, int(math.ceil(dt_outer / dt_solid_stable - 1e-9)))
    if mode == "paper":
        return 100
    return int(mode)


def solid_outer_step(cfg) -> float:
    """Outer step of a solid-only scene: time.dt, else output.probe_every, else output.every / 20."""
    if cfg.time.dt is not None:
        return cfg.time.dt
    return cfg.output.probe_every or cfg.output.every / 20.0


def outer_step(cfg, remaining: float, fluid_dt_limit=None, solid_dt_stable=None):
    """(dt, n_sub) of the next outer step with `remaining` simulated seconds to time.end.

    A fluid scene steps time.dt if set, else fluid_dt_limit (the smallest of ``FluidSolver.dt_limits()``),
    landing on time.end in equal steps: dt = remaining / ceil(remaining / dt), so the step never jumps near the
    end (a short last step spikes the pressure: the projection carries the last step's residual
    divergence, scaled by rho / dt). A solid-only scene steps ``solid_outer_step``, cut at time.end,
    with the sub-steps of the full step. n_sub: solid steps of dt / n_sub (solid_dt_stable:
    ``SolidSolver.stable_dt()``; 0 without a solid)."""
    if cfg.has_fluid:
        dt = cfg.time.dt if cfg.time.dt is not None else fluid_dt_limit
        if remaining > 1e-12:
            dt = remaining / math.ceil(remaining / dt - 1e-9)
        return dt, (solid_substeps(cfg, dt, solid_dt_stable) if cfg.has_solid else 0)
    dt = solid_outer_step(cfg)
    nsub = solid_substeps(cfg, dt, solid_dt_stable)
    return (min(dt, remaining) if remaining > 1e-12 else dt), nsub
