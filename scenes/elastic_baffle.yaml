# Dam break on an elastic obstacle: Walhorn et al. 2005, Idelsohn et al. 2008 (paper Fig. 10-12).
# Closed tank 0.584 m square; water column 0.146 m wide x 0.292 m high against the left wall,
# released from hydrostatic rest; elastic obstacle b = 0.012 m wide x 0.08 m high (faces at
# x = 0.286 and 0.298) clamped in the floor. Default: water dx = 3 mm, obstacle solid_dx = 1.5 mm
# (8 particles through it); the paper's dx = 2.4 mm is `--set resolution.dx=0.0024` (2-3 times longer).
# With the obstacle on the water's 3 mm lattice (4 particles through it) it bends 14 % more than the
# clamped beam under a uniform load (1.5 mm: 1.3 % less; docs/fluid.md, session 5), and its first peak
# read 48.8-50.7 mm over four runs (session 9), at or over the published spread's top (41-49.1 mm at
# 0.22-0.26 s); at 1.5 mm 43.9 mm (this scene), 42.4 and 45.2 mm from two starts 0.001 dx off the lattice, and a
# third start unstable at 0.153 s (water packed into the obstacle's upstream foot; docs/fluid.md session 10).
name: elastic_baffle
benchmark: elastic_baffle
domain: {min: [-0.02, -0.03], max: [0.604, 0.604]}
resolution: {dx: 0.003, solid_dx: 0.0015}   # the solid at half the water's spacing (above)
time: {end: 0.5, cfl: 0.2}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.146, 0.292]}}, density: 1000, dynamic_viscosity: 1.0e-3}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.584, 0.584]}}, open_top: false}
solids:
  baffle:
    shape: {box: {min: [0.286, 0.0], max: [0.298, 0.08]}}
    clamp: {box: {min: [0.286, -0.0096], max: [0.298, 0.0]}}
    # U = 0 on the floor face itself (as the plate scene): alone under a uniform load the obstacle bends
    # 14 % more than the clamped beam at 3 mm (fixed: 26 %), and with water the fixed clamp (METHOD.md 4)
    # let it swing 27 mm upstream at 0.14-0.2 s (docs/fluid.md, session 5)
    clamp_condition: mirror
    material: {density: 2500, youngs_modulus: 1.0e6, poisson: 0.0}
fluid_solver:
  pcg: {tol: 1.0e-4, max_iter: 500}
probes:
  baffle_tip: {kind: solid_point, body: baffle, at: [0.286, 0.08]}
output:
  every: 0.01
  field: pressure
  snapshots: [0.1, 0.2, 0.3, 0.4]
