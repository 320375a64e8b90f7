"""The figure path (matplotlib): ``draw_particles`` draws a snapshot on an axis (every paper-figure
mirror uses it), ``snapshot_sheet`` lays several snapshots out as panels of one figure (paper
Fig. 7), ``field_panels`` draws one snapshot once per field; ``save_figure`` writes atomically."""
import math
import os
from pathlib import Path

import numpy as np

from .fields import (CLAMP_GREY, CLASS_COLOURS, CLASS_NAMES, FIELD_CMAPS, FIELD_LABELS, FLUID_FLAT,
                     SIGNED_FIELDS, SOLID_FLAT, WALL_GREY, class_legend_handles, field_values)


def _default_limits(field, vals, vmin, vmax):
    if field in SIGNED_FIELDS and vals is not None and len(vals) and vmin is None and vmax is None:
        m = float(np.nanmax(np.abs(vals))) or 1.0
        return -m, m
    return vmin, vmax


def _data_extent(parts, pad):
    xs = [d["x"] for d in parts.values() if len(d["x"])]
    x = np.concatenate(xs, axis=0)
    lo, hi = np.nanmin(x, axis=0) - pad, np.nanmax(x, axis=0) + pad
    return lo[0], lo[1], hi[0], hi[1]


# ---- one snapshot on one axis -------------------------------------------------------------------
def _fit_axes(ax, parts, dx, extent):
    """Fix the axis limits (extent, else the limits the caller set, else the particles' bounding
    box + dx) at equal aspect; returns the marker area in points^2 of a marker one dx wide."""
    ax.set_aspect("equal")
    if extent is None and not (ax.get_autoscalex_on() or ax.get_autoscaley_on()):
        extent = (*ax.get_xlim(), *ax.get_ylim())  # limits the caller set
        extent = (extent[0], extent[2], extent[1], extent[3])
    x0, y0, x1, y1 = extent if extent is not None else _data_extent(parts, dx)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_autoscale_on(False)
    ax.apply_aspect()
    bbox = ax.get_window_extent()
    ppm = min(bbox.width / max(x1 - x0, 1e-12), bbox.height / max(y1 - y0, 1e-12)) * 72.0 / ax.figure.dpi
    return max((dx * ppm) ** 2, 0.05)


