"""The figure path (matplotlib): ``draw_particles`` draws a snapshot on an axis (every paper-figure
mirror uses it), ``snapshot_sheet`` lays several snapshots out as panels of one figure (paper
Fig. 7), ``field_panels`` draws one snapshot once per field; ``save_figure`` writes atomically.

Every figure of the package: one font (``fields.STYLE``, set on import of this module), made by
``new_figure`` (constrained layout), its legend outside the axes (``legend_outside``), its colour bars
from ``colorbar`` (a short unit, five ticks) over the colour range of ``fields.colour_limits``."""
import math
import os
from pathlib import Path

import numpy as np

from .fields import (CLAMP_GREY, CLASS_COLOURS, CLASS_NAMES, FIELD_CMAPS, FIELD_LABELS, FLUID_FLAT,
                     SOLID_FLAT, SOLID_OVERLAY_CMAP, WALL_GREY, ZONE_TINT, class_legend_handles, coloured_values,
                     field_values, snapshots_limits, unit_scale, use_style)

use_style()


def _default_limits(field, vals, vmin, vmax, scale=None):
    """(vmin, vmax) as given, else the colour range rule over vals (fields.colour_limits)."""
    if vmin is None and vmax is None:
        return snapshots_limits(field, [vals], scale)
    return vmin, vmax


# ---- the figures' common parts: figure, legend, colour bar --------------------------------------
def new_figure(nrows=1, ncols=1, **kw):
    """plt.subplots in the package's style with constrained layout (room for legends outside)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    use_style()
    kw.setdefault("layout", "constrained")
    return plt.subplots(nrows, ncols, **kw)


def legend_outside(fig, axes=None, ncols=None, fontsize=8):
    """One legend of the axes' labelled artists (each label once) below the axes, off the data."""
    axes = np.atleast_1d(axes if axes is not None else fig.axes).ravel()
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if not handles:
        return None
    n = ncols or min(len(labels), 3)
    return fig.legend(handles, labels, loc="outside lower center", ncols=n, fontsize=fontsize, frameon=False)


def add_colorbar(fig, mappable, ax, label, orientation="vertical", **kw):
    """A colour bar whose unit keeps its tick labels short (fields.unit_scale) with at most five ticks."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator
    lo, hi = mappable.get_clim()
    label, f = unit_scale(label, lo, hi)
    cb = fig.colorbar(mappable, ax=ax, orientation=orientation, **kw)
    cb.locator = MaxNLocator(5 if orientation == "vertical" else 4)
    cb.formatter = FuncFormatter(lambda v, _: f"{v * f:g}")
    cb.update_ticks()
    cb.set_label(label)
    return cb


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


def _scatter_field(ax, x, vals, field, s, cmap, vmin, vmax, scale=None):
    """The particles coloured by `field`: categorical colours for particle_class, else a colormap."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    if field == "particle_class":
        cm = ListedColormap(np.array(CLASS_COLOURS) / 255.0)
        return ax.scatter(x[:, 0], x[:, 1], s=s, c=vals, cmap=cm,
                          norm=BoundaryNorm(np.arange(len(CLASS_NAMES) + 1) - 0.5, cm.N), linewidths=0)
    lo, hi = _default_limits(field, vals, vmin, vmax, scale)
    return ax.scatter(x[:, 0], x[:, 1], s=s, c=vals, cmap=cmap or FIELD_CMAPS[field],
                      vmin=lo, vmax=hi, linewidths=0)


def _axis_key(ax, sc, field):
    """The class legend (particle_class, below the figure) or the colour bar of `field` next to one axis."""
    if field == "particle_class":
        ax.figure.legend(handles=class_legend_handles(), loc="outside lower center", ncols=len(CLASS_NAMES),
                         fontsize=8, frameon=False)
    else:
        add_colorbar(ax.figure, sc, ax, FIELD_LABELS[field][2], shrink=0.8)


