# Classic 2D dam break (Martin & Moyce 1952; Koshizuka & Oka 1996): a water column a wide and 2a
# high released against the left wall of a tank 4a wide, a = 0.146 m. Surge front x/a against
# t sqrt(2g/a).
name: dam_break
benchmark: dam_break
domain: {min: [-0.03, -0.03], max: [0.614, 2.5]}   # room above the tank: spray of the run-up jet flew past 1.2 m
resolution: {dx: 0.0048667}          # a / 30: 30 x 60 fluid particles
time: {end: 0.6, cfl: 0.25}           # the front reaches the far wall at t sqrt(2g/a) = 3.1 (0.27 s); then the run-up jet
fluids:
  water:
    shape: {box: {min: [0.0, 0.0], max: [0.146, 0.292]}}
    density: 1000.0
    dynamic_viscosity: 1.0e-3
walls:
  tank:
    shape: {box_outline: {min: [0.0, 0.0], max: [0.584, 1.0]}}   # tall: the run-up jet at the far wall
    open_top: true
fluid_solver:
  pcg: {tol: 1.0e-4, max_iter: 300}
  # Skillen's row blend (continuous as a particle crosses div r = 1.4): started 0.001 dx off the lattice, 8
  # draws, with `scale` 3 stopped before 0.6 s (2 blew up at the impact, p_wall 1e11 Pa) and 5 shot particles
  # off at 13-26 m/s; with `row` 7 reach 0.6 s and none does (docs/fluid.md, session 8)
  free_surface: {blend: row}
shifting: {scheme: paper}            # without shifting the toe clumps against the floor and the run blows up at the far-wall impact (docs/fluid.md)
probes:
  front: {kind: fluid_front, body: water}
  p_wall: {kind: pressure, at: [0.579, 0.01]}
output: {every: 0.01, frames: false, video: false, snapshots: [0.1, 0.2, 0.3, 0.4, 0.6]}