def _scatter_field(ax, x, vals, field, s, cmap, vmin, vmax):
    """The particles coloured by `field`: categorical colours for particle_class, else a colormap."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    if field == "particle_class":
        cm = ListedColormap(np.array(CLASS_COLOURS) / 255.0)
        return ax.scatter(x[:, 0], x[:, 1], s=s, c=vals, cmap=cm,
                          norm=BoundaryNorm(np.arange(len(CLASS_NAMES) + 1) - 0.5, cm.N), linewidths=0)
    lo, hi = _default_limits(field, vals, vmin, vmax)
    return ax.scatter(x[:, 0], x[:, 1], s=s, c=vals, cmap=cmap or FIELD_CMAPS[field],
                      vmin=lo, vmax=hi, linewidths=0)


def _axis_key(ax, sc, field):
    """The class legend (particle_class) or the colour bar of `field` next to one axis."""
    import matplotlib.pyplot as plt
    if field == "particle_class":
        ax.legend(handles=class_legend_handles(), loc="upper right", fontsize=7)
    else:
        plt.colorbar(sc, ax=ax, label=FIELD_LABELS[field][2], shrink=0.8)


def draw_particles(ax, parts, field, dx, cmap=None, vmin=None, vmax=None, colorbar=True,
                   solid_field=None, extent=None, solid_vmin=None, solid_vmax=None):
    """Draw walls (grey), fluid and solid particles. `field` colours its phase; the other phase is
    drawn in a flat colour unless `solid_field` names a solid field too. Marker size ~ dx.

    extent (x0, y0, x1, y1): axis limits (default: limits the caller set on `ax`, else the
    particles' bounding box + dx). cmap default:
    the field's own (FIELD_CMAPS); signed fields default to a range symmetric about zero;
    particle_class draws categorical colours with a legend. Returns the main scatter (or None)."""
    import matplotlib.pyplot as plt
    s = _fit_axes(ax, parts, dx, extent)
    if "wall" in parts and len(parts["wall"]["x"]):
        w = parts["wall"]["x"]
        ax.scatter(w[:, 0], w[:, 1], s=s, c=[np.array(WALL_GREY) / 255.0], marker="s", linewidths=0)
    sc_main = None
    phase, vals = field_values(parts, field) if field in FIELD_LABELS else (None, None)
    for ph in ("fluid", "solid"):
        if ph not in parts:
            continue
        x = parts[ph]["x"]
        v = vals if ph == phase else None
        if ph == "solid" and np.any(parts[ph].get("clamped", 0)):  # clamps in dark grey, as in frames
            cl = np.asarray(parts[ph]["clamped"], bool)
            ax.scatter(x[cl, 0], x[cl, 1], s=s, c=[np.array(CLAMP_GREY) / 255.0], marker="s", linewidths=0)
            x, v = x[~cl], (v[~cl] if v is not None else None)
        if ph == phase and v is not None:
            vals = v
            sc_main = _scatter_field(ax, x, vals, field, s, cmap, vmin, vmax)
        elif ph == "solid" and solid_field is not None:
            _, sv = field_values(parts, solid_field)
            sv = sv[~np.asarray(parts[ph].get("clamped", np.zeros(len(sv))), bool)]
            lo, hi = _default_limits(solid_field, sv, solid_vmin, solid_vmax)
            sc = ax.scatter(x[:, 0], x[:, 1], s=s, c=sv, cmap=FIELD_CMAPS[solid_field], vmin=lo, vmax=hi,
                            linewidths=0)
            if colorbar:
                plt.colorbar(sc, ax=ax, label=FIELD_LABELS[solid_field][2], shrink=0.8)
        else:
            rgb = np.array(FLUID_FLAT if ph == "fluid" else SOLID_FLAT) / 255.0
            ax.scatter(x[:, 0], x[:, 1], s=s, c=[rgb], linewidths=0)
    if sc_main is not None and colorbar:
        _axis_key(ax, sc_main, field)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return sc_main


def save_figure(fig, path, dpi=130, title=None):
    """Save a matplotlib figure atomically (temporary name, then rename) and close it."""
    import matplotlib.pyplot as plt
    if title:
        fig.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)
    return path


# ---- several snapshots or fields as panels of one figure ----------------------------------------
def _shared_extent(items, dx):
    """The bounding box (+ dx) of every snapshot in [(parts, t)]."""
    ext = np.array([_data_extent(p, dx) for p, _ in items])
    return ext[:, 0].min(), ext[:, 1].min(), ext[:, 2].max(), ext[:, 3].max()


def _shared_range(items, field):
    """One (vmin, vmax) of `field` over every snapshot in [(parts, t)]: symmetric about zero for
    signed fields, else [min(smallest, 0), largest]."""
    vals = [field_values(p, field)[1] for p, _ in items]
    vals = np.concatenate([v for v in vals if v is not None and len(v)] or [np.zeros(1)])
    lo, hi = _default_limits(field, vals, None, None)
    if lo is None:
        lo, hi = min(float(np.nanmin(vals)), 0.0), float(np.nanmax(vals))
    return lo, hi


def _figure_keys(fig, axes, sc, field, solid_field, svmin, svmax):
    """The keys shared by every panel: the class legend or colour bar of `field` (when a panel drew
    it) and the colour bar of `solid_field` (when given)."""
    if sc is not None:
        if field == "particle_class":
            fig.legend(handles=class_legend_handles(), loc="outside lower center", ncols=len(CLASS_NAMES),
                       fontsize=8)
        else:
            fig.colorbar(sc, ax=axes, label=FIELD_LABELS[field][2], shrink=0.9)
    if solid_field is not None:
        from matplotlib import colormaps
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize
        fig.colorbar(ScalarMappable(Normalize(svmin, svmax), colormaps[FIELD_CMAPS[solid_field]]), ax=axes,
                     label="solid: " + FIELD_LABELS[solid_field][2], shrink=0.9)


def snapshot_sheet(path, snapshots, field, dx, ncols=3, titles=None, extent=None, vmin=None, vmax=None,
                   panel_width=3.2, suptitle=None, dpi=130, solid_field=None):
    """One figure of several particle snapshots as panels with one shared colour range and colour bar
    (paper Fig. 7: gate snapshots every 0.04 s). snapshots: list of particle dicts (or (parts, t));
    titles default to "t = ... s" when times are given. `solid_field` colours the solid too, with
    its own shared range and a second colour bar. Returns the path written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    items = [s if isinstance(s, tuple) else (s, None) for s in snapshots]
    if not items:
        raise ValueError("snapshot_sheet: no snapshots")
    if extent is None:
        extent = _shared_extent(items, dx)
    if vmin is None and vmax is None and field != "particle_class":
        vmin, vmax = _shared_range(items, field)
    svmin = svmax = None
    if solid_field is not None:
        svmin, svmax = _shared_range(items, solid_field)
    ncols = max(1, min(ncols, len(items)))
    nrows = int(math.ceil(len(items) / ncols))
    aspect = (extent[3] - extent[1]) / (extent[2] - extent[0])
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_width * ncols + 1.2 * (1 + (solid_field is not None)),
                                                    (panel_width * aspect + 0.65) * nrows + 0.5),
                             squeeze=False, constrained_layout=True)
    sc = None
    for k, ax in enumerate(axes.flat):
        if k >= len(items):
            ax.set_visible(False)
            continue
        parts, t = items[k]
        s = draw_particles(ax, parts, field, dx, vmin=vmin, vmax=vmax, colorbar=False, extent=extent,
                           solid_field=solid_field, solid_vmin=svmin, solid_vmax=svmax)
        sc = s if s is not None else sc
        title = titles[k] if titles is not None else (f"t = {t:.2f} s" if t is not None else None)
        if title:
            ax.set_title(title, fontsize=9)
        if k % ncols:
            ax.set_ylabel("")
        if k < len(items) - ncols:
            ax.set_xlabel("")
    _figure_keys(fig, axes, sc, field, solid_field, svmin, svmax)
    return save_figure(fig, path, dpi, suptitle)


