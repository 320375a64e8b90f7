"""Where the surface-band particles of a run sit, and the band ratio over time (a diagnostic).

The shifting ablation's sharpness measure (``surface_band_ratio``, docs/shifting.md) counts
particles with ``chi <= div r < chi + band`` against the free-surface ones (``div r < chi``). This
script reads the ``states/`` of runs made with ``output.states: true`` and prints, per run, the band
ratio at every state and its mean before and after a time; with ``--png`` it draws, for one time,
each run's particles coloured by class (free surface red, band blue, the rest grey), so one can see
whether the band particles form a second layer (a diffuse surface) or sit in the outer row (an
unevenly spaced but single-layer surface).

    python scripts/surface_band.py RUN_DIR [RUN_DIR ...] --at 0.2 --split 0.26 --png band.png
"""
import argparse
import glob
from pathlib import Path

import numpy as np

from taichi_fsi.benchmarks._surface_metrics import surface_sharpness


def band_series(run, chi, band):
    """(t, band ratio, n_free_surface, n_surface_band) per state, by the ablation's own metric."""
    rows = []
    for f in sorted(glob.glob(f"{run}/states/*.npz")):
        d = np.load(f)
        m = surface_sharpness(d["fluid/div_r"], chi, band)
        rows.append((float(d["t"]), m.get("surface_band_ratio", np.nan), m["n_free_surface"], m["n_surface_band"]))
    return np.array(rows)


def state_at(run, t):
    files = sorted(glob.glob(f"{run}/states/*.npz"))
    times = np.array([float(np.load(f)["t"]) for f in files])
    return np.load(files[int(np.argmin(np.abs(times - t)))])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--chi", type=float, default=1.4, help="free-surface threshold of div r")
    ap.add_argument("--band", type=float, default=0.2, help="width of the band above chi")
    ap.add_argument("--split", type=float, default=None, help="also report the means before / after this time")
    ap.add_argument("--at", type=float, default=0.2, help="time of the drawn state")
    ap.add_argument("--png", default=None)
    ap.add_argument("--window", type=float, nargs=4, default=None, metavar=("X0", "X1", "Y0", "Y1"))
    a = ap.parse_args()
    for run in a.runs:
        r = band_series(run, a.chi, a.band)
        r = r[r[:, 2] > 0]
        line = f"{run}: mean band ratio {np.nanmean(r[:, 1]):.3f} over {len(r)} states"
        if a.split is not None:
            pre, post = r[r[:, 0] < a.split], r[r[:, 0] >= a.split]
            line += f"; before {a.split} s {np.nanmean(pre[:, 1]):.3f}, after {np.nanmean(post[:, 1]):.3f}"
        print(line)
        print("   " + " ".join(f"{t:.2f}:{b:.2f}" for t, b, _, _ in r[::5]))
    if a.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axs = plt.subplots(len(a.runs), 1, figsize=(12, 3.2 * len(a.runs)), squeeze=False)
        for ax, run in zip(axs[:, 0], a.runs):
            d = state_at(run, a.at)
            x, dv = d["fluid/x"], d["fluid/div_r"]
            for m, col, lab in ((dv >= a.chi + a.band, "lightgray", "interior"),
                                ((dv >= a.chi) & (dv < a.chi + a.band), "blue", f"band {a.chi} <= div r < {a.chi + a.band:g}"),
                                (dv < a.chi, "red", f"free surface div r < {a.chi}")):
                ax.scatter(x[m, 0], x[m, 1], s=4, c=col, label=lab)
            ax.set_aspect("equal")
            if a.window:
                ax.set_xlim(a.window[0], a.window[1])
                ax.set_ylim(a.window[2], a.window[3])
            ax.set_title(f"{Path(run).name}, t = {float(d['t']):.2f} s")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
        axs[0, 0].legend(loc="upper right", fontsize=8, markerscale=3)
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)
        print("wrote", a.png)


if __name__ == "__main__":
    main()
