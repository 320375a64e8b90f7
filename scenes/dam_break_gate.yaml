# The dam break of scenes/dam_break.yaml (Martin & Moyce 1952; Koshizuka & Oka 1996: column a x 2a, a = 0.146 m,
# tank 4a wide) released by a gate lifted as the experiments' gates were: a wall block 3 dx thick against the
# column's face, lifted by the cubic law y(t) = -285.115 t^3 + 72.305 t^2 + 0.1463 t of Sun et al. 2019 (as
# TrixiParticles' dam_break_gate_2d uses it; taichi_fsi/reference/dam_break_2d/sun2019_gate_lift_via_trixiparticles.csv),
# its velocity as a table every 5 ms to t = 0.1 s, then stopped at 0.47 m. The gate clears the column's
# top at t = 0.074 s, inside Lauber & Hager's sqrt(2 h0 / g) = 0.244 s for an instantaneous release.
name: dam_break_gate
benchmark: dam_break
domain: {min: [-0.03, -0.03], max: [0.614, 2.5]}   # room above the tank for the run-up jet's spray
resolution: {dx: 0.0048667}          # a / 30: 30 x 60 fluid particles
time: {end: 0.6}           # front at the far wall at t sqrt(2g/a) = 3.1 (0.27 s), then the run-up jet
fluids:
  water:
    shape: {box: {min: [0.0, 0.0], max: [0.146, 0.292]}}
    density: 1000.0
    dynamic_viscosity: 1.0e-3
walls:
  tank:
    shape: {box_outline: {min: [0.0, 0.0], max: [0.584, 1.0]}}   # tall walls for the run-up jet
    open_top: true
  gate:
    shape: {box: {min: [0.146, 0.0], max: [0.1606, 0.33]}}
    motion:
      table:
        t: [0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.035, 0.04, 0.045, 0.05, 0.055, 0.06, 0.065, 0.07, 0.075, 0.08, 0.085, 0.09, 0.095, 0.1, 0.105]
        velocity: [[0.0, 0.14630], [0.0, 0.84797], [0.0, 1.50687], [0.0, 2.12300], [0.0, 2.69636], [0.0, 3.22696], [0.0, 3.71479], [0.0, 4.15985], [0.0, 4.56215], [0.0, 4.92168], [0.0, 5.23844], [0.0, 5.51243], [0.0, 5.74366], [0.0, 5.93212], [0.0, 6.07781], [0.0, 6.18073], [0.0, 6.24089], [0.0, 6.25828], [0.0, 6.23291], [0.0, 6.16476], [0.0, 6.05385], [0.0, 0.00000]]
probes:
  front: {kind: fluid_front, body: water}
  p_wall: {kind: pressure, at: [0.579, 0.01]}
output: {every: 0.01, frames: false, video: false, snapshots: [0.1, 0.2, 0.3, 0.4, 0.6]}
