"""Probes: named point measurements sampled after every outer step into probes.csv.

Kinds (config.PROBE_KINDS):
- ``solid_point``: the displacement of the material point ``at`` (reference configuration), carried
  from the particle nearest it by its deformation gradient (``SolidSolver.point_displacements``);
  columns ``<name>_ux``, ``<name>_uy``.
- ``fluid_front``: largest x of the fluid (of ``body`` if given); column ``<name>``.
- ``pressure``: kernel-interpolated fluid pressure at ``at``; column ``<name>``. ``method: shepard``
  (Shepard-normalised over fluid and in-solve boundary particles) or ``wall_extrapolated`` (fluid
  particles only, carried hydrostatically to the point: a sensor on a wall face), see
  ``FluidSolver.pressure_at``.
- ``fluid_max_speed``: the largest fluid particle speed of the last step; column ``<name>``.
- ``water_level``: a wave gauge, the height above ``at[1]`` of the water column standing at
  x = ``at[0]`` (``FluidSolver.water_level``); column ``<name>``.
- ``fluid_force``: the fluid's net pressure load on the solid body ``body`` (``SolidSolver.fluid_force``:
  the relaxed eq. [47] load its particles carry over the solid sub-steps), N per m of depth; columns
  ``<name>_fx``, ``<name>_fy``.

Probes read from the solvers' query methods only; they never reach into kernels.
"""
import numpy as np


class ProbeSet:
    def __init__(self, cfg, sim):
        self.cfg = cfg
        self.sim = sim
        self.columns = ["t"]
        self.rows = []
        self._solid = []  # (name, particle index, material point)
        self._front = []  # (name, block or None)
        self._pressure = []  # (name, point)
        self._speed = []  # names
        self._level = []  # (name, (x, base))
        self._force = []  # (name, solid block)
        for name, p in cfg.probes.items():
            if p.kind == "solid_point":
                self._solid.append((name, sim.solid.nearest_particle(p.body, p.at), p.at))
            elif p.kind == "fluid_front":
                self._front.append((name, p.body))
            elif p.kind == "pressure":
                self._pressure.append((name, p.at, p.method))
            elif p.kind == "fluid_max_speed":
                self._speed.append(name)
            elif p.kind == "water_level":
                self._level.append((name, p.at))
            elif p.kind == "fluid_force":
                self._force.append((name, p.body))
        # the columns in the order sample() appends the values: by kind, then as the scene lists them
        # (named in the scene's order, a pressure probe listed before a solid point would get the solid
        # point's column name)
        for name, _, _ in self._solid:
            self.columns += [f"{name}_ux", f"{name}_uy"]
        self.columns += [name for name, _ in self._front]
        self.columns += [name for name, _, _ in self._pressure]
        self.columns += list(self._speed)
        self.columns += [name for name, _ in self._level]
        for name, _ in self._force:
            self.columns += [f"{name}_fx", f"{name}_fy"]
        every = cfg.output.probe_every
        self._every = every
        self._next_t = 0.0
        self._solid_slot = sim.solid.add_points([i for _, i, _ in self._solid], [a for _, _, a in self._solid]) \
            if self._solid else None
        self._points = np.array([a for _, a, _ in self._pressure], float).reshape(-1, 2)
        self._methods = [m for _, _, m in self._pressure]

    def sample(self, t, force=False):
        if self._every is not None and not force and t + 1e-12 < self._next_t:
            return
        if self._every is not None:
            self._next_t = (np.floor(t / self._every + 1e-9) + 1) * self._every
        row = [t]
        if self._solid_slot is not None:
            row += list(self.sim.solid.point_displacements(self._solid_slot).reshape(-1))
        for _, block in self._front:
            row.append(self.sim.fluid.query.front(block))
        if len(self._points):
            row += list(self.sim.fluid.query.pressure_at(self._points, self._methods))
        row += [self.sim.fluid.u_max for _ in self._speed]
        if self._level:
            row += list(self.sim.fluid.query.water_level([a for _, a in self._level]))
        if self._force:
            row += list(self.sim.solid.fluid_force([b for _, b in self._force]).reshape(-1))
        self.rows.append(row)

    def table(self):
        return self.columns, self.rows

    def arrays(self):
        a = np.asarray(self.rows, float).reshape(-1, len(self.columns))
        return {c: a[:, i] for i, c in enumerate(self.columns)}
