"""What probes and stability checks read from the fluid (outside the solver's step).

Every query is a reduction or an interpolation on the device, so a probe costs no copy of the
particle set; only ``water_level`` reads positions back (a few gauges).
"""
import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type

from ..config import PRESSURE_PROBE_METHODS
from ..sph_kernel import SUPPORT, w
from .particles import Kind, PClass


@ti.data_oriented
class FluidQueries:
    def __init__(self, ps, surf, ppe):
        self.ps, self.surf, self.ppe = ps, surf, ppe
        self.bad = ti.field(ti.i32, ())
        self.e_max = ti.field(float, ())
        self._probe_cache = {}

    # ---- probes ---------------------------------------------------------------------------------
    @ti.kernel
    def _front(self, block: ti.i32) -> float:
        ps = self.ps
        m = -1e30
        ti.loop_config(serialize=ps.light_serial)
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID and (block < 0 or ps.blk[i] == block):
                ti.atomic_max(m, ps.x[i][0])
        return m

    def front(self, block=None) -> float:
        """Largest x of the fluid (of one block)."""
        b = -1 if block is None else self.ps.block_names.index(block)
        return float(self._front(b))

    @ti.kernel
    def _interp(self, pts: ti.template(), mode: ti.template(), out: ti.template(), wsum: ti.template(), k: ti.i32):
        ps = self.ps
        for m in range(k):
            out[m] = 0.0
            wsum[m] = 0.0
        for m, i in ti.ndrange(k, ps.n):
            fluid = ps.kind[i] == Kind.FLUID
            if fluid or (mode[m] == 0 and self.surf.cls[i] == PClass.BOUNDARY):
                d = pts[m] - ps.x[i]
                r = d.norm()
                if r < SUPPORT * ps.h:
                    wk = ps.volume(i) * w(r, ps.h)
                    pv = ps.p[i]
                    if ps.kind[i] == Kind.WALL:
                        pv = self.ppe.p_hyd[i]  # what the fluid's gradient sees of the wall
                    if mode[m] == 1:
                        pv += ps.rho * ps.g[None].dot(d)  # Adami et al. 2012's wall formula, at the sensor
                    out[m] += wk * pv
                    wsum[m] += wk

    def pressure_at(self, points, methods=None) -> np.ndarray:
        """Pressure at points. Per point ``methods`` (default all ``shepard``):
        ``shepard``: sum_b V W_b P_b / max(sum_b V W_b, 0.5) over fluid and in-solve boundary particles
        (a point outside the water reads ~0 instead of a far particle's value);
        ``wall_extrapolated``: fluid particles only, each value carried to the point hydrostatically,
        sum_f V W_f (P_f + rho g . (x - x_f)) / max(sum_f V W_f, 0.1) (a sensor on a wall face)."""
        pts = np.asarray(points, float).reshape(-1, 2)
        k = len(pts)
        if k == 0:
            return np.zeros(0)
        codes = np.zeros(k, np.int32) if methods is None else np.array(
            [PRESSURE_PROBE_METHODS.index(m) for m in methods], np.int32)
        if k not in self._probe_cache:
            self._probe_cache[k] = (ti.Vector.field(2, float, k), ti.field(ti.i32, k), ti.field(float, k),
                                    ti.field(float, k))
        fp, fm, fo, fw = self._probe_cache[k]
        fp.from_numpy(pts)
        fm.from_numpy(codes)
        self._interp(fp, fm, fo, fw, k)
        floor = np.where(codes == 1, 0.1, 0.5)
        return fo.to_numpy() / np.maximum(fw.to_numpy(), floor)

    def water_level(self, gauges, gap=2.5) -> np.ndarray:
        """Wave gauges: for each (x0, base), the height above base of the water column standing at x0.
        The fluid particles within dx of x = x0, taken upwards from the lowest: the column ends at the
        first vertical gap wider than ``gap`` dx (spray above it and drops falling through the air are
        not water at the gauge), and its top is the last particle's centre + dx / 2 (a resting block
        of height H reads H). 0 where no water stands at x0."""
        ps = self.ps
        g = np.asarray(gauges, float).reshape(-1, 2)
        x = ps.x.to_numpy()[:ps.n]
        xf = x[ps.kind.to_numpy()[:ps.n] == int(Kind.FLUID)]
        out = np.zeros(len(g))
        for k, (x0, base) in enumerate(g):  # a few gauges
            ys = np.sort(xf[np.abs(xf[:, 0] - x0) < ps.dx, 1])
            ys = ys[ys >= base - 0.5 * ps.dx]
            if len(ys) == 0 or ys[0] - base > gap * ps.dx:
                continue
            breaks = np.flatnonzero(np.diff(ys) > gap * ps.dx)
            top = ys[breaks[0]] if len(breaks) else ys[-1]
            out[k] = max(top + 0.5 * ps.dx - base, 0.0)
        return out

    # ---- snapshots ------------------------------------------------------------------------------
    @ti.kernel
    def _gather(self, x: ti.types.ndarray(), v: ti.types.ndarray(), p: ti.types.ndarray(), kind: ti.types.ndarray(),
                cls: ti.types.ndarray(), div_r: ti.types.ndarray()):
        ps, surf = self.ps, self.surf
        for i in range(ps.n):
            k = ps.oid[i]  # layout id: the host arrays are in layout order
            for d in ti.static(range(2)):
                x[k, d] = ps.x[i][d]
                v[k, d] = ps.v[i][d]
            p[k] = ps.p[i]
            kind[k] = ps.kind[i]
            cls[k] = surf.cls[i]
            div_r[k] = surf.div_r[i]

    def gather(self):
        """(x, v, p, kind, cls, div_r) of every particle in layout order, in one kernel (a field's to_numpy
        compiles a kernel of its own)."""
        n, fp = self.ps.n, to_numpy_type(self.ps.p.dtype)
        out = (np.empty((n, 2), fp), np.empty((n, 2), fp), np.empty(n, fp), np.empty(n, np.int32),
               np.empty(n, np.int32), np.empty(n, fp))
        if n:
            self._gather(*out)
        return out

    # ---- stability ------------------------------------------------------------------------------
    @ti.func
    def _pair_in_wall(self, i, j, c: ti.template()):
        ps = self.ps
        if ps.kind[j] == Kind.WALL:
            d = ti.abs(ps.x[i] - ps.x[j])
            if d.norm_sqr() < (0.25 * ps.dx) ** 2:  # on top of a wall particle (any row)
                c += 1
            elif ps.wall_inner[ps.oid[j] - ps.n_fluid] != 0:
                if d[0] < 0.5 * ps.dx and d[1] < 0.5 * ps.dx:  # in inner wall particle j's lattice cell
                    c += 1

    @ti.kernel
    def _in_wall(self) -> ti.i32:
        ps = self.ps
        self.bad[None] = -1
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID:
                c = 0
                ps.grid.for_each_neighbor(i, ps.x[i], self._pair_in_wall, c)
                if c > 0:
                    ti.atomic_max(self.bad[None], ps.oid[i])
        return self.bad[None]

    def wall_penetration(self):
        """(layout id, (x, y)) of a fluid particle through a wall's first particle row (in the cell of
        a wall particle whose eight lattice neighbours are all wall particles, or within dx / 4 of any
        wall particle), or None. Resting water stays dx from the first row, a corner pressed at 5 g
        0.75 dx; the run-up along a wall can brush past the face into the first row's cells, which is
        not counted."""
        k = int(self._in_wall()) if self.ps.n else -1
        if k < 0:
            return None
        x, _ = self.ps.state_of(k)
        return k, x

    @ti.kernel
    def _max_energy(self, phi0: float) -> float:
        ps = self.ps
        self.e_max[None] = -1e300
        ti.loop_config(serialize=ps.light_serial)
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID:
                ti.atomic_max(self.e_max[None], 0.5 * ps.v[i].norm_sqr() - ps.g[None].dot(ps.x[i]) - phi0)
        return self.e_max[None]

    @ti.kernel
    def _energy_above(self, phi0: float, e: float) -> ti.i32:
        ps = self.ps
        self.bad[None] = -1
        ti.loop_config(serialize=ps.light_serial)
        for i in range(ps.n):
            if ps.kind[i] == Kind.FLUID:
                if 0.5 * ps.v[i].norm_sqr() - ps.g[None].dot(ps.x[i]) - phi0 >= e:
                    ti.atomic_max(self.bad[None], ps.oid[i])
        return self.bad[None]

    def max_specific_energy(self, phi0: float) -> float:
        """Largest specific mechanical energy e = 0.5 |v|^2 - g . x - phi0 of a fluid particle [J/kg]
        (-inf without fluid particles). One reduction: cheap enough for every step."""
        return float(self._max_energy(phi0)) if self.ps.n_fluid else float("-inf")

    def particle_with_energy(self, phi0: float, e: float):
        """(layout id, (x, y), |v|) of a fluid particle with specific energy >= e (the largest id)."""
        k = int(self._energy_above(phi0, e))
        x, v = self.ps.state_of(k)
        return k, x, float(np.hypot(*v))

    @ti.kernel
    def _nonfinite(self) -> ti.i32:
        ps = self.ps
        self.bad[None] = -1
        ti.loop_config(serialize=ps.light_serial)
        for i in range(ps.n):
            ok = True
            for k in ti.static(range(2)):
                if not (ti.abs(ps.v[i][k]) < 1e30 and ti.abs(ps.x[i][k]) < 1e30):
                    ok = False
            if not (ti.abs(ps.p[i]) < 1e30):
                ok = False
            if not ok:
                ti.atomic_max(self.bad[None], i)
        return self.bad[None]

    def health(self):
        """A message naming a particle with a non-finite state, or None."""
        ps = self.ps
        bad = self._nonfinite()
        if bad >= 0:
            o = int(ps.oid[bad])
            what = Kind(int(ps.kind[bad])).name.lower()
            return f"non-finite state of {what} particle {o} (x = {ps.x[bad]}, p = {ps.p[bad]})"
        return None
