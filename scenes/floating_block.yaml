# Archimedes (issue 43): a free elastic block lighter than water, released above still water, floats at its draft.
# A block 0.2 m wide x 0.1 m tall of half water's density (500 kg/m^3, E 5 MPa; the soft case, E 0.5 MPa, is
# `--set solids.block.material.youngs_modulus=0.5e6`), no clamp, released from rest 5 mm above still water 0.25 m
# deep in a tank 0.8 m wide. It plunges to about twice its draft, bobs and settles: Archimedes' principle gives the
# draft rho_s / rho_f x its height = 50 mm and a vertical fluid load equal to its weight rho_s g W H = 98.1 N/m.
# (The water's box may overlap a body: it is filled around it, so the same scene placed at its draft needs no notch.)
# The tank's ends are damping zones 0.2 m wide (damping_zones): the waves the block's bob sends out die there, as
# they would leave for open water, instead of coming back from the walls; a closed tank of this size keeps the block
# bobbing 42 mm (crest to trough) after 3 s, and its last-second mean draft 7 % short; at rate 10 it bobs 11 mm
# (draft -2.7 %), at 20 3 mm (+0.2 %): `--set damping_zones.left.rate=10 --set damping_zones.right.rate=10`.
# A square block of this density would roll over (its metacentric height is negative); this one, twice as wide as
# tall, floats upright (metacentric height 0.042 m).
# taichi_fsi/benchmarks/floating_block.py reads the draft from the gauges by the side walls less the block's bottom
# corners, the tilt from those corners, and the load from the fluid_force probe, over the last second.
name: floating_block
benchmark: floating_block
domain: {min: [-0.05, -0.05], max: [0.85, 0.6]}   # the tank's wall layers at dx up to 1.6 cm
resolution: {dx: 0.005, playground_dx: 0.01}        # the block 20 fluid spacings tall, its draft 10
time: {end: 4.0}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.8, 0.25]}}, density: 1000.0, dynamic_viscosity: 1.0e-3}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.8, 0.5]}}, open_top: true}
damping_zones:                  # the velocity relaxed to rest by exp(-rate s^2 dt) a step, s from 0 to 1 across a zone
  left: {start: [0.2, 0.0], end: [0.0, 0.0], rate: 20.0}
  right: {start: [0.6, 0.0], end: [0.8, 0.0], rate: 20.0}
solids:
  block:
    shape: {box: {min: [0.3, 0.255], max: [0.5, 0.355]}}   # 5 mm above the water
    material: {density: 500.0, youngs_modulus: 5.0e6, poisson: 0.3}
probes:
  bottom_left: {kind: solid_point, body: block, at: [0.3, 0.255]}    # the bottom face's corners: draft and tilt
  bottom_right: {kind: solid_point, body: block, at: [0.5, 0.255]}
  level_left: {kind: water_level, at: [0.025, 0.0]}                 # the water's level by each side wall
  level_right: {kind: water_level, at: [0.775, 0.0]}
  load: {kind: fluid_force, body: block}                            # the water's load on the block
output: {every: 0.05, field: pressure, probe_every: 0.005, snapshots: [0.2, 0.5, 1.0, 4.0]}
stability: {energy_growth: 1.0e9}   # the block falls into the water: gravity's work, not an instability
