"""Metrics shared by the shifting ablation (issue 5), computed the same way for every scheme.

- :func:`noise_about_moving_average`: standard deviation of a probe signal about its centred moving
  average (window ``NOISE_WINDOW`` = 0.05 s: the mean of the samples with |t_j - t_i| <= 0.025 s).
  Only samples whose whole window lies inside the span considered count (no one-sided windows at the
  ends). Samples are the probe rows (one per fluid step), averaged unweighted.
- :func:`detached`: from the final fluid positions only (numpy, no solver state, so ``scheme: none``
  is counted like the others): ``detached`` = fluid particles with no other fluid particle closer
  than the kernel support 2h; ``detached_off_body`` = fluid particles outside the largest cluster
  (particles linked when closer than 2h), which also counts droplets of several particles.
- :func:`surface_sharpness`: from the fluid solver's own ``div r`` of the last step (the one its
  pressure solve used; eq. [21]): ``n_free_surface`` (div r < chi), ``n_surface_band`` (chi <= div r
  < chi + blend width, the particles the pressure blend treats as half-surface) and
  ``surface_band_ratio`` = n_surface_band / n_free_surface. A sharp surface is one row of
  free-surface particles over a full interior: ratio near 0 (a flat lattice surface: 0; the second
  row of a lattice has div r ~ 1.9). A diffuse, ragged surface layer puts particles in the band:
  the ratio grows. ``surface_layer_rows`` = (n_free_surface + n_surface_band) / n_free_surface is
  the same number read as the thickness of the surface layer in particle rows.
"""
import numpy as np

NOISE_WINDOW = 0.05  # s, centred


def noise_about_moving_average(t, p, window=NOISE_WINDOW, t_from=None):
    """(std of p - moving average of p, number of samples used); t increasing."""
    t = np.asarray(t, float)
    p = np.asarray(p, float)
    if t_from is not None:
        keep = t >= t_from
        t, p = t[keep], p[keep]
    if len(t) < 3:
        return float("nan"), 0
    half = 0.5 * window
    cs = np.concatenate([[0.0], np.cumsum(p)])
    lo = np.searchsorted(t, t - half - 1e-12, side="left")
    hi = np.searchsorted(t, t + half + 1e-12, side="right")
    mean = (cs[hi] - cs[lo]) / (hi - lo)
    valid = (t - t[0] >= half - 1e-12) & (t[-1] - t >= half - 1e-12)
    if valid.sum() < 2:
        return float("nan"), int(valid.sum())
    d = p[valid] - mean[valid]
    return float(np.sqrt(np.mean(d ** 2))), int(valid.sum())


def _pairs(x, r):
    """Index pairs (each unordered pair once) closer than r, by a uniform cell grid of size r (numpy only)."""
    n = len(x)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    c = np.floor((x - x.min(axis=0)) / r).astype(np.int64)
    ncy = int(c[:, 1].max()) + 3
    key = (c[:, 0] + 1) * ncy + (c[:, 1] + 1)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    I, J = [], []
    for ox, oy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):  # half stencil
        kq = key + ox * ncy + oy
        start = np.searchsorted(ks, kq, side="left")
        stop = np.searchsorted(ks, kq, side="right")
        cnt = stop - start
        if cnt.sum() == 0:
            continue
        ii = np.repeat(np.arange(n), cnt)
        jj = order[np.concatenate([np.arange(a, b) for a, b in zip(start, stop) if b > a])]
        m = np.sum((x[ii] - x[jj]) ** 2, axis=1) < r * r
        if ox == 0 and oy == 0:
            m &= ii < jj
        I.append(ii[m])
        J.append(jj[m])
    return np.concatenate(I), np.concatenate(J)


def detached(x, h, support=2.0):
    """{'detached': isolated fluid particles, 'detached_off_body': outside the largest cluster}."""
    x = np.asarray(x, float).reshape(-1, 2)
    n = len(x)
    if n == 0:
        return {"detached": 0, "detached_off_body": 0}
    i, j = _pairs(x, support * h)
    deg = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    lab = np.arange(n)
    while True:  # connected components by label propagation (min label over the links)
        new = lab.copy()
        np.minimum.at(new, i, lab[j])
        np.minimum.at(new, j, lab[i])
        new = new[new]  # pointer jumping
        if np.array_equal(new, lab):
            break
        lab = new
    size = np.bincount(lab, minlength=n)
    return {"detached": int(np.sum(deg == 0)), "detached_off_body": int(n - size.max())}


def surface_sharpness(div_r, chi, band):
    div_r = np.asarray(div_r, float)
    n_fs = int(np.sum(div_r < chi))
    n_band = int(np.sum((div_r >= chi) & (div_r < chi + band)))
    out = {"n_free_surface": n_fs, "n_surface_band": n_band}
    if n_fs:
        out["surface_band_ratio"] = n_band / n_fs
        out["surface_layer_rows"] = (n_fs + n_band) / n_fs
    return out


