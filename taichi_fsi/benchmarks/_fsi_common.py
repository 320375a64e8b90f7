"""Shared pieces of the FSI benchmarks: reference curves and RMS against them (gate, baffle), whole periods of a
swing (floating block, plate)."""
import numpy as np

from ..reference import listing, load


def curves(folder, component):
    """{label: (t, value)} of the reference files in a folder for one displacement component
    ('x' or 'y'); a file with two value columns gives two curves."""
    out = {}
    for name in listing(folder):
        if f"_{component}_displacement" not in name:
            continue
        d = load(f"{folder}/{name}")
        t = d[d.names[0]]
        o = np.argsort(t, kind="stable")
        stem = name.replace(f"_{component}_displacement.csv", "")
        vals = d.names[1:]
        for v in vals:
            label = stem if len(vals) == 1 else v.replace(f"{component}_displacement_", "").replace("_m", "")
            out[label] = (t[o], d[v][o])
    return out


def rms_against(t, u, t_ref, u_ref, t_range):
    """RMS of u(t) (interpolated) minus u_ref at the reference times inside t_range and inside
    the span of t. Returns (rms, number of points)."""
    t, u = np.asarray(t, float), np.asarray(u, float)
    m = (t_ref >= t_range[0]) & (t_ref <= t_range[1]) & (t_ref >= t.min()) & (t_ref <= t.max())
    if not np.any(m):
        return float("nan"), 0
    d = np.interp(t_ref[m], t, u) - u_ref[m]
    return float(np.sqrt(np.mean(d ** 2))), int(m.sum())


def peak(t, u):
    i = int(np.argmax(u))
    return float(u[i]), float(t[i])


def time_series_figure(path, t, series, refs, ylabel, title, t_max=None):
    """Simulation curve(s) over reference curves (experiment dots, numerical lines)."""
    from ..render import legend_outside, new_figure, save_figure
    fig, ax = new_figure(figsize=(6.4, 4.8), dpi=120)
    for label, (tr, ur) in refs.items():
        if "experiment" in label:
            ax.plot(tr, 1000 * ur, "ks", ms=5, label=label.replace("_", " "))
        else:
            ax.plot(tr, 1000 * ur, "--", lw=1.2, label=label.replace("_", " "))
    for label, u in series.items():
        ax.plot(t, 1000 * np.asarray(u), "r-", lw=2, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    if t_max:
        ax.set_xlim(0, t_max)
        shown = [1000 * np.asarray(u)[(np.asarray(tr) >= 0) & (np.asarray(tr) <= t_max)]
                 for tr, u in list(refs.values()) + [(t, u) for u in series.values()]]
        shown = np.concatenate([v[np.isfinite(v)] for v in shown] + [np.zeros(1)])
        pad = 0.05 * (shown.max() - shown.min()) or 1.0
        ax.set_ylim(shown.min() - pad, shown.max() + pad)  # the curves inside the time axis only
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    legend_outside(fig, ax, ncols=3, fontsize=7)
    save_figure(fig, path, dpi=fig.dpi)  # atomic: temporary name, then rename
    return path


def live_plot(folder, probe, cfg, probes):
    """The playground's plot of a body's tip u_x in mm against the folder's reference curves."""
    curves_ = [(k.replace("_", " "), t, 1000 * u, "experiment" if "experiment" in k else "reference")
               for k, (t, u) in curves(folder, "x").items()]
    col = f"{probe}_ux"
    if col in probes:
        curves_.append((f"{probe} u_x (this run)", probes["t"], 1000 * np.asarray(probes[col]), "run"))
    return {"xlabel": "t [s]", "ylabel": f"{probe} u_x [mm]", "curves": curves_}


def whole_periods(t, w):
    """(the slice of samples, the mean period) of the whole periods of w's swing about its mean: from the first to the
    last crossing of the mean in one direction (the first sample at or above it going up, below it going down),
    whichever direction spans longer; None with fewer than two crossings in either. A mean over a fraction of a
    period more than a whole number is biased by that fraction; over the slice it is not."""
    c = w - w.mean()
    up = np.flatnonzero((c[:-1] < 0) & (c[1:] >= 0)) + 1
    down = np.flatnonzero((c[:-1] >= 0) & (c[1:] < 0)) + 1
    spans = [k for k in (up, down) if len(k) >= 2]
    if not spans:
        return None
    k = max(spans, key=lambda k: t[k[-1]] - t[k[0]])
    return slice(k[0], k[-1]), float((t[k[-1]] - t[k[0]]) / (len(k) - 1))
