# Your first scene: a water column collapses in a small closed tank and hits an elastic post.
# README "Write a scene of your own" goes through it line by line.
name: walkthrough
domain: {min: [-0.05, -0.05], max: [0.45, 0.45]}   # fluid that leaves it is removed and counted
resolution: {dx: 0.005, solid_dx: 0.0025, playground_dx: 0.01}           # water spacing; the post's, finer (4 particles through it)
time: {end: 0.5}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.1, 0.2]}}, density: 1000.0, dynamic_viscosity: 1.0e-3}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.4, 0.35]}}, open_top: false}   # a lid keeps the spray in
solids:
  post:
    shape: {box: {min: [0.25, 0.0], max: [0.26, 0.06]}}
    clamp: {box: {min: [0.25, -0.01], max: [0.26, 0.0]}}   # held fixed, inside the floor
    clamp_condition: mirror
    material: {density: 1200.0, youngs_modulus: 2.0e6, poisson: 0.3}
probes:
  post_tip: {kind: solid_point, body: post, at: [0.25, 0.06]}
  front: {kind: fluid_front, body: water}
  p_floor: {kind: pressure, at: [0.05, 0.005]}
output: {every: 0.01, field: pressure, snapshots: [0.1, 0.2, 0.3, 0.4]}
