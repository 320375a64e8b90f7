"""A plate clamped at both ends under a still water column bends to its static deflection (issue 43).

Theory (from the scene): the plate of length L between its clamps' faces, thickness t, density rho_s, E and
nu carries the water's weight per length, rho_f |g| H (H the water's depth over it: the fluid box's top less
the plate's top), and its own, rho_s |g| t: q = rho_f |g| H + rho_s |g| t. A clamped-clamped plate in plane
strain bends at mid-span by

    w_bending = q L^4 / (384 D),   D = E t^3 / (12 (1 - nu^2)),

and Timoshenko's shear adds w_shear = q L^2 / (8 kappa G t), kappa = 5/6, G = E / (2 (1 + nu)) (the shear
force q x of each half-span over kappa G t, integrated). The water's vertical load on the plate is its
weight, rho_f |g| H L (N/m).

The load arrives at once (the water and the plate start at rest), and the plate and the column it carries
ring about the static deflection at their first mode. The scene damps that ringing with the plate's Rayleigh
damping (``solids.<name>.damping``, a force proportional to each particle's velocity: none at rest, so the
deflection it settles at is the undamped plate's), and the static deflection is the mean over the last
third of the run (``WINDOW``); the swing left there is shown, and where the window holds whole periods of
what ringing is left (two crossings of the mean in one direction, as the floating block reads its bob) the
mean over those whole periods is shown beside it.

Probes: a ``solid_point`` probe at mid-span (the one nearest the middle of the plate in x), the
``fluid_force`` probe on the plate. Metrics: ``deflection`` (m, downward positive), ``deflection_error``
(against w_bending, the bound), ``deflection_error_timoshenko`` (against w_bending + w_shear),
``shear_fraction`` (w_shear / w_bending), ``w_bending``, ``w_shear``, ``q``, ``swing`` (max - min of the
deflection over the window, over the deflection), ``deflection_error_periods``, ``load_error`` (the mean
vertical load over the window against the water's weight), ``load_mean``, ``water_weight``.
"""
import numpy as np

from ._fsi_common import whole_periods

WINDOW = 1.0 / 3.0  # the static deflection: the mean over this last fraction of the run
KAPPA = 5.0 / 6.0  # Timoshenko's shear coefficient of a rectangular section


def _parts(cfg):
    """(body, its clamps' inner faces (x_left, x_right), its mid-span probe, its load probe)."""
    force = next((n for n, p in cfg.probes.items() if p.kind == "fluid_force"), None)
    if force is None:
        raise ValueError("benchmark hydrostatic_plate: a fluid_force probe on the plate is needed")
    body = cfg.probes[force].body
    s = cfg.solids[body]
    b = s.shape.bounds()
    x0, x1 = float(b.min[0]), float(b.max[0])
    pts = [(abs(p.at[0] - 0.5 * (x0 + x1)), n) for n, p in cfg.probes.items()
           if p.kind == "solid_point" and p.body == body]
    if not pts:
        raise ValueError(f"benchmark hydrostatic_plate: a solid_point probe at {body}'s mid-span is needed")
    return body, (x0, x1), min(pts)[1], force


def theory(cfg):
    """{"L", "t", "H", "q", "D", "w_bending", "w_shear", "water_weight"} from the scene."""
    body, (x0, x1), _, _ = _parts(cfg)
    s = cfg.solids[body]
    b = s.shape.bounds()
    L, t = x1 - x0, float(b.max[1] - b.min[1])
    fluid = next(iter(cfg.fluids.values()))
    H = float(fluid.shape.bounds().max[1] - b.max[1])
    g = float(np.hypot(*cfg.gravity))
    m = s.material
    q = fluid.density * g * H + m.density * g * t
    D = m.youngs_modulus * t ** 3 / (12.0 * (1.0 - m.poisson ** 2))
    G = m.youngs_modulus / (2.0 * (1.0 + m.poisson))
    return {"L": L, "t": t, "H": H, "q": q, "D": D, "w_bending": q * L ** 4 / (384.0 * D),
            "w_shear": q * L ** 2 / (8.0 * KAPPA * G * t), "water_weight": fluid.density * g * H * L}


def series(cfg, probes):
    """(t, mid-span deflection (downward positive), vertical load)."""
    _, _, mid, force = _parts(cfg)
    return (np.asarray(probes["t"], float), -np.asarray(probes[f"{mid}_uy"], float),
            np.asarray(probes[f"{force}_fy"], float))


def metrics(cfg, probes, sim):
    th = theory(cfg)
    wb, ws = th["w_bending"], th["w_shear"]
    out = {"w_bending": wb, "w_shear": ws, "shear_fraction": ws / wb, "q": th["q"], "water_weight": th["water_weight"]}
    t, w, load = series(cfg, probes)
    if len(t) == 0:
        return out
    last = t >= t[-1] - WINDOW * (t[-1] - t[0]) - 1e-12
    out["averaged_from_s"] = float(t[last][0])
    wm = float(w[last].mean())
    out["deflection"] = wm
    out["deflection_error"] = wm / wb - 1.0
    out["deflection_error_timoshenko"] = wm / (wb + ws) - 1.0
    out["swing"] = float(np.ptp(w[last]) / abs(wm)) if wm else float("inf")
    wp = whole_periods(t[last], w[last])
    if wp is not None:
        out["deflection_error_periods"] = float(w[last][wp[0]].mean()) / wb - 1.0
    out["load_mean"] = float(load[last].mean())
    out["load_error"] = -out["load_mean"] / th["water_weight"] - 1.0
    return out


def figures(run_dir, cfg, probes, sim, summary):
    from pathlib import Path
    from ..render import legend_outside, new_figure, save_figure
    th = theory(cfg)
    wb, ws = th["w_bending"], th["w_shear"]
    t, w, load = series(cfg, probes)
    fig, (ax0, ax1) = new_figure(1, 2, figsize=(11, 4.4), dpi=110)
    ax0.plot(t, w * 1000.0, "r-", lw=1.0, label="mid-span deflection (SPH)")
    ax0.axhline(wb * 1000.0, color="k", ls="--", label=r"$q L^4 / (384 D)$")
    ax0.axhline((wb + ws) * 1000.0, color="k", ls=":", label="with Timoshenko's shear")
    ax0.axhspan(0.95 * wb * 1000.0, 1.05 * wb * 1000.0, color="0.85", label="5 % band")
    ax0.set_xlabel("t [s]")
    ax0.set_ylabel("deflection [mm] (downward)")
    ax0.set_title("the plate's mid-span under the water column", fontsize=9)
    ax0.grid(alpha=0.3)
    ax1.plot(t, -load, "b-", lw=0.6, label="the water's vertical load, downward (SPH)")
    ax1.axhline(th["water_weight"], color="k", ls="--", label=r"the water's weight $\rho_f g H L$")
    ax1.set_ylim(0.0, 2.0 * th["water_weight"])
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("load [N/m]")
    ax1.set_title("the water's load on the plate", fontsize=9)
    ax1.grid(alpha=0.3)
    if len(t):
        t0 = t[-1] - WINDOW * (t[-1] - t[0])
        for ax in (ax0, ax1):
            ax.axvspan(t0, t[-1], color="C0", alpha=0.08, label="averaged (last third)")
    legend_outside(fig, (ax0, ax1), ncols=3)
    path = Path(run_dir) / "hydrostatic_plate.png"
    save_figure(fig, path, dpi=fig.dpi)
    return [path]
