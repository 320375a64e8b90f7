"""A free block denser than water sinks in still water, lands on the floor and rests there (issue 43).

Theory (from the scene): a block of density rho_s > rho_f sinks under its weight less its buoyancy,
(rho_s - rho_f) |g| W H per m of depth, and rests with its bottom face on the floor, the inner face of the
tank under it (the floor pushes it up by that much; its own compression under it, (rho_s - rho_f) |g| H^2 /
(2 E), is under a micrometre in the shipped scene and left out). The contact (``solid_solver.contact``) holds
a surface particle's edge, half a solid spacing from its centre, on the face: no particle's centre passes it.

Probes: ``solid_point`` probes on the block's bottom face (at least two; the face's height) and one inside
the block above them (its motion; the one farthest from the face), ``fluid_force`` on the block (shown).

Where the rest starts is read from the run: the block's speed (the inner probe's, by differences of its
displacement) peaks as it sinks; the rest starts at the first sample after which that speed stays under
``REST_SPEED`` of its peak to the end of the run. Metrics: ``penetration_max`` (the deepest the bottom face
went below the floor over the whole run, in solid spacings: above 1/2 a particle's centre is through the
floor's face), ``rest_start`` and ``rest_window`` (s, the rest's start and length), ``rest_motion`` (the
largest distance of the inner probe from where it was at the rest's start, over the rest, m), ``rest_gap`` (the bottom
face's mean height over the floor over the rest, in solid spacings; 0 is the theory), ``rest_gap_mm``,
``rest_tilt_deg`` (the largest tilt of the face over the rest), ``sink_speed_max`` (the peak speed, m/s),
``t_land`` (the first sample with the face within a tenth of a solid spacing of the floor) and
``net_weight`` ((rho_s - rho_f) |g| W H, N/m); from the run's stability checks, ``wall_penetration_checks``
(the checks that found a fluid particle through a wall's first row: one squeezed out under the landing block).
"""
import numpy as np

REST_SPEED = 0.01  # the rest: the block's speed under this fraction of its peak, to the end of the run
LAND = 0.1  # solid spacings: the face this close to the floor has landed


def _parts(cfg):
    """(body, the bottom face's probes left to right, the inner probe, the load probe or None)."""
    force = next((n for n, p in cfg.probes.items() if p.kind == "fluid_force"), None)
    pts = [(n, p) for n, p in cfg.probes.items() if p.kind == "solid_point"]
    if not pts:
        raise ValueError("benchmark sinking_block: solid_point probes on the block are needed")
    body = cfg.probes[force].body if force else pts[0][1].body
    pts = [(n, p.at) for n, p in pts if p.body == body]
    y0 = min(a[1] for _, a in pts)
    face = sorted([(a[0], n, a) for n, a in pts if abs(a[1] - y0) < 1e-12])
    inner = [(a[1] - y0, n, a) for n, a in pts if a[1] - y0 > 1e-12]
    if len(face) < 2 or not inner:
        raise ValueError(f"benchmark sinking_block: two solid_point probes on {body}'s bottom face and one above "
                         "them inside it are needed")
    return body, [(n, a) for _, n, a in face], max(inner)[1:], force


def floor(cfg, body):
    """The height of the floor under the body: the highest inner face (a box_outline's min y) of a tank whose
    inner box holds the body's centre."""
    b = cfg.solids[body].shape.bounds()
    cx = 0.5 * (b.min[0] + b.max[0])
    cy = 0.5 * (b.min[1] + b.max[1])
    tops = [w.shape.box_outline.min[1] for w in cfg.walls.values() if w.shape.kind == "box_outline"
            and w.shape.box_outline.min[0] < cx < w.shape.box_outline.max[0] and w.shape.box_outline.min[1] < cy]
    if not tops:
        raise ValueError(f"benchmark sinking_block: no tank (a box_outline wall) under {body}")
    return float(max(tops))


def theory(cfg):
    """(floor height, net weight (rho_s - rho_f) |g| W H [N/m], block height, block width)."""
    body, _, _, _ = _parts(cfg)
    s = cfg.solids[body]
    b = s.shape.bounds()
    W, H = float(b.max[0] - b.min[0]), float(b.max[1] - b.min[1])
    rho_f = next(iter(cfg.fluids.values())).density if cfg.fluids else 0.0
    g = float(np.hypot(*cfg.gravity))
    return floor(cfg, body), (s.material.density - rho_f) * g * W * H, H, W