def free_surface_length(x_fluid, x_boundary, dx, h, spacing=0.25):
    """Length [m] of the free surface (the summed lengths of :func:`free_surface_segments`)."""
    seg = free_surface_segments(x_fluid, x_boundary, dx, h, spacing)
    return float(np.sum(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1))) if len(seg) else 0.0


def free_surface_segments(x_fluid, x_boundary, dx, h, spacing=0.25):
    """The free surface as line segments (k, 2, 2): the contour C = 1/2 of the kernel sum
    C(x) = sum_b dx^2 W(x - x_b) over fluid and boundary particles (about 1 inside, 0 in air), sampled
    on a grid of spacing ``spacing`` dx, keeping the stretches where the fluid's share of C outweighs
    the boundary's (a wall's own outer face is no free surface)."""
    import contourpy
    from ..sph_kernel import w_np
    xf = np.asarray(x_fluid, float).reshape(-1, 2)
    xb = np.asarray(x_boundary, float).reshape(-1, 2)
    if len(xf) == 0:
        return np.zeros((0, 2, 2))
    g = spacing * dx
    lo = xf.min(axis=0) - 3 * h
    hi = xf.max(axis=0) + 3 * h
    nx, ny = (np.ceil((hi - lo) / g).astype(int) + 1)
    near = np.all((xb > lo - 2 * h) & (xb < hi + 2 * h), axis=1) if len(xb) else np.zeros(0, bool)
    k = int(np.ceil(2 * h / g))
    off = np.arange(-k, k + 1)
    ox, oy = np.meshgrid(off, off, indexing="ij")
    ox, oy = ox.ravel(), oy.ravel()

    def splat(pts):
        c = np.zeros((nx, ny))
        if len(pts) == 0:
            return c
        i0 = np.rint((pts[:, 0] - lo[0]) / g).astype(int)
        j0 = np.rint((pts[:, 1] - lo[1]) / g).astype(int)
        ii = i0[:, None] + ox[None, :]
        jj = j0[:, None] + oy[None, :]
        r = np.hypot(lo[0] + ii * g - pts[:, :1], lo[1] + jj * g - pts[:, 1:])
        ok = (ii >= 0) & (ii < nx) & (jj >= 0) & (jj < ny)
        np.add.at(c, (ii[ok], jj[ok]), dx * dx * w_np(r[ok], h))
        return c

    cf, cb = splat(xf), splat(xb[near])
    gx = lo[0] + g * np.arange(nx)
    gy = lo[1] + g * np.arange(ny)
    out = [np.zeros((0, 2, 2))]
    for line in contourpy.contour_generator(gx, gy, (cf + cb).T).lines(0.5):
        mid = 0.5 * (line[1:] + line[:-1])
        i = np.clip(np.rint((mid[:, 0] - lo[0]) / g).astype(int), 0, nx - 1)
        j = np.clip(np.rint((mid[:, 1] - lo[1]) / g).astype(int), 0, ny - 1)
        keep = cf[i, j] > cb[i, j]
        out.append(np.stack([line[:-1], line[1:]], axis=1)[keep])
    return np.concatenate(out)


def surface_thickness_rows(x_fluid, x_boundary, div_r, chi, band, dx, h):
    """Thickness of the free-surface layer in particle rows: the particles the pressure solve treats
    as surface or blend (div r < chi + band), each taking dx of surface, over the surface's length
    (:func:`free_surface_length`). One clean row of surface particles reads ~1; a surface that
    frays into a layer of partly-supported particles reads more. Spray counts on both sides (its
    particles are surface particles, its outline is surface length)."""
    n_layer = int(np.sum(np.asarray(div_r, float) < chi + band))
    length = free_surface_length(x_fluid, x_boundary, dx, h)
    return {"surface_length": length, "surface_thickness_rows": n_layer * dx / length if length > 0 else float("nan")}


def shifting_metrics(cfg, sim):
    """detached counts and surface sharpness from the final state (empty without a fluid)."""
    if sim is None or getattr(sim, "fluid", None) is None:
        return {}
    parts = sim.particles()
    fl = parts["fluid"]
    out = detached(fl["x"], sim.fluid.ps.h)
    fs = cfg.fluid_solver.free_surface
    out.update(surface_sharpness(fl["div_r"], float(fs.threshold), float(fs.blend_width)))
    xb = np.concatenate([v["x"] for k, v in parts.items() if k != "fluid" and "x" in v] or [np.zeros((0, 2))])
    out.update(surface_thickness_rows(fl["x"], xb, fl["div_r"], float(fs.threshold), float(fs.blend_width),
                                      cfg.dx, sim.fluid.ps.h))
    if sim.fluid.shift is not None:
        out["shifter_splashed"] = sim.fluid.shift.splashed()
    return out