def draw_particles(ax, parts, field, dx, cmap=None, vmin=None, vmax=None, colorbar=True,
                   solid_field=None, extent=None, solid_vmin=None, solid_vmax=None, scale=None, skip=()):
    """Draw walls (grey), fluid and solid particles. `field` colours its phase; the other phase is
    drawn in a flat colour unless `solid_field` names a solid field too (in SOLID_OVERLAY_CMAP, apart
    from the fluid's colormap), or it is left out (`skip`: phases not drawn, e.g. ("fluid",) for a
    figure of the solid's stress). Marker size ~ dx.

    extent (x0, y0, x1, y1): axis limits (default: limits the caller set on `ax`, else the
    particles' bounding box + dx). cmap default: the field's own (FIELD_CMAPS). Without vmin / vmax
    the range is the colour range rule over this snapshot (fields.colour_limits; `scale` the field's
    physical scale); particle_class draws categorical colours with a legend. Returns the main
    scatter (or None)."""
    s = _fit_axes(ax, parts, dx, extent)
    if "wall" in parts and len(parts["wall"]["x"]) and "wall" not in skip:
        w = parts["wall"]["x"]
        ax.scatter(w[:, 0], w[:, 1], s=s, c=[np.array(WALL_GREY) / 255.0], marker="s", linewidths=0)
    sc_main = None
    phase, vals = field_values(parts, field) if field in FIELD_LABELS else (None, None)
    for ph in ("fluid", "solid"):
        if ph not in parts or ph in skip:
            continue
        x = parts[ph]["x"]
        v = vals if ph == phase else None
        if ph == "solid" and np.any(parts[ph].get("clamped", 0)):  # clamps in dark grey, as in frames
            cl = np.asarray(parts[ph]["clamped"], bool)
            ax.scatter(x[cl, 0], x[cl, 1], s=s, c=[np.array(CLAMP_GREY) / 255.0], marker="s", linewidths=0)
            x, v = x[~cl], (v[~cl] if v is not None else None)
        if ph == phase and v is not None:
            vals = v
            sc_main = _scatter_field(ax, x, vals, field, s, cmap, vmin, vmax, scale)
        elif ph == "solid" and solid_field is not None:
            sv = coloured_values(parts, solid_field)
            lo, hi = _default_limits(solid_field, sv, solid_vmin, solid_vmax)
            sc = ax.scatter(x[:, 0], x[:, 1], s=s, c=sv, cmap=SOLID_OVERLAY_CMAP, vmin=lo, vmax=hi, linewidths=0)
            if colorbar:
                add_colorbar(ax.figure, sc, ax, "solid: " + FIELD_LABELS[solid_field][2], shrink=0.8)
        else:
            rgb = np.array(FLUID_FLAT if ph == "fluid" else SOLID_FLAT) / 255.0
            ax.scatter(x[:, 0], x[:, 1], s=s, c=[rgb], linewidths=0)
    if sc_main is not None and colorbar:
        _axis_key(ax, sc_main, field)
    ax._particle_dx = dx  # save_figure sizes these markers again on the final layout
    for c in ax.collections:
        c._particle_marker = True
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return sc_main


def _aspect_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible() and not hasattr(ax, "_colorbar") and ax.get_aspect() != "auto"]


