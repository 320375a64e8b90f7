"""Colour fields of a particle snapshot: names, labels and colormaps, the values each colours, the
fixed colours (walls, clamps, flat phases, particle classes) and a run's colour range.

Colour range of a run (fixed, so the video does not flicker):

- pressure: [0, rho g H] (H the tallest fluid block, rho its density); velocity: [0, sqrt(2 g H)]
  (the free-fall speed from H). Values beyond are clipped to the end colours.
- solid fields (no physical scale known before the run): a "ratchet" range: symmetric
  [-m, m] for signed fields (sigma_xx, sigma_yy, uy), [0, m] for magnitudes, with m a round number
  (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k) at least 1.25 x the largest value seen so far; it changes only when a value
  exceeds it (a handful of times per run, counted in summary.json ``render.range_changes``).
- ``taichi-fsi render`` (``render_run_dir``) knows every state beforehand and uses one range for
  the whole run (the round number at or above the maximum over all states).
"""
import math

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
FIELD_CMAPS = {"pressure": "viridis", "velocity": "plasma", "particle_class": None,
               "sigma_xx": "coolwarm", "sigma_yy": "coolwarm", "von_mises": "inferno",
               "displacement": "viridis", "uy": "coolwarm"}
SIGNED_FIELDS = ("sigma_xx", "sigma_yy", "uy")

# fluid `cls` values (METHOD.md 3, Fig. 2): 0 interior, 1 near surface, 2 free surface, 3 splashed
CLASS_NAMES = ("interior", "near surface", "surface", "splashed")
CLASS_COLOURS = ((0x1f, 0x77, 0xb4), (0x2c, 0xa0, 0x2c), (0xff, 0x7f, 0x0e), (0xd6, 0x27, 0x28))
WALL_GREY = (150, 150, 150)
CLAMP_GREY = (90, 90, 90)
FLUID_FLAT = (110, 170, 230)
SOLID_FLAT = (140, 86, 75)  # brown: in none of the fluid colormaps nor the class colours
BACKGROUND = (255, 255, 255)
DISC_RADIUS = 0.6  # splat radius in dx (>= 4 px per dx): a little over dx/2, a lattice reads as a body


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


def coloured_values(parts, field):
    """The values a frame colours (field_values less clamp particles, which are drawn grey)."""
    phase, vals = field_values(parts, field)
    if phase == "solid" and vals is not None and "clamped" in parts["solid"]:
        vals = vals[~np.asarray(parts["solid"]["clamped"], bool)]
    return vals


def resolve_field(cfg, field=None):
    """The colour field a run uses: `field`, else output.field; "auto" = pressure with fluid, else uy."""
    f = field or (cfg.output.field if cfg.output is not None else "auto")
    if f == "auto":
        f = "pressure" if cfg.has_fluid else "uy"
    if f not in FIELD_LABELS:
        raise ValueError(f"render field {f!r}: must be one of {', '.join(FIELD_LABELS)} or auto")
    return f


def nice_ceil(v):
    """Smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k that is >= v (v > 0)."""
    e = math.floor(math.log10(v))
    for m in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        c = m * 10.0 ** e
        if c >= v * (1 - 1e-9):
            return c
    return 10.0 ** (e + 1)


def physical_range(cfg, field):
    """(vmin, vmax) from the scene's physical scales, or None where there is none."""
    if not cfg.has_fluid or field not in ("pressure", "velocity"):
        return None
    g = float(np.hypot(*cfg.gravity))
    blocks = list(cfg.fluids.values())
    heights = [b.shape.bounds().max[1] - b.shape.bounds().min[1] for b in blocks]
    k = int(np.argmax(heights))
    H, rho = heights[k], blocks[k].density
    if g <= 0 or H <= 0:
        return None
    return (0.0, rho * g * H) if field == "pressure" else (0.0, math.sqrt(2 * g * H))


class ColourRange:
    """The colour range of one run: fixed (physical or given) or a ratchet (see module doc)."""

    def __init__(self, field, fixed=None):
        self.field = field
        self.categorical = field == "particle_class"
        self.fixed = fixed is not None or self.categorical
        if self.categorical:
            fixed = (0.0, float(len(CLASS_NAMES)))
        self.lo, self.hi = fixed if fixed is not None else (None, None)
        self.changes = 0

    def update(self, vals):
        """Take a frame's values; True when the range changed."""
        if self.fixed or vals is None or len(vals) == 0:
            return False
        v = np.asarray(vals, float)
        v = v[np.isfinite(v)]
        m = float(np.max(np.abs(v))) if len(v) else 0.0
        if m <= 0.0 or (self.hi is not None and m <= self.hi):
            return False
        hi = nice_ceil(1.25 * m)
        self.lo, self.hi = (-hi if self.field in SIGNED_FIELDS else 0.0), hi
        self.changes += 1
        return True

    def limits(self):
        if self.hi is None:  # nothing seen yet (e.g. a plate at rest at t = 0)
            return (-1.0, 1.0) if self.field in SIGNED_FIELDS else (0.0, 1.0)
        return self.lo, self.hi


def cmap_lut(cmap_name, n=256):
    """A colormap as an (n, 3) float32 table of 0-255 values, rounded up by 0.5 (the rasteriser's
    kernel truncates it to u8)."""
    from matplotlib import colormaps
    c = colormaps[cmap_name](np.linspace(0.0, 1.0, n))[:, :3]
    return (c * 255.0 + 0.5).astype(np.float32)


def class_legend_handles():
    """Legend patches of the particle classes (CLASS_COLOURS, CLASS_NAMES)."""
    from matplotlib.patches import Patch
    return [Patch(color=np.array(c) / 255.0, label=n) for c, n in zip(CLASS_COLOURS, CLASS_NAMES)]
