# A piston wave maker in a flat tank (issue 30): water 0.2 m deep, the piston a wall block moved
# sinusoidally, stroke S = 2 x 0.005 m (S / d = 0.05: Biesel's heights H / d = 0.05 - 0.07 at the
# periods validate runs), period 1 s (kd = 1.0).
# A wave gauge 0.5 m (2.5 depths) from the paddle reads the wave height before the far wall's reflection
# comes back; taichi_fsi/benchmarks/wave_maker.py compares it with Biesel's linear transfer function.
# The flap variant: --set "walls.paddle.motion={rotation: {center: [0.05, 0.0], amplitude: 0.05, period: 1.0}}"
# (hinged on the floor, stroke 2 d tan(0.05) = 0.02 m at the water line: the flap sweeps half the piston's
# volume, so the two make the same wave height).
name: wave_maker
benchmark: wave_maker
domain: {min: [-0.05, -0.05], max: [2.05, 0.45]}
resolution: {dx: 0.01}                 # d / dx = 20
time: {end: 3.5}
fluids:
  water: {shape: {box: {min: [0.05, 0.0], max: [2.0, 0.2]}}}
walls:
  tank: {shape: {box_outline: {min: [0.0, 0.0], max: [2.0, 0.4]}}, open_top: true}
  paddle:
    shape: {box: {min: [0.02, 0.0], max: [0.05, 0.35]}}
    motion: {sinusoid: {amplitude: [0.005, 0.0], period: 1.0}}
probes:
  gauge: {kind: water_level, at: [0.55, 0.0]}
output: {every: 0.05, field: velocity, snapshots: [3.0]}
