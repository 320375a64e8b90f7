"""Colour fields of a particle snapshot: names, labels and colormaps, the values each colours, the
fixed colours (walls, clamps, flat phases, particle classes) and fonts, and the one colour-range rule.

The colour range (``colour_limits``; frames, snapshot sheets and figure mirrors all read it):
[0, R] for magnitudes (pressure, speed, von Mises, |u|), [-R, R] for signed fields (sigma_xx, sigma_yy,
uy), R the round number (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k) at or above the larger of the field's
physical scale and the largest 99th percentile of |value| over the snapshots shown. The physical
scale: rho g H for pressure, sqrt(2 g H) for speed (H the tallest fluid block, rho its density; the
hydrostatic bottom pressure, the free-fall speed from H); none for the solid fields. Values beyond
the range (the top 1 % of an impact's spikes) take the end colours.

- frames (``ColourRange``, while the run goes): the rule over the frames drawn so far, a ratchet that
  only widens (a handful of times per run, summary.json ``render.range_changes``), so the video does
  not flicker; ``taichi-fsi render`` (``render_run_dir``) knows every state and applies it to all.
- sheets and mirrors (``render.figures``): the rule over the snapshots of the figure, one range
  shared by its panels; a run's own ``snapshots/sheet.png``: its frames' range at the end (the rule
  over every frame drawn), so that a snapshot reads the same colours there as in the last frames.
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
ZONE_TINT = (226, 236, 246)  # a damping zone's band behind the particles: pale blue, under every colour drawn
DISC_RADIUS = 0.6  # splat radius in dx (>= 4 px per dx): a little over dx/2, a lattice reads as a body
SOLID_OVERLAY_CMAP = "YlOrRd"  # a solid field drawn beside a fluid field (sheets): apart from viridis and plasma
FONT = "DejaVu Sans"  # one family for every figure and frame: text, mathtext and the frames' time stamp
STYLE = {"font.family": "sans-serif", "font.sans-serif": [FONT], "mathtext.fontset": "dejavusans",
         "axes.titlesize": 10, "figure.titlesize": 11, "legend.fontsize": 8}
RANGE_QUANTILE = 0.99  # the colour range reads the 99th percentile of |value|, not a lone spike


def damping_bands(cfg, extent):
    """Each damping zone's band (``damping_zones``: from its inner edge, through start normal to end - start,
    outwards) clipped to EXTENT (x0, y0, x1, y1): a list of (k, 2) polygons in metres, drawn as ZONE_TINT."""
    x0, y0, x1, y1 = extent
    out = []
    for z in cfg.damping_zones.values():
        e = np.subtract(z.end, z.start, dtype=float)
        poly, kept = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float), []
        side = (poly - z.start) @ e
        for k in range(4):  # the rectangle cut by the half-plane side >= 0 (Sutherland-Hodgman, one edge)
            a, b, sa, sb = poly[k], poly[(k + 1) % 4], side[k], side[(k + 1) % 4]
            if sa >= 0:
                kept.append(a)
            if (sa >= 0) != (sb >= 0):
                kept.append(a + (b - a) * sa / (sa - sb))
        if len(kept) >= 3:
            out.append(np.array(kept))
    return out


def use_style():
    """Set the figures' font (``STYLE``) in matplotlib's rcParams; every figure and frame chrome of
    the package is made after this call."""
    import matplotlib
    matplotlib.rcParams.update(STYLE)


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


def physical_scale(cfg, field):
    """The field's physical scale (rho g H for pressure, sqrt(2 g H) for speed), or None (no fluid, a
    solid field, a class)."""
    if not cfg.has_fluid or field not in ("pressure", "velocity"):
        return None
    g = float(np.hypot(*cfg.gravity))
    blocks = list(cfg.fluids.values())
    heights = [b.shape.bounds().max[1] - b.shape.bounds().min[1] for b in blocks]
    k = int(np.argmax(heights))
    H, rho = heights[k], blocks[k].density
    if g <= 0 or H <= 0:
        return None
    return rho * g * H if field == "pressure" else math.sqrt(2 * g * H)


def physical_range(cfg, field):
    """(0, physical_scale) or None where there is none."""
    s = physical_scale(cfg, field)
    return None if s is None else (0.0, s)


def range_top(vals):
    """The 99th percentile (RANGE_QUANTILE) of |value| over the finite values; 0 for none."""
    if vals is None:
        return 0.0
    v = np.abs(np.asarray(vals, float).ravel())
    v = v[np.isfinite(v)]
    return float(np.quantile(v, RANGE_QUANTILE)) if len(v) else 0.0


def _scale_of(scale):
    """A scale given as a number or as a (lo, hi) range (``physical_range``): its size."""
    if scale is None:
        return 0.0
    if isinstance(scale, (tuple, list)):
        return float(max(abs(scale[0]), abs(scale[1])))
    return float(scale)


def colour_limits(field, top, scale=None):
    """The colour range rule (module doc): (0, R) or (-R, R), R = nice_ceil(max(top, scale)), top the
    largest ``range_top`` of the snapshots shown; (0, number of classes) for particle_class; R = 1 when
    both are 0 (a plate at rest at t = 0)."""
    if field == "particle_class":
        return 0.0, float(len(CLASS_NAMES))
    m = max(float(top), _scale_of(scale))
    R = nice_ceil(m) if m > 0 and math.isfinite(m) else 1.0
    return (-R if field in SIGNED_FIELDS else 0.0), R


def snapshots_limits(field, value_sets, scale=None):
    """``colour_limits`` over several snapshots' values (each a 1-D array or None)."""
    return colour_limits(field, max([range_top(v) for v in value_sets] or [0.0]), scale)


class ColourRange:
    """The colour range of one run's frames: the rule (module doc) over the frames drawn so far, a
    ratchet that only widens; or fixed (``fixed``, a (lo, hi) given by the caller). ``scale``: the
    field's physical scale, a number or a (lo, hi) range (``physical_range``)."""

    def __init__(self, field, scale=None, fixed=None):
        self.field = field
        self.categorical = field == "particle_class"
        self.fixed = fixed is not None or self.categorical
        self.scale = scale
        self.top = 0.0
        self.lo, self.hi = fixed if fixed is not None else colour_limits(field, 0.0, scale)
        self.changes = 0

    def update(self, vals):
        """Take a frame's values; True when the range changed."""
        if self.fixed or vals is None or len(vals) == 0:
            return False
        top = range_top(vals)
        if top <= self.top:
            return False
        self.top = top
        lo, hi = colour_limits(self.field, top, self.scale)
        if (lo, hi) == (self.lo, self.hi):
            return False
        self.lo, self.hi = lo, hi
        self.changes += 1
        return True

    def limits(self):
        if self.categorical:
            return colour_limits(self.field, 0.0)
        return self.lo, self.hi


UNIT_PREFIXES = {"Pa": ((1e7, "MPa", 1e-6), (1e4, "kPa", 1e-3)), "m": ((None, "mm", 1e3),)}


def unit_scale(label, lo, hi):
    """(label, factor): a colour bar's label with its unit scaled so that its tick labels stay short
    (Pa to kPa from 10^4, to MPa from 10^7; m to mm under 0.1 m); the ticks read value x factor."""
    if not label.endswith("]") or "[" not in label:
        return label, 1.0
    head, unit = label[:label.rindex("[")], label[label.rindex("[") + 1:-1]
    m = max(abs(lo), abs(hi))
    for limit, name, factor in UNIT_PREFIXES.get(unit, ()):
        if (limit is not None and m >= limit) or (limit is None and 0 < m < 0.1):
            return f"{head}[{name}]", factor
    return label, 1.0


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
