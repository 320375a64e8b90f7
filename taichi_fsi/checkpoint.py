"""Checkpoints: RUN_DIR/checkpoint.npz holds everything a run needs to continue as if unbroken
(``Simulation.run(checkpoint_every=...)`` writes it, ``Simulation.resume`` reads it).

Keys: the stepper's counters (``t``, ``steps``, ``substeps``, ``frame_index``, ``next_frame_t``,
``wall_time``), the probe rows (``probe_rows``, ``probe_next_t``), the PCG record (``pcg_iters``,
``pcg_not_converged``), the time-step record (``dt_limit_names``, ``dt_limit_steps``: the fluid steps
each limit set), the stability checks' state (``warnings``, ``wall_penetration_checks``,
``particle_energy_checks``, ``particle_energy_max_ratio``, ``energy_budget``, ``y_ref``; NaN for an
unset budget or reference), the outflow's record (``particles_removed``, ``first_removal``: t, step,
x, y, particle, all NaN before the first), and each solver's integrated state: ``<solver>/<field>``
for its ``state_fields()`` (Taichi fields, saved whole, in their current particle order) and
``<solver>/scalar/<name>`` for its ``state_scalars()``, with <solver> ``fluid`` or ``solid``.
"""
import numpy as np

from . import output as io

CHECKPOINT = "checkpoint.npz"
REMOVAL_KEYS = ("t", "step", "x", "y", "particle")  # Simulation.first_removal


def _solvers(sim):
    return [(name, part) for name, part in (("fluid", sim.fluid), ("solid", sim.solid)) if part is not None]


def save_checkpoint(sim, path):
    """Everything needed to continue the run as if unbroken: each solver's integrated state
    (``state_fields()``: Taichi fields, saved whole, in their current particle order, plus
    ``state_scalars()``), the stepper's counters, probe rows and output schedule, and the stability
    checks' state."""
    mon = sim.stability
    st = {"t": np.float64(sim.t), "steps": np.int64(sim.steps), "substeps": np.int64(sim.substeps_total),
          "frame_index": np.int64(sim._frame_index), "next_frame_t": np.float64(sim._next_frame_t),
          "probe_rows": np.asarray(sim._probes.rows, float).reshape(-1, len(sim._probes.columns)),
          "probe_next_t": np.float64(sim._probes._next_t),
          "pcg_iters": np.asarray(sim.pcg_iters, np.int64), "pcg_not_converged": np.int64(sim.pcg_not_converged),
          "dt_limit_names": np.asarray(list(sim.dt_limit_steps), dtype=str),
          "dt_limit_steps": np.asarray(list(sim.dt_limit_steps.values()), np.int64),
          "warnings": np.asarray(mon.warnings, dtype=str), "wall_penetration_checks": np.int64(mon.wall_penetration_checks),
          "particle_energy_checks": np.int64(mon.particle_energy_checks),
          "particle_energy_max_ratio": np.float64(mon.particle_energy_max_ratio),
          # the runaway-energy check's budget, set at its first check (a resumed run must not re-set it)
          "energy_budget": np.float64(np.nan if mon.energy_budget is None else mon.energy_budget),
          "y_ref": np.asarray(np.full(2, np.nan) if mon.y_ref is None else mon.y_ref, float),
          "wall_time": np.float64(sim.wall_time),
          "particles_removed": np.int64(sim.particles_removed),
          "first_removal": np.asarray([np.nan] * 5 if sim.first_removal is None else
                                      [sim.first_removal[k] for k in REMOVAL_KEYS], float)}
    for name, part in _solvers(sim):
        for k, f in part.state_fields().items():
            st[f"{name}/{k}"] = f.to_numpy()
        for k, v in part.state_scalars().items():
            st[f"{name}/scalar/{k}"] = np.asarray(v)
    io.write_npz(path, st)


def load_checkpoint(sim, path):
    """Restore a Simulation built from the run's scene to the state ``save_checkpoint`` wrote."""
    d = np.load(path)
    mon = sim.stability
    sim.t = float(d["t"])
    sim.steps = int(d["steps"])
    sim.substeps_total = int(d["substeps"])
    sim._frame_index = int(d["frame_index"])
    sim._next_frame_t = float(d["next_frame_t"])
    sim._probes.rows = [list(r) for r in d["probe_rows"]]
    sim._probes._next_t = float(d["probe_next_t"])
    sim.pcg_iters = list(d["pcg_iters"])
    sim.pcg_not_converged = int(d["pcg_not_converged"])
    if "dt_limit_names" in d.files:  # a checkpoint without the record: counted from the resume on
        sim.dt_limit_steps = {str(k): int(v) for k, v in zip(d["dt_limit_names"], d["dt_limit_steps"])}
    if "warnings" in d.files:  # a checkpoint without the wall-penetration check's keys: none found
        mon.warnings = [str(w) for w in d["warnings"]]
        mon.wall_penetration_checks = int(d["wall_penetration_checks"])
    if "energy_budget" in d.files:  # without the energy checks' keys the budget is set at the next check
        mon.particle_energy_checks = int(d["particle_energy_checks"])
        mon.particle_energy_max_ratio = float(d["particle_energy_max_ratio"])
        b = float(d["energy_budget"])
        mon.energy_budget = None if np.isnan(b) else b
        y = np.asarray(d["y_ref"], float)
        mon.y_ref = None if np.isnan(y).any() else y
    sim.wall_time = float(d["wall_time"])
    if "particles_removed" in d.files:  # a checkpoint without them: nothing had left the domain
        sim.particles_removed = int(d["particles_removed"])
        fr = np.asarray(d["first_removal"], float)
        sim.first_removal = None if np.isnan(fr).any() else {
            k: (int(v) if k in ("step", "particle") else float(v)) for k, v in zip(REMOVAL_KEYS, fr)}
    for name, part in _solvers(sim):
        for k, f in part.state_fields().items():
            f.from_numpy(d[f"{name}/{k}"])
        sc = {k.split("/", 2)[2]: d[k][()] for k in d.files if k.startswith(f"{name}/scalar/")}
        if sc:
            part.load_state_scalars(sc)
    sim._started = True
    sim._resumed = True
