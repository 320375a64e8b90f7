# Free oscillation of a clamped elastic plate (paper Fig. 4-5, Table 1; Gray, Monaghan & Swift 2001).
# L = 0.2 m, T = 0.02 m, clamped at x <= 0; first cantilever mode velocity, V0 = 0.01.
# Convergence table and its command: docs/oscillating_plate.md.
name: oscillating_plate
benchmark: oscillating_plate
domain: {min: [-0.05, -0.06], max: [0.3, 0.06]}   # frames: the plate swings by +-23 mm
resolution: {dx: 0.002, playground_dx: 0.004}            # 10 particles through the thickness
time: {end: 1.0}
gravity: [0.0, 0.0]
solids:
  plate:
    shape: {box: {min: [0.0, -0.01], max: [0.2, 0.01]}}
    # 8 mm deep: the mirror ghosts fill the 2h support at dx <= 3.3 mm (dx = 4 mm: clamp.box.min=[-0.012,-0.01])
    clamp: {box: {min: [-0.008, -0.01], max: [0.0, 0.01]}}
    clamp_condition: mirror          # U = 0 on the clamp face (docs/METHOD.md 7.6)
    material: {density: 1000, bulk_modulus: 3.25e6, poisson: 0.3975}
    initial_velocity: {cantilever_mode: {kL: 1.875, V0: 0.01}}
solid_solver:
  dt_safety: 0.4                   # the leapfrog limit on this lattice is ~0.5
  artificial_viscosity: {alpha: 0.0, beta: 0.0}   # none: the plate is stable without it
probes:
  tip: {kind: solid_point, body: plate, at: [0.2, 0.0]}
output: {every: 0.01, frames: true, video: true}
