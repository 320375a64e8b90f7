# The Lobovsky et al. 2014 dam break of scenes/dam_break_lobovsky.yaml (column 0.6 m x H = 0.3 m, tank 1.61 m,
# sensors on the right wall at y = 3, 15, 30, 80 mm) released by a lifted gate: a wall block 3 dx thick against
# the column's face, lifted by the law of scenes/dam_break_gate.yaml (Sun et al. 2019, as TrixiParticles'
# dam_break_gate_2d uses it; taichi_fsi/reference/dam_break_2d/sun2019_gate_lift_via_trixiparticles.csv). It
# clears H at t = 0.076 s, inside Lauber & Hager's sqrt(2 H / g) = 0.247 s for an instantaneous release.
name: dam_break_lobovsky_gate
benchmark: dam_break_lobovsky
domain: {min: [-0.05, -0.05], max: [1.66, 1.25]}
resolution: {dx: 0.01}               # H / 30: 60 x 30 fluid particles
time: {end: 1.1}          # t sqrt(g/H) up to 6.3
fluids:
  water:
    shape: {box: {min: [0.0, 0.0], max: [0.6, 0.3]}}
    density: 1000.0
    dynamic_viscosity: 1.0e-3
walls:
  tank:
    shape: {box_outline: {min: [0.0, 0.0], max: [1.61, 1.2]}}    # closed lid at 4 H: the run-up jet stays in
    open_top: false
  gate:
    shape: {box: {min: [0.6, 0.0], max: [0.63, 0.35]}}
    motion:
      table:
        t: [0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04, 0.045, 0.05, 0.055, 0.06, 0.065, 0.07, 0.075, 0.08, 0.085, 0.09, 0.095, 0.1, 0.105]
        velocity: [[0.0, 0.14630], [0.0, 0.84797], [0.0, 1.50687], [0.0, 2.12300], [0.0, 2.69636], [0.0, 3.22696], [0.0, 3.71479], [0.0, 4.15985], [0.0, 4.56215], [0.0, 4.92168], [0.0, 5.23844], [0.0, 5.51243], [0.0, 5.74366], [0.0, 5.93212], [0.0, 6.07781], [0.0, 6.18073], [0.0, 6.24089], [0.0, 6.25828], [0.0, 6.23291], [0.0, 6.16476], [0.0, 6.05385], [0.0, 0.00000]]
probes:
  front: {kind: fluid_front, body: water}
  p1: {kind: pressure, at: [1.61, 0.003]}
  p2: {kind: pressure, at: [1.61, 0.015]}
  p3: {kind: pressure, at: [1.61, 0.030]}
  p4: {kind: pressure, at: [1.61, 0.080]}
  # wave gauges of Lobovsky's Fig. 16 (x from the left wall; heights above the floor)
  H1: {kind: water_level, at: [0.3, 0.0]}
  H2: {kind: water_level, at: [0.865, 0.0]}
  H3: {kind: water_level, at: [1.114, 0.0]}
  H4: {kind: water_level, at: [1.3625, 0.0]}
output: {every: 0.02, frames: false, video: false, snapshots: [0.5, 0.8]}
