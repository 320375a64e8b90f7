# Dam break through an elastic gate: Antoci, Gallati & Sibilla 2007 (paper Fig. 6-9).
# Water 0.1 m wide x 0.14 m high at rest against a rubber gate (0.079 m high x 0.005 m thick),
# clamped along its top inside a rigid wall that continues above the water level; the free end
# stands on the floor. Tank 0.8 m long from the left wall (spray from under the gate reaches the
# far wall of a 0.6 m tank at 0.34 s and escaped through its corner); the flow leaves through the
# opening under the gate. Default dx = 2 mm (the 10-minute budget on 2 cores); the paper's 1 mm is
# `--set "resolution={dx: 0.001}"` (water and gate at 1 mm; about 2 s per step there: hours).
name: dam_break_elastic_gate
benchmark: elastic_gate
domain: {min: [-0.02, -0.02], max: [0.82, 0.60]}   # room above the tank for the spray
# the gate on a 1.25 mm lattice, 4 particles through its 5 mm: on the water's 2 mm lattice (2 particles, the
# scene until session 11) its columns came apart as it bent (~3 % stretch at a 40 mm opening, its tip rising
# less than an inextensible gate can) and it opened 43.5 mm; with 4 (or 5) particles it bends like the beam
# and opens 38.6 mm (38.2), under #6's 15 % (docs/fluid.md, session 11). The solid costs ~30 s of the run.
resolution: {dx: 0.002, solid_dx: 0.00125}
time: {end: 0.4, cfl: 0.2}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.1, 0.14]}}, density: 1000, dynamic_viscosity: 1.0e-3}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.8, 0.2]}}, open_top: true}
  holder: {shape: {box: {min: [0.1, 0.079], max: [0.105, 0.2]}}}
solids:
  gate:
    shape: {box: {min: [0.1, 0.0], max: [0.105, 0.079]}}
    clamp: {box: {min: [0.1, 0.079], max: [0.105, 0.085]}}
    material: {density: 1100, youngs_modulus: 12.0e6, poisson: 0.4}
    # each body's particles carry its box's mass: the 4 x 63 particles of the 1.25 mm lattice cover 5 x 78.75 mm of the 5 x 79 mm
    # gate and carry its full mass (each 1.003 x 1100 kg/m^3 x solid_dx^2; on the 2 mm lattice 2 x 39 particles,
    # 1.266 x: with that lattice's 79 % the gate peaked at 0.103 s and closed early)
fluid_solver:
  # two_level: Jacobi plus an exact coarse solve on the grid's cells (taichi_fsi/coarse.py), 6-9x fewer iterations than METHOD.md's Jacobi baseline (docs/fluid.md, session 13)
  pcg: {tol: 1.0e-4, max_iter: 500, preconditioner: two_level}
  # Skillen's row blend: with the gate's real mass (its box's, shared by its particles) and the scale blend
  # the run blew up at 0.153 s (a water pocket under the closing gate at +108 / -34 / +688 kPa on
  # successive steps); with row it holds (docs/fluid.md, session 9)
  free_surface: {blend: row}
# the gate's particles move with the pressure's change inside the solve (the added mass is in the PPE), so the load
# goes unrelaxed. With the prescribed solid (METHOD.md 5, the scenes until session 11) the added mass near the free
# end needs the load relaxed: omega 0.1 failed at 0.047 s, 0.05 at 0.048 s, 0.03 ran (38.6 mm) but failed at step 11
# at the 1.5 mm water spacing, where this runs (39.6 mm); docs/fluid.md, session 12
coupling: {ppe_solid: mobile, relaxation: 1.0}
probes:
  gate_tip: {kind: solid_point, body: gate, at: [0.105, 0.0]}
output:
  every: 0.01
  field: pressure
  snapshots: [0.04, 0.08, 0.12, 0.14, 0.16, 0.2, 0.24, 0.28, 0.32, 0.36, 0.4]
