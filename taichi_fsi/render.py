"""Off-screen rendering (no window, no GPU): frames, video, snapshots and figure mirrors.

``draw_particles(ax, parts, field, ...)`` is the one function that draws a particle snapshot (the
dict of ``Simulation.particles()``) on a matplotlib axis; every figure uses it.
``RunRenderer`` is driven by the stepper: ``frame(sim, index)``, ``maybe_snapshot(sim)``,
``close(sim, summary)``. Rendering reads numpy snapshots only; it never reaches into the physics.
"""
from pathlib import Path

import numpy as np

FIELD_LABELS = {
    "pressure": ("fluid", "p", "pressure [Pa]"),
    "velocity": ("fluid", "speed", "velocity magnitude [m/s]"),
    "particle_class": ("fluid", "cls", "particle class"),
    "sigma_xx": ("solid", "sigma_xx", r"$\sigma_{xx}$ [Pa]"),
    "sigma_yy": ("solid", "sigma_yy", r"$\sigma_{yy}$ [Pa]"),
    "von_mises": ("solid", "von_mises", "von Mises stress [Pa]"),
    "displacement": ("solid", "umag", "displacement magnitude [m]"),
    "uy": ("solid", "uy", "vertical displacement [m]"),
}


def field_values(parts, field):
    """(phase, values) of a named colour field in a particle snapshot."""
    phase, key, _ = FIELD_LABELS[field]
    d = parts.get(phase)
    if d is None:
        return phase, None
    if key == "speed":
        return phase, np.linalg.norm(d["v"], axis=1)
    if key in ("sigma_xx", "sigma_yy"):
        i = 0 if key == "sigma_xx" else 1
        return phase, d["sigma"][:, i, i]
    if key == "von_mises":
        s = d["sigma"]
        sxx, syy, sxy = s[:, 0, 0], s[:, 1, 1], s[:, 0, 1]
        return phase, np.sqrt(sxx ** 2 - sxx * syy + syy ** 2 + 3 * sxy ** 2)
    if key == "umag":
        return phase, np.linalg.norm(d["u"], axis=1)
    if key == "uy":
        return phase, d["u"][:, 1]
    return phase, d[key]


def draw_particles(ax, parts, field, dx, cmap="viridis", vmin=None, vmax=None, colorbar=True,
                   solid_field=None):
    """Draw walls (grey), fluid and solid particles. `field` colours its phase; the other phase is
    drawn in a flat colour unless `solid_field` names a solid field too. Marker size ~ dx."""
    import matplotlib.pyplot as plt
    fig = ax.figure
    ax.set_aspect("equal")
    # marker size in points^2 from dx in data units
    fig.canvas.draw()
    bbox = ax.get_window_extent()
    xl = ax.get_xlim()
    ppm = bbox.width / max(xl[1] - xl[0], 1e-12) * 72.0 / fig.dpi
    s = max((dx * ppm) ** 2, 0.05)
    if "wall" in parts and len(parts["wall"]["x"]):
        w = parts["wall"]["x"]
        ax.scatter(w[:, 0], w[:, 1], s=s, c="0.6", marker="s", linewidths=0)
    sc_main = None
    phase, vals = field_values(parts, field) if field in FIELD_LABELS else (None, None)
    for ph in ("fluid", "solid"):
        if ph not in parts:
            continue
        x = parts[ph]["x"]
        if ph == phase and vals is not None:
            sc_main = ax.scatter(x[:, 0], x[:, 1], s=s, c=vals, cmap=cmap, vmin=vmin, vmax=vmax, linewidths=0)
        elif ph == "solid" and solid_field is not None:
            _, sv = field_values(parts, solid_field)
            sc = ax.scatter(x[:, 0], x[:, 1], s=s, c=sv, cmap="coolwarm", linewidths=0)
            if colorbar:
                plt.colorbar(sc, ax=ax, label=FIELD_LABELS[solid_field][2], shrink=0.8)
        else:
            ax.scatter(x[:, 0], x[:, 1], s=s, c="tab:blue" if ph == "fluid" else "tab:orange", linewidths=0)
    if sc_main is not None and colorbar:
        plt.colorbar(sc_main, ax=ax, label=FIELD_LABELS[field][2], shrink=0.8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return sc_main


class RunRenderer:
    """Placeholder driver: figure mirrors at the end of a run (frames and video come later)."""

    def __init__(self, cfg, out_dir):
        self.cfg = cfg
        self.out_dir = Path(out_dir)

    def frame(self, sim, index):
        pass

    def maybe_snapshot(self, sim):
        pass

    def close(self, sim, summary):
        from .benchmarks import make_figures
        figs = make_figures(self.out_dir, self.cfg, sim.probe_arrays(), sim, summary)
        summary["figures"] = [str(Path(f).relative_to(self.out_dir)) for f in figs]


def render_run_dir(run_dir, field=None, fps=None):
    raise NotImplementedError("render from states: not yet implemented")
