# Shapes beside boxes: a water column released past a cylinder (a circle wall) onto a sloping beach
# (a wall polygon, slope 1:4) in a closed tank. The surge splits over and under the cylinder, runs up
# the beach and falls back. About a minute.
name: beach
domain: {min: [-0.05, -0.05], max: [0.85, 0.45]}
resolution: {dx: 0.005, playground_dx: 0.01}
time: {end: 0.8}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.2, 0.25]}}}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [0.8, 0.4]}}, open_top: false}   # a lid keeps the spray in
  cylinder: {shape: {circle: {center: [0.3, 0.07], radius: 0.03}}}                  # 4 cm clear of the floor
  beach: {shape: {polygon: {points: [[0.4, 0.0], [0.8, 0.0], [0.8, 0.1]]}}}        # rises 1 in 4 to the right wall
probes:
  front: {kind: fluid_front, body: water}
  p_cylinder: {kind: pressure, at: [0.265, 0.07]}      # half a spacing upstream of the cylinder's face
  runup: {kind: water_level, at: [0.6, 0.05]}          # water standing on the beach, over its surface there
output: {every: 0.01, field: pressure, snapshots: [0.1, 0.2, 0.3, 0.4, 0.6, 0.8]}