def _layout_holds(fig):
    """Every equal-aspect axes as wide as its layout box (its width still sets its height), every part of
    the figure (each axes with its labels, the colour bars, the title) inside it, and no two overlapping."""
    if not all(ax.get_position().width >= 0.995 * ax.get_position(original=True).width for ax in _aspect_axes(fig)):
        return False
    r = fig.canvas.get_renderer()
    boxes = [ax.get_tightbbox(r) for ax in fig.axes if ax.get_visible()]
    texts = {id(t): t for t in list(fig.texts) + [getattr(fig, "_suptitle", None)] if t is not None}
    boxes += [t.get_window_extent(r) for t in texts.values() if t.get_visible() and t.get_text()]
    f = fig.bbox
    if any(b.x0 < f.x0 - 0.5 or b.y0 < f.y0 - 0.5 or b.x1 > f.x1 + 0.5 or b.y1 > f.y1 + 0.5 for b in boxes):
        return False
    return not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def _trim_aspect_slack(fig):
    """Shorten a constrained-layout figure by the height its equal-aspect axes leave unused (their
    width sets their height, and the rest would be blank bands above and below the panels), never so
    far that an axes' height would set its width; then size the particle markers to the final axes."""
    if fig.get_layout_engine() is None or not _aspect_axes(fig):
        return
    fig.canvas.draw()
    rows = {}
    for ax in _aspect_axes(fig):
        o, a = ax.get_position(original=True), ax.get_position()
        key = round(o.y0, 3)
        rows[key] = min(rows.get(key, 1.0), o.height - a.height)
    slack = sum(rows.values())
    w, h = fig.get_size_inches()
    if slack > 0.02:
        lo, hi = h * (1.0 - 0.97 * slack), h  # hi: a height known to keep every width
        for _ in range(6):
            fig.set_size_inches(w, lo)
            fig.canvas.draw()
            if _layout_holds(fig):
                break
            lo, hi = 0.5 * (lo + hi), hi
        else:
            fig.set_size_inches(w, hi)
            fig.canvas.draw()
    for ax in _aspect_axes(fig):  # markers one dx wide on the axes as laid out
        dx = getattr(ax, "_particle_dx", None)
        if dx is None:
            continue
        bbox = ax.get_window_extent()
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        ppm = min(bbox.width / abs(x1 - x0), bbox.height / abs(y1 - y0)) * 72.0 / fig.dpi
        for c in ax.collections:
            if getattr(c, "_particle_marker", False):
                c.set_sizes([max((dx * ppm) ** 2, 0.05)])


def finish_figure(fig, dpi=130, title=None):
    """The last touches before a figure is written: its title, the output's dpi (the layout is checked
    at the resolution it is written at), the blank height of equal-aspect panels trimmed."""
    if title:
        fig.suptitle(title)
    fig.set_dpi(dpi)
    _trim_aspect_slack(fig)
    return fig


def save_figure(fig, path, dpi=130, title=None):
    """Save a matplotlib figure atomically (temporary name, then rename) and close it, after
    ``finish_figure``."""
    import matplotlib.pyplot as plt
    finish_figure(fig, dpi, title)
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


def shared_limits(items, field, scale=None):
    """The colour range rule (fields.colour_limits) of `field` over every snapshot in [(parts, t)],
    the values a figure colours (clamps left out)."""
    return snapshots_limits(field, [coloured_values(p, field) for p, _ in items], scale)


def _bar_mappable(field, lo, hi, cmap=None):
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    return ScalarMappable(Normalize(lo, hi), colormaps[cmap or FIELD_CMAPS[field]])


def _figure_keys(fig, axes, field, limits, solid_field, solid_limits):
    """The keys shared by every panel, below them: the class legend or the colour bar of `field`, and
    the colour bar of `solid_field` (when given)."""
    if field == "particle_class":
        fig.legend(handles=class_legend_handles(), loc="outside lower center", ncols=len(CLASS_NAMES),
                   fontsize=8, frameon=False)
    elif limits is not None:
        add_colorbar(fig, _bar_mappable(field, *limits), axes, FIELD_LABELS[field][2], orientation="horizontal",
                     location="bottom", shrink=0.45 if solid_field is not None else 0.6, aspect=35, pad=0.02)
    if solid_field is not None:
        add_colorbar(fig, _bar_mappable(solid_field, *solid_limits, SOLID_OVERLAY_CMAP), axes,
                     "solid: " + FIELD_LABELS[solid_field][2], orientation="horizontal", location="bottom",
                     shrink=0.45, aspect=35, pad=0.02)


