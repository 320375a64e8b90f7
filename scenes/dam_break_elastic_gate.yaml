# Dam break through an elastic gate: Antoci, Gallati & Sibilla 2007 (paper Fig. 6-9).
# Water 0.1 m wide x 0.14 m high at rest against a rubber gate 0.079 m high x 0.005 m thick, clamped along its top
# inside a rigid holder wall; the free end stands on the floor. The paper's 1 mm: `--set "resolution={dx: 0.001}"`.
name: dam_break_elastic_gate
benchmark: elastic_gate
domain: {min: [-0.02, -0.02], max: [0.82, 0.60]}   # room above the tank for the spray
resolution: {dx: 0.002, solid_dx: 0.00125, playground_dx: 0.005, playground_solid_dx: 0.0025}   # the gate 4 particles thick (docs/METHOD.md 7.6)
time: {end: 0.4}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.1, 0.14]}}, density: 1000, dynamic_viscosity: 1.0e-3}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.8, 0.2]}}, open_top: true}   # 0.8 m long: the spray stays in
  holder: {shape: {box: {min: [0.1, 0.079], max: [0.105, 0.2]}}}
solids:
  gate:
    shape: {box: {min: [0.1, 0.0], max: [0.105, 0.079]}}
    clamp: {box: {min: [0.1, 0.079], max: [0.105, 0.085]}}
    material: {density: 1100, youngs_modulus: 12.0e6, poisson: 0.4}   # the particles carry the box's full mass
probes:
  gate_tip: {kind: solid_point, body: gate, at: [0.105, 0.0]}   # the free end's downstream corner
output:
  every: 0.01
  field: pressure
  snapshots: [0.04, 0.08, 0.12, 0.14, 0.16, 0.2, 0.24, 0.28, 0.32, 0.36, 0.4]
