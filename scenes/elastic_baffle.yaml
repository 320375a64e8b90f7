# Dam break on an elastic obstacle: Walhorn et al. 2005, Idelsohn et al. 2008 (paper Fig. 10-12).
# Closed tank 0.584 m square; water column 0.146 m wide x 0.292 m high against the left wall, released from
# hydrostatic rest; obstacle 0.012 m wide x 0.08 m high (faces at x = 0.286, 0.298) clamped in the floor.
# The paper's dx = 2.4 mm: `--set resolution.dx=0.0024`.
name: elastic_baffle
benchmark: elastic_baffle
domain: {min: [-0.02, -0.03], max: [0.604, 0.604]}
resolution: {dx: 0.003, solid_dx: 0.0015, playground_dx: 0.006, playground_solid_dx: 0.003}   # the obstacle 8 particles thick (docs/METHOD.md 7.6)
time: {end: 0.5}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.146, 0.292]}}, density: 1000, dynamic_viscosity: 1.0e-3}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.584, 0.584]}}, open_top: false}
solids:
  baffle:
    shape: {box: {min: [0.286, 0.0], max: [0.298, 0.08]}}
    clamp: {box: {min: [0.286, -0.0096], max: [0.298, 0.0]}}
    clamp_condition: mirror          # U = 0 on the floor face itself (docs/METHOD.md 7.6)
    material: {density: 2500, youngs_modulus: 1.0e6, poisson: 0.0}
probes:
  baffle_tip: {kind: solid_point, body: baffle, at: [0.286, 0.08]}   # the top upstream corner
output:
  every: 0.01
  field: pressure
  snapshots: [0.1, 0.2, 0.3, 0.4]
