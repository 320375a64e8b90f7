# Dam break through an elastic gate: Antoci, Gallati & Sibilla 2007 (paper Fig. 6-9).
# Water 0.1 m wide x 0.14 m high at rest against a rubber gate (0.079 m high x 0.005 m thick),
# clamped along its top inside a rigid wall that continues above the water level; the free end
# stands on the floor. Tank 0.8 m long from the left wall (spray from under the gate reaches the
# far wall of a 0.6 m tank at 0.34 s and escaped through its corner); the flow leaves through the
# opening under the gate. Default dx = 2 mm (the 10-minute budget on 2 cores); the paper's 1 mm is
# `--set resolution.dx=0.001` (about 2 s per step there: hours).
name: dam_break_elastic_gate
benchmark: elastic_gate
domain: {min: [-0.02, -0.02], max: [0.82, 0.60]}   # room above the tank for the spray
resolution: {dx: 0.002}
# the gate is 2 particles thick here: too soft (its columns come apart as it bends, ~3 % stretch at a 40 mm
# opening); with resolution.solid_dx=0.00125 (4 particles) it bends like the beam and opens 38.6 mm, under
# the 15 % bound (docs/fluid.md, session 11). The solid costs 16-45 s of the run either way.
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
    # mass: shape (the default): the 2 x 39 particles of the 2 mm lattice cover 4 x 78 mm of the 5 x 79 mm gate
    # and carry its full mass (each 1.266 x 1100 kg/m^3 x solid_dx^2); with the lattice's 79 % the gate peaked at
    # 0.103 s and closed early
fluid_solver:
  pcg: {tol: 1.0e-4, max_iter: 500}
  # Skillen's row blend: with the gate's real mass (solids.gate.mass: shape, the default) and the scale blend
  # the run blew up at 0.153 s (a water pocket under the closing gate at +108 / -34 / +688 kPa on
  # successive steps); with row it holds (docs/fluid.md, session 9)
  free_surface: {blend: row}
coupling: {relaxation: 0.03}         # added mass near the free end needs omega < 2 / (1 + m_a/m_s): 0.1 failed at 0.047 s, 0.05 at 0.048 s
probes:
  gate_tip: {kind: solid_point, body: gate, at: [0.105, 0.0]}
output:
  every: 0.01
  field: pressure
  snapshots: [0.04, 0.08, 0.12, 0.14, 0.16, 0.2, 0.24, 0.28, 0.32, 0.36, 0.4]
