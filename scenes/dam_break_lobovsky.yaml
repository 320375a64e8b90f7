# Dam break with wall pressure sensors (Lobovsky et al. 2014): column 0.6 m x H = 0.3 m in a tank
# 1.61 m long; sensors on the right wall at y = 3, 15, 30, 80 mm. p/(rho g H) vs t sqrt(g/H).
name: dam_break_lobovsky
benchmark: dam_break_lobovsky
domain: {min: [-0.05, -0.05], max: [1.66, 1.25]}
resolution: {dx: 0.0066667, playground_dx: 0.015}          # H / 45: 90 x 45 fluid particles (impact and noise: docs/METHOD.md 7.5)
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
