# Classic 2D dam break (Martin & Moyce 1952; Koshizuka & Oka 1996): column a x 2a, a = 0.146 m, tank 4a wide.
# Metric: surge front x/a against t sqrt(2g/a). Implementation choices behind the settings: docs/METHOD.md 7.
name: dam_break
benchmark: dam_break
domain: {min: [-0.03, -0.03], max: [0.614, 2.5]}   # room above the tank for the run-up jet's spray
resolution: {dx: 0.0032444, playground_dx: 0.0097}          # a / 45: 45 x 90 fluid particles (the front against the MPS run: docs/METHOD.md 7.5)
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
probes:
  front: {kind: fluid_front, body: water}
  p_wall: {kind: pressure, at: [0.579, 0.01]}
output: {every: 0.01, frames: false, video: false, snapshots: [0.1, 0.2, 0.3, 0.4, 0.6]}
