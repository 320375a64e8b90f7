"""Damping zones (``damping_zones``): bands where the fluid's velocity is relaxed to rest, the absorbing ends
of a tank. A wave that runs into one loses its energy there instead of reflecting from the wall behind it, so a
tank a few wavelengths long stands for open water (a floating body's heave radiates its energy away, as it
would at sea; a wave maker's tank needs no beach).

Each step, after the correction has advected the particles, a fluid particle's velocity is multiplied by
exp(-sigma dt): the exact decay of du/dt = -sigma u over the step, so any rate is stable and the decay over a
time does not depend on the step. sigma = rate s^2, s in [0, 1] the particle's distance past the zone's inner
edge over the zone's width (its ``start`` to its ``end``), 1 beyond the outer edge: the damping grows smoothly
from zero, so the zone's edge reflects little of a wave. Solid and wall particles are left alone.

Only a scene with zones builds this stage; the zones are constants of the compiled kernel.
"""
import math

import taichi as ti

from .particles import Kind


def zone_constants(cfg):
    """(start x, start y, axis x, axis y, rate) per zone, the axis (end - start) / |end - start|^2 so that
    s = (x - start) . axis is the distance past the inner edge in zone widths."""
    out = []
    for z in cfg.damping_zones.values():
        ex, ey = z.end[0] - z.start[0], z.end[1] - z.start[1]
        w2 = ex * ex + ey * ey
        out.append((float(z.start[0]), float(z.start[1]), ex / w2, ey / w2, float(z.rate)))
    return tuple(out)


@ti.data_oriented
class DampingZones:
    """The scene's zones as constants of one kernel over the fluid particles (``apply``, after the correction)."""

    def __init__(self, cfg, ps):
        self.ps = ps
        self.zones = zone_constants(cfg)
        assert self.zones and all(math.isfinite(c) for z in self.zones for c in z)

    @ti.kernel
    def apply(self, dt: float):
        ps = self.ps
        for i in range(ps.n):
            if ps.kind[i] == int(Kind.FLUID):
                sigma = 0.0
                for k in ti.static(range(len(self.zones))):
                    sx, sy, ax, ay, rate = ti.static(self.zones[k])
                    s = ti.min(ti.max((ps.x[i][0] - sx) * ax + (ps.x[i][1] - sy) * ay, 0.0), 1.0)
                    sigma += rate * s * s
                if sigma > 0.0:
                    ps.v[i] *= ti.exp(-sigma * dt)
