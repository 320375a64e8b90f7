# A free elastic block denser than water sinks in still water, lands on the tank's floor and rests there (issue 43).
# A block 4 cm square of 1.5 times water's density (1,500 kg/m^3, E 5 MPa), no clamp, released from rest under
# still water 0.15 m deep in a tank 0.3 m wide, its bottom face 5 cm above the floor. Its weight less its buoyancy,
# (rho_s - rho_f) g W H = 7.8 N/m, pulls it down; the solid-wall contact (solid_solver.contact) stops it on the floor.
# At rest its bottom face lies on the floor's face (its lowest particles half a solid spacing above it) and no
# particle passes it. taichi_fsi/benchmarks/sinking_block.py reads the bottom face from the three probes on it and
# the block's motion from the one at its centre; it finds where the rest starts from the run itself.
name: sinking_block
benchmark: sinking_block
domain: {min: [-0.05, -0.05], max: [0.35, 0.3]}
resolution: {dx: 0.004, solid_dx: 0.002}            # the block 10 water spacings wide, 20 of its own
time: {end: 1.0}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.3, 0.15]}}, density: 1000.0, dynamic_viscosity: 1.0e-3}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.3, 0.25]}}, open_top: true}
solids:
  block:
    shape: {box: {min: [0.13, 0.05], max: [0.17, 0.09]}}   # under water, 5 cm above the floor
    material: {density: 1500.0, youngs_modulus: 5.0e6, poisson: 0.3}
    friction: 0.3                                          # against the floor (wet plastic on glass, about)
probes:
  bottom_left: {kind: solid_point, body: block, at: [0.13, 0.05]}     # the bottom face: its corners and middle
  bottom_mid: {kind: solid_point, body: block, at: [0.15, 0.05]}
  bottom_right: {kind: solid_point, body: block, at: [0.17, 0.05]}
  centre: {kind: solid_point, body: block, at: [0.15, 0.07]}         # the block's motion
  load: {kind: fluid_force, body: block}                             # the water's load on it
output: {every: 0.02, field: pressure, snapshots: [0.0, 0.2, 0.4, 1.0]}
stability: {energy_growth: 1.0e9}   # the block sinks: gravity's work, not an instability
