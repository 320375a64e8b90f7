# Speed comparison only: the geometry of SPlisHSPlasH 2.19's shipped 2D dam break (DFSPH): a 1.48 m square
# column, 74 x 74 = 5,476 particles at 0.02 m, in a 4 m box. No reference data.
# `taichi-fsi bench --scene dam_break_dfsph`.
name: dam_break_dfsph
domain: {min: [-0.1, -0.1], max: [4.1, 4.1]}
resolution: {dx: 0.02, playground_dx: 0.03}
time: {end: 0.5}
fluids:
  water:
    shape: {box: {min: [0.0, 0.0], max: [1.48, 1.48]}}
    density: 1000.0
    dynamic_viscosity: 1.0e-3
walls:
  tank:
    shape: {box_outline: {min: [0.0, 0.0], max: [4.0, 4.0]}}
    open_top: false
probes:
  front: {kind: fluid_front, body: water}
output: {every: 0.02, frames: false, video: false}