def series(cfg, probes):
    """(t, the bottom face's height at each face probe (k, n), the inner probe's position (n, 2), the face's
    tilt in degrees, the vertical load or None)."""
    _, face, (inner, at), force = _parts(cfg)
    t = np.asarray(probes["t"], float)
    ys = np.array([a[1] + np.asarray(probes[f"{n}_uy"], float) for n, a in face])
    xs = np.array([a[0] + np.asarray(probes[f"{n}_ux"], float) for n, a in face])
    c = np.stack([at[0] + np.asarray(probes[f"{inner}_ux"], float),
                  at[1] + np.asarray(probes[f"{inner}_uy"], float)], axis=1)
    tilt = np.degrees(np.arctan2(ys[-1] - ys[0], xs[-1] - xs[0]))
    load = np.asarray(probes[f"{force}_fy"], float) if force else None
    return t, ys, c, tilt, load


def rest_start(t, c):
    """The index of the first sample after which the speed |dc/dt| stays under REST_SPEED of its peak; None
    when the last samples move faster (no rest) or there are fewer than three samples."""
    if len(t) < 3:
        return None
    keep = np.concatenate([[True], np.diff(t) > 0])  # a repeated time (a sample at a restart) once
    t, c = t[keep], c[keep]
    speed = np.hypot(*np.gradient(c, t, axis=0).T)
    fast = np.flatnonzero(speed >= REST_SPEED * speed.max())
    k = int(fast[-1]) + 1 if len(fast) else 0
    if k >= len(t):
        return None
    return int(np.flatnonzero(keep)[k]), float(speed.max())


def metrics(cfg, probes, sim):
    y_floor, net, _, _ = theory(cfg)
    out = {"net_weight": net, "floor": y_floor}
    if sim is not None:  # a fluid particle squeezed through the floor under the landing block
        out["wall_penetration_checks"] = int(sim.wall_penetration_checks)
    t, ys, c, tilt, load = series(cfg, probes)
    if len(t) == 0:
        return out
    sdx = float(cfg.solid_dx)
    gap = ys - y_floor
    out["penetration_max"] = float(max(0.0, -gap.min()) / sdx)
    landed = np.flatnonzero(gap.min(axis=0) < LAND * sdx)
    if len(landed):
        out["t_land"] = float(t[landed[0]])
    rest = rest_start(t, c)
    if rest is None:
        return out
    k, vmax = rest
    r = slice(k, None)
    out["sink_speed_max"] = vmax
    out["rest_start"] = float(t[k])
    out["rest_window"] = float(t[-1] - t[k])
    out["rest_motion"] = float(np.hypot(*(c[r] - c[k]).T).max())
    out["rest_gap"] = float(gap[:, r].mean() / sdx)
    out["rest_gap_mm"] = float(gap[:, r].mean() * 1000.0)
    out["rest_tilt_deg"] = float(np.abs(tilt[r]).max())
    if load is not None:
        out["rest_load"] = float(load[r].mean())
    return out


def figures(run_dir, cfg, probes, sim, summary):
    from pathlib import Path
    from ..render import legend_outside, new_figure, save_figure
    y_floor, net, H, _ = theory(cfg)
    t, ys, c, tilt, load = series(cfg, probes)
    m = metrics(cfg, probes, sim)
    sdx = float(cfg.solid_dx)
    fig, (ax0, ax1) = new_figure(1, 2, figsize=(11, 4.4), dpi=110)
    ax0.plot(t, (ys.min(axis=0) - y_floor) * 1000.0, "r-", lw=1.2, label="bottom face, lowest probe (SPH)")
    ax0.plot(t, (c[:, 1] - y_floor) * 1000.0 - H * 500.0, "b--", lw=1.0, label="inner probe less H/2 (SPH)")
    ax0.axhline(0.0, color="k", ls="-", lw=1.0, label="the floor's face (theory at rest)")
    ax0.axhline(-0.5 * sdx * 1000.0, color="k", ls=":", lw=1.0, label="a particle's centre through the floor")
    ax0.set_xlabel("t [s]")
    ax0.set_ylabel("height over the floor [mm]")
    ax0.set_title("the block sinks and lands", fontsize=9)
    ax0.grid(alpha=0.3)
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("bottom face over the floor [solid spacings]")
    ax1.set_title("on the floor: the face's height (zoomed)", fontsize=9)
    ax1.grid(alpha=0.3)
    for k in range(len(ys)):
        ax1.plot(t, (ys[k] - y_floor) / sdx, lw=0.8, label=f"bottom face probe {k + 1}")
    ax1.axhline(0.0, color="k", lw=1.0)
    ax1.axhline(-0.5, color="k", ls=":", lw=1.0)
    ax1.set_ylim(-0.6, 0.6)
    if "rest_start" in m:
        for ax in (ax0, ax1):
            ax.axvspan(m["rest_start"], t[-1], color="C0", alpha=0.08, label="at rest (found from the run)")
    legend_outside(fig, (ax0, ax1), ncols=3)
    path = Path(run_dir) / "sinking_block.png"
    save_figure(fig, path, dpi=fig.dpi)
    return [path]
