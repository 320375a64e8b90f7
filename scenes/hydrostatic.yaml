# Still water in a tank (METHOD.md 2: the test of the wall treatment). 0.5 m wide, 0.3 m deep.
# After 2 s the bottom pressure should be rho g depth within 2 %, the water still and flat.
name: hydrostatic
benchmark: hydrostatic
domain: {min: [-0.1, -0.1], max: [0.6, 0.5]}
resolution: {dx: 0.01, playground_dx: 0.025}               # 50 x 30 fluid particles
time: {end: 2.0}
fluids:
  water:
    shape: {box: {min: [0.0, 0.0], max: [0.5, 0.3]}}
    density: 1000.0
    dynamic_viscosity: 1.0e-3
walls:
  tank:
    shape: {box_outline: {min: [0.0, 0.0], max: [0.5, 0.4]}}
    open_top: true
probes:
  p_bottom: {kind: pressure, at: [0.25, 0.005]}
  u_max: {kind: fluid_max_speed}
output: {every: 0.05, frames: false, video: false, snapshots: [2.0]}