def snapshot_sheet(path, snapshots, field, dx, ncols=3, titles=None, extent=None, vmin=None, vmax=None,
                   panel_width=3.2, suptitle=None, dpi=130, solid_field=None, scale=None, bands=()):
    """One figure of several particle snapshots as panels with one shared colour range and colour bar
    below them (paper Fig. 7: gate snapshots every 0.04 s). snapshots: list of particle dicts (or
    (parts, t)); titles default to "t = ... s" when times are given. The range: vmin / vmax, else the
    colour range rule over the snapshots (`scale` the field's physical scale). `solid_field` colours
    the solid too, with its own shared range and a second colour bar; `bands` (polygons in metres, the damping
    zones: fields.damping_bands) are drawn behind the particles in ZONE_TINT. Returns the path written."""
    items = [s if isinstance(s, tuple) else (s, None) for s in snapshots]
    if not items:
        raise ValueError("snapshot_sheet: no snapshots")
    if extent is None:
        extent = _shared_extent(items, dx)
    if vmin is None and vmax is None and field != "particle_class":
        vmin, vmax = shared_limits(items, field, scale)
    slim = shared_limits(items, solid_field) if solid_field is not None else None
    ncols = max(1, min(ncols, len(items)))
    nrows = int(math.ceil(len(items) / ncols))
    aspect = (extent[3] - extent[1]) / (extent[2] - extent[0])
    keys = 0.9 if field != "particle_class" else 0.5
    fig, axes = new_figure(nrows, ncols, figsize=(panel_width * ncols + 0.6,
                                                  (panel_width * aspect + 0.55) * nrows + keys + 0.4 * bool(suptitle)),
                           squeeze=False)
    drawn = []
    for k, ax in enumerate(axes.flat):
        if k >= len(items):
            ax.set_visible(False)
            continue
        parts, t = items[k]
        draw_particles(ax, parts, field, dx, vmin=vmin, vmax=vmax, colorbar=False, extent=extent,
                       solid_field=solid_field, solid_vmin=None if slim is None else slim[0],
                       solid_vmax=None if slim is None else slim[1])
        drawn.append(ax)
        for poly in bands:
            from matplotlib.patches import Polygon
            ax.add_patch(Polygon(poly, closed=True, facecolor=np.array(ZONE_TINT) / 255.0, edgecolor="none", zorder=0))
        title = titles[k] if titles is not None else (f"t = {t:.2f} s" if t is not None else None)
        if title:
            ax.set_title(title, fontsize=9)
        if k % ncols:
            ax.set_ylabel("")
        if k < len(items) - ncols:
            ax.set_xlabel("")
    _figure_keys(fig, drawn, field, (vmin, vmax) if field != "particle_class" else None, solid_field, slim)
    return save_figure(fig, path, dpi, suptitle)


def field_panels(path, parts, fields, dx, extent=None, title=None, panel_width=4.5, dpi=130, ranges=None, t=None,
                 scales=None, skip=()):
    """One snapshot drawn once per field, side by side, each panel with its own colour bar below it
    (paper Fig. 5: uy and sigma_xx at maximum deflection; Fig. 8: sigma_xx and sigma_yy at t = 0.14 s;
    Fig. 11: ["pressure", "von_mises"]). ranges: {field: (vmin, vmax)}, else the colour range rule over
    the snapshot (scales: {field: physical scale}); skip: phases left out (a solid's stress without the
    water). Returns the path."""
    x0, y0, x1, y1 = extent if extent is not None else _data_extent(parts, dx)
    aspect = (y1 - y0) / (x1 - x0)
    n = len(fields)
    fig, axes = new_figure(1, n, figsize=(panel_width * n + 0.5, panel_width * aspect + 1.9), squeeze=False)
    for ax, f in zip(axes[0], fields):
        lo, hi = (ranges or {}).get(f, (None, None))
        sc = draw_particles(ax, parts, f, dx, vmin=lo, vmax=hi, extent=(x0, y0, x1, y1), colorbar=False,
                            scale=(scales or {}).get(f), skip=skip)
        if sc is not None:
            add_colorbar(fig, sc, ax, FIELD_LABELS[f][2], orientation="horizontal", location="bottom",
                         shrink=0.8, aspect=30)
        if t is not None:
            ax.set_title(f"t = {t:.3f} s", fontsize=9)
    return save_figure(fig, path, dpi, title)
