# Still water in a tank (METHOD.md 2: the test of the wall treatment). 0.5 m wide, 0.3 m deep.
# After 2 s the bottom pressure should be rho g depth within 2 %, the water still and flat.
name: hydrostatic
benchmark: hydrostatic
domain: {min: [-0.1, -0.1], max: [0.6, 0.5]}
resolution: {dx: 0.01}               # 50 x 30 fluid particles
time: {end: 2.0, cfl: 0.2}
fluids:
  water:
    shape: {box: {min: [0.0, 0.0], max: [0.5, 0.3]}}
    density: 1000.0
    dynamic_viscosity: 1.0e-3
walls:
  tank:
    shape: {box_outline: {min: [0.0, 0.0], max: [0.5, 0.4]}}
    open_top: true
fluid_solver:
  pcg: {tol: 1.0e-6, max_iter: 500}
  # the consistent pair for still water (docs/fluid.md, session 3): a gradient exact for the linear
  # hydrostatic P and wall pressures extrapolated hydrostatically (with the PPE's own wall values the
  # wall column next to the water line is ~0.6 rho g dx too high and drives a circulation up the walls)
  pressure_gradient: corrected_difference
  wall_pressure: adami_strict
  density_invariance: 0.01         # Asai et al. 2012: stops the projection's slow compression (-1.4 %/s of height)
# the paper's shifting, with the Shifter leaving the dry walls out as the fluid solve does
# (dry_walls: air; with the default `wall` the contact lines go at ~1.6 s) and no shift bringing a
# particle closer than 1.1 dx to a wall particle (wall_guard; 0.8 was as still but noisier):
# still and flat for 5 s (`--end-time 5`: max speed 0.78 % of sqrt(g H), docs/shifting.md);
# shifting none holds it too (2 s: 0.41 %)
shifting: {scheme: paper, dry_walls: air, wall_guard: 1.1}
probes:
  p_bottom: {kind: pressure, at: [0.25, 0.005]}
  u_max: {kind: fluid_max_speed}
output: {every: 0.05, frames: false, video: false, snapshots: [2.0]}
