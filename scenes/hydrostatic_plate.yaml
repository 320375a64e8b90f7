# An elastic tank floor: a plate clamped at both ends under a still water column (issue 43; after Fourey et al.
# 2017's hydrostatic FSI case, which SPHinXsys ships as test_2d_hydrostatic_fsi). The plate, 0.2 m between its
# clamps and 8 mm thick (L / t = 25), is the tank's floor; side walls stand on its clamps and hold water 0.1 m deep
# over it. Released from rest under the water, it takes the water's weight and its own, q = rho_f g H + rho_s g t
# = 1,177 Pa, and bends to the clamped-clamped plate's static deflection w = q L^4 / (384 D), D = E t^3 / (12 (1 -
# nu^2)) (plane strain), 0.79 mm at mid-span (w / t = 0.1: the membrane stiffening of the held ends, 0.75 (w /
# t)^2, under 1 %); Timoshenko's shear adds q L^2 / (8 kappa G t), 2.2 % of it here. The load comes all at once, and
# the plate and the water column it carries (their first mode, ~45 ms) would ring about that deflection for long:
# the plate's Rayleigh damping (solids.plate.damping, mass-proportional: no force at rest, so the static deflection
# is the undamped plate's) takes the ringing out in a few periods. taichi_fsi/benchmarks/hydrostatic_plate.py reads
# the mid-span deflection over the last third of the run.
name: hydrostatic_plate
benchmark: hydrostatic_plate
domain: {min: [-0.02, -0.02], max: [0.22, 0.16]}
resolution: {dx: 0.002, solid_dx: 0.001}            # the plate 8 particles thick, the water 50 spacings deep
time: {end: 0.15}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.2, 0.1]}}, density: 1000.0, dynamic_viscosity: 1.0e-3}
walls:
  left: {shape: {box: {min: [-0.006, 0.0], max: [0.0, 0.14]}}}     # the side walls, on the clamps
  right: {shape: {box: {min: [0.2, 0.0], max: [0.206, 0.14]}}}
solids:
  plate:
    shape: {box: {min: [0.0, -0.008], max: [0.2, 0.0]}}
    clamp:                                                          # held at both ends, under the side walls
      pieces:
        - {box: {min: [-0.003, -0.008], max: [0.0, 0.0]}}
        - {box: {min: [0.2, -0.008], max: [0.203, 0.0]}}
    clamp_condition: mirror                                         # U = 0 on the clamp faces themselves
    material: {density: 2500.0, youngs_modulus: 1.3e8, poisson: 0.3}
    damping: 600.0                                                  # 1/s: the plate-and-column mode about critical
probes:
  mid: {kind: solid_point, body: plate, at: [0.1, -0.004]}         # mid-span, on the plate's middle plane
  quarter: {kind: solid_point, body: plate, at: [0.05, -0.004]}
  load: {kind: fluid_force, body: plate}                            # the water's load on the plate
output: {every: 0.005, field: pressure, snapshots: [0.0, 0.15]}
stability: {energy_growth: 1.0e9}   # the plate and the water fall under the load: gravity's work
