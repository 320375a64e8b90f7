"""The time-step rules (one place): the fluid step's limits and the solid's sub-steps per outer step.

Used by the stepper (`Simulation.step`), by `taichi-fsi check` (`Simulation`-free estimates) and by
the playground, so that what a scene prints before it runs is what it runs with.

Fluid (METHOD.md 2):  dt_F = min(cfl h / max(u, u_floor),  force_cfl sqrt(h / a),  viscous_cfl h^2 / nu,  dt_max)
with u the largest fluid speed of the last step, a its largest |u^{n+1} - u^n| / dt, nu the kinematic
viscosity plus the largest eddy viscosity, u_floor the free-fall speed sqrt(2 g H) of the tallest
fluid block (1 mm/s without gravity), so that the first step from rest is not unbounded.

Solid (METHOD.md 4):  n_sub = ceil(dt_outer / dt_S) (``solid_solver.substeps: auto``), 100 (``paper``:
dt_S = 0.01 dt_F, as the paper) or a fixed N; dt_S = dt_safety h_S / c_p is the solver's stable step.
"""
import math


def free_fall_speed(cfg) -> float:
    """sqrt(2 g H) of the tallest fluid block (1e-3 m/s without gravity): the speed floor of dt_F."""
    g = math.hypot(*cfg.gravity)
    height = max(b.shape.box.max[1] - b.shape.box.min[1] for b in cfg.fluids.values())
    return math.sqrt(2.0 * g * height) if g > 0 else 1e-3


def fluid_dt(time_cfg, h: float, u: float, a: float, nu: float) -> float:
    """The fluid step's limit from the CFL, force and viscous conditions and time.dt_max.

    u: largest fluid speed (already floored by the caller with free_fall_speed); a: largest
    acceleration of the last step (0: none yet); nu: kinematic viscosity, eddy viscosity included."""
    dt = time_cfg.cfl * h / u
    if time_cfg.force_cfl > 0 and a > 0:
        dt = min(dt, time_cfg.force_cfl * math.sqrt(h / a))
    if nu > 0:
        dt = min(dt, time_cfg.viscous_cfl * h ** 2 / nu)
    if time_cfg.dt_max is not None:
        dt = min(dt, time_cfg.dt_max)
    return dt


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