def field_panels(path, parts, fields, dx, extent=None, title=None, panel_width=4.5, dpi=130, ranges=None, t=None):
    """One snapshot drawn once per field, side by side, each panel with its own colour bar (paper
    Fig. 5: uy and sigma_xx at maximum deflection; Fig. 8: sigma_xx and sigma_yy at t = 0.14 s;
    Fig. 11: ["pressure", "von_mises"]). ranges: {field: (vmin, vmax)}. Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x0, y0, x1, y1 = extent if extent is not None else _data_extent(parts, dx)
    aspect = (y1 - y0) / (x1 - x0)
    n = len(fields)
    fig, axes = plt.subplots(1, n, figsize=(panel_width * n + 0.5, panel_width * aspect + 1.6),
                             squeeze=False, constrained_layout=True)
    for ax, f in zip(axes[0], fields):
        lo, hi = (ranges or {}).get(f, (None, None))
        sc = draw_particles(ax, parts, f, dx, vmin=lo, vmax=hi, extent=(x0, y0, x1, y1), colorbar=False)
        if sc is not None:
            fig.colorbar(sc, ax=ax, orientation="horizontal", label=FIELD_LABELS[f][2], shrink=0.7, aspect=30)
        if t is not None:
            ax.set_title(f"t = {t:.3f} s", fontsize=9)
    return save_figure(fig, path, dpi, title)
