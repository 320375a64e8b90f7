"""A free block lighter than water released above still water floats at its draft (Archimedes, issue 43).

Theory (from the scene): the block of density rho_s, height H and width W floats with its bottom face at the
draft d = rho_s / rho_f H below the water's level, the water carrying its weight rho_s |g| W H (per m of depth).
Probes: the ``fluid_force`` probe on the block (its column ``<name>_fy``: the vertical load), the two
``solid_point`` probes on the block's bottom corners (the face's height and tilt) and the ``water_level``
gauges (the level, by the side walls: the block's displaced water raises it, 12.5 mm in the shipped tank).
Metrics over the last second (``LAST`` s) of the run: ``draft_error`` (mean draft / d - 1), ``draft_mean``,
``draft_theory``, ``bob_amplitude`` (max - min draft), ``tilt_max_deg`` (the largest |tilt| of the bottom
face), ``load_error`` (mean vertical load / weight - 1), ``load_mean``, ``weight``.
Shown beside them: the block may still bob at the end (the shipped scene's bob, period ~0.75 s, hardly decays), and
a one-second mean of an oscillation over a fraction of a period more than a whole number is biased by that
fraction: ``bob_period`` (the mean time between the draft's crossings of its mean in one direction in the window)
and ``draft_error_periods`` / ``load_error_periods`` (the same means over the whole periods in the window: from the
first to the last crossing in one direction, upward or downward, whichever spans longer; absent with fewer than
two crossings in either direction).
"""
import math

import numpy as np

from ._fsi_common import whole_periods

LAST = 1.0  # s: the averaging window at the end of the run


def _parts(cfg):
    """(body, its load probe, its bottom corners' probes left to right, the gauges) named by the scene."""
    force = next(n for n, p in cfg.probes.items() if p.kind == "fluid_force")
    body = cfg.probes[force].body
    pts = [(n, p.at) for n, p in cfg.probes.items() if p.kind == "solid_point" and p.body == body]
    y0 = min(a[1] for _, a in pts)
    corners = sorted([(a[0], n, a) for n, a in pts if abs(a[1] - y0) < 1e-12])
    if len(corners) < 2:
        raise ValueError(f"benchmark floating_block: two solid_point probes on {body}'s bottom face are needed")
    gauges = [n for n, p in cfg.probes.items() if p.kind == "water_level"]
    if not gauges:
        raise ValueError("benchmark floating_block: a water_level probe is needed (the water's level)")
    return body, force, (corners[0], corners[-1]), gauges


def theory(cfg):
    """(draft, weight [N/m], block height, block width) from the scene's block, water and gravity."""
    body, _, _, _ = _parts(cfg)
    s = cfg.solids[body]
    b = s.shape.bounds()
    W, H = float(b.max[0] - b.min[0]), float(b.max[1] - b.min[1])
    rho_f = next(iter(cfg.fluids.values())).density
    rho_s = s.material.density
    g = float(np.hypot(*cfg.gravity))
    return rho_s / rho_f * H, rho_s * g * W * H, H, W


def series(cfg, probes):
    """(t, draft, tilt in degrees, vertical load) from the probes."""
    _, force, ((xl, nl, al), (xr, nr, ar)), gauges = _parts(cfg)
    t = np.asarray(probes["t"], float)
    yl = al[1] + np.asarray(probes[f"{nl}_uy"])
    yr = ar[1] + np.asarray(probes[f"{nr}_uy"])
    xl_now = al[0] + np.asarray(probes[f"{nl}_ux"])
    xr_now = ar[0] + np.asarray(probes[f"{nr}_ux"])
    base = np.array([cfg.probes[n].at[1] for n in gauges])
    level = np.mean([base[k] + np.asarray(probes[n]) for k, n in enumerate(gauges)], axis=0)
    draft = level - 0.5 * (yl + yr)
    tilt = np.degrees(np.arctan2(yr - yl, xr_now - xl_now))
    return t, draft, tilt, np.asarray(probes[f"{force}_fy"], float)


def metrics(cfg, probes, sim):
    d_th, weight, _, _ = theory(cfg)
    out = {"draft_theory": d_th, "weight": weight}
    t, draft, tilt, load = series(cfg, probes)
    if len(t) == 0:
        return out
    last = t >= t[-1] - LAST - 1e-9
    out["draft_mean"] = float(draft[last].mean())
    out["draft_error"] = out["draft_mean"] / d_th - 1.0
    out["bob_amplitude"] = float(np.ptp(draft[last]))
    out["tilt_max_deg"] = float(np.abs(tilt[last]).max())
    out["load_mean"] = float(load[last].mean())
    out["load_error"] = out["load_mean"] / weight - 1.0
    out["averaged_from_s"] = float(t[last][0])
    wp = whole_periods(t[last], draft[last])
    if wp is not None:
        whole, out["bob_period"] = wp
        out["draft_error_periods"] = float(draft[last][whole].mean()) / d_th - 1.0
        out["load_error_periods"] = float(load[last][whole].mean()) / weight - 1.0
    return out


def figures(run_dir, cfg, probes, sim, summary):
    from pathlib import Path
    from ..render import legend_outside, new_figure, save_figure
    d_th, weight, _, _ = theory(cfg)
    t, draft, tilt, load = series(cfg, probes)
    fig, (ax0, ax1) = new_figure(1, 2, figsize=(11, 4.4), dpi=110)
    ax0.plot(t, draft * 1000.0, "r-", lw=1.0, label="draft (SPH)")
    ax0.axhline(d_th * 1000.0, color="k", ls="--", label=r"$\rho_s / \rho_f\, H$")
    ax0.axhspan(0.95 * d_th * 1000.0, 1.05 * d_th * 1000.0, color="0.85", label="5 % band")
    ax0.set_xlabel("t [s]")
    ax0.set_ylabel("draft [mm]")
    ax0.set_title("draft: the water's level by the side walls less the bottom face", fontsize=9)
    ax0.grid(alpha=0.3)
    ax1.plot(t, load, "b-", lw=0.6, label="vertical fluid load (SPH)")
    ax1.axhline(weight, color="k", ls="--", label=r"weight $\rho_s g W H$")
    ax1.set_ylim(-1.0 * weight, 4.0 * weight)  # the plunge's peaks are clipped: the settling is the point
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("load [N/m]")
    ax1.set_title("the water's vertical load on the block", fontsize=9)
    ax1.grid(alpha=0.3)
    if len(t):
        for ax in (ax0, ax1):
            ax.axvspan(max(t[-1] - LAST, 0.0), t[-1], color="C0", alpha=0.08, label="averaged (last second)")
    legend_outside(fig, (ax0, ax1), ncols=3)
    path = Path(run_dir) / "floating_block.png"
    save_figure(fig, path, dpi=fig.dpi)
    return [path]
