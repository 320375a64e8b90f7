"""Off-screen rendering (no window, no GPU): frames, video, snapshots and figure mirrors.

Two paths, both reading numpy particle snapshots (the dict of ``Simulation.particles()``) only:

- the *frame path* (``frames/NNNNN.png``, ``video.mp4``, ``snapshots/t_<time>.png``): a Taichi
  kernel splats every particle as a disc of radius dx/2 into one image field (colour from a
  colormap lookup table held in a field; walls grey; background white). The raster is pasted into
  a matplotlib "chrome" template (axes in metres, colour bar with units) that is drawn once per
  colour range, and a time stamp is drawn with PIL. Per frame there is no matplotlib call and no
  Python loop over particles: milliseconds per frame.
- the *figure path*: ``draw_particles(ax, parts, field, dx, ...)`` draws a snapshot on a matplotlib
  axis (every paper-figure mirror uses it) and ``snapshot_sheet(...)`` lays several snapshots out as
  panels of one figure (paper Fig. 7).

Colour range of a run (fixed, so the video does not flicker):

- pressure: [0, rho g H] (H the tallest fluid block, rho its density); velocity: [0, sqrt(2 g H)]
  (the free-fall speed from H). Values beyond are clipped to the end colours.
- solid fields (no physical scale known before the run): a "ratchet" range: symmetric
  [-m, m] for signed fields (sigma_xx, sigma_yy, uy), [0, m] for magnitudes, with m a round number
  (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k) at least 1.25 x the largest value seen so far; it changes only when a value
  exceeds it (a handful of times per run, counted in summary.json ``render.range_changes``).
- ``taichi-fsi render`` (``render_run_dir``) knows every state beforehand and uses one range for
  the whole run (the round number at or above the maximum over all states).

``RunRenderer`` is driven by the stepper: ``frame(sim, index)``, ``maybe_snapshot(sim)``,
``close(sim, summary)``; its own time (frames, snapshots, video) goes into ``sim.timers["render"]``.
"""
import math
import os
import time
from pathlib import Path

import numpy as np
import taichi as ti

from . import output as io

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
    heights = [b.shape.box.max[1] - b.shape.box.min[1] for b in blocks]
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


def _lut(cmap_name, n=256):
    from matplotlib import colormaps
    c = colormaps[cmap_name](np.linspace(0.0, 1.0, n))[:, :3]
    return (c * 255.0 + 0.5).astype(np.float32)


# ---- the Taichi rasteriser ----------------------------------------------------------------------
@ti.data_oriented
class Rasteriser:
    """One RGB u8 image field and per-particle position / value fields, allocated once and reused.

    Layers are drawn in launch order (walls, then fluid, then solid), each layer one parallel
    kernel over its particles; a particle colours the pixels whose centres lie within radius_px."""

    def __init__(self, width, height, capacity):
        self.width, self.height = int(width), int(height)
        self.capacity = max(int(capacity), 1)
        self.img = ti.Vector.field(3, ti.u8, shape=(self.height, self.width))
        self.pos = ti.Vector.field(2, ti.f32, shape=self.capacity)
        self.val = ti.field(ti.f32, shape=self.capacity)
        self.lut = ti.Vector.field(3, ti.f32, shape=256)
        self.cat = ti.Vector.field(3, ti.f32, shape=8)
        self._pos_np = np.zeros((self.capacity, 2), np.float32)
        self._val_np = np.zeros(self.capacity, np.float32)
        cat = np.zeros((8, 3), np.float32)
        cat[:len(CLASS_COLOURS)] = CLASS_COLOURS
        self.cat.from_numpy(cat)
        self._lut_name = None

    def set_cmap(self, name):
        if name is not None and name != self._lut_name:
            self.lut.from_numpy(_lut(name))
            self._lut_name = name

    @ti.kernel
    def clear(self, r: ti.f32, g: ti.f32, b: ti.f32):
        for j, i in self.img:
            self.img[j, i] = ti.Vector([r, g, b]).cast(ti.u8)

    @ti.kernel
    def splat(self, start: ti.i32, count: ti.i32, mode: ti.i32, r: ti.f32, g: ti.f32, b: ti.f32,
              vmin: ti.f32, vmax: ti.f32, x0: ti.f32, y1: ti.f32, scale: ti.f32, radius: ti.f32):
        """mode 0: flat colour (r, g, b); 1: colormap LUT over [vmin, vmax]; 2: categorical."""
        for k in range(start, start + count):
            p = self.pos[k]
            cx = (p[0] - x0) * scale
            cy = (y1 - p[1]) * scale
            c = ti.Vector([r, g, b])
            if mode == 1:
                t = ti.min(ti.max((self.val[k] - vmin) / (vmax - vmin), ti.f32(0.0)), ti.f32(1.0))
                c = self.lut[ti.cast(t * ti.f32(255.0) + ti.f32(0.5), ti.i32)]
            elif mode == 2:
                c = self.cat[ti.min(ti.max(ti.cast(self.val[k], ti.i32), 0), 7)]
            cu = c.cast(ti.u8)
            i0 = ti.max(ti.cast(ti.floor(cx - radius), ti.i32), 0)
            i1 = ti.min(ti.cast(ti.floor(cx + radius), ti.i32), self.width - 1)
            j0 = ti.max(ti.cast(ti.floor(cy - radius), ti.i32), 0)
            j1 = ti.min(ti.cast(ti.floor(cy + radius), ti.i32), self.height - 1)
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    ddx = ti.cast(i, ti.f32) + ti.f32(0.5) - cx
                    ddy = ti.cast(j, ti.f32) + ti.f32(0.5) - cy
                    if ddx * ddx + ddy * ddy <= radius * radius:
                        self.img[j, i] = cu
            ic = ti.cast(ti.floor(cx), ti.i32)  # a particle smaller than a pixel still shows
            jc = ti.cast(ti.floor(cy), ti.i32)
            if 0 <= ic < self.width and 0 <= jc < self.height:
                self.img[jc, ic] = cu

    def upload(self, layers):
        """layers: list of (positions (n, 2), values (n,) or None); returns the (start, count) of each."""
        total = sum(len(x) for x, _ in layers)
        if total > self.capacity:
            raise ValueError(f"{total} particles exceed the rasteriser's capacity {self.capacity}")
        spans, s = [], 0
        for x, v in layers:
            n = len(x)
            self._pos_np[s:s + n] = x
            self._val_np[s:s + n] = 0.0 if v is None else v
            spans.append((s, n))
            s += n
        # NaN positions go far outside the image; NaN values to the low end of the range
        np.nan_to_num(self._pos_np, copy=False, nan=-1e9, posinf=-1e9, neginf=-1e9)
        np.nan_to_num(self._val_np, copy=False, nan=-1e30)
        self.pos.from_numpy(self._pos_np)
        self.val.from_numpy(self._val_np)
        return spans


def _layers(parts, field):
    """[(positions, values, mode, flat rgb)] in drawing order: walls, clamps, fluid, solid."""
    phase, vals = field_values(parts, field)
    mode_main = 2 if field == "particle_class" else 1
    out = []
    if "wall" in parts and len(parts["wall"]["x"]):
        out.append((parts["wall"]["x"], None, 0, WALL_GREY))
    if "fluid" in parts:
        d = parts["fluid"]
        if phase == "fluid":
            out.append((d["x"], vals, mode_main, FLUID_FLAT))
        else:
            out.append((d["x"], None, 0, FLUID_FLAT))
    if "solid" in parts:
        d = parts["solid"]
        clamped = np.asarray(d.get("clamped", np.zeros(len(d["x"]))), bool)
        free = ~clamped
        if clamped.any():
            out.append((d["x"][clamped], None, 0, CLAMP_GREY))
        if phase == "solid":
            out.append((d["x"][free], vals[free], mode_main, SOLID_FLAT))
        else:
            out.append((d["x"][free], None, 0, SOLID_FLAT))
    return out


def particle_count(parts):
    return sum(len(d["x"]) for d in parts.values())


# ---- frame layout: matplotlib chrome drawn once, raster pasted per frame ------------------------
class FrameComposer:
    """Figure frames of a fixed size: axes in metres, colour bar (or class legend), time stamp."""

    LEFT, RIGHT, TOP, BOTTOM = 84, 118, 34, 48

    def __init__(self, extent, width, field, dx, title="", capacity=1, has_solid=False):
        x0, y0, x1, y1 = [float(v) for v in extent]
        self.extent = (x0, y0, x1, y1)
        self.field = field
        self.title = title
        self.has_solid = has_solid
        W = max(int(width), self.LEFT + self.RIGHT + 64)
        W += W % 2
        self.wr = W - self.LEFT - self.RIGHT
        self.scale = self.wr / (x1 - x0)  # pixels per metre
        if (y1 - y0) * self.scale > 1.25 * W:  # a tall domain: fit its height instead, frame narrower
            self.scale = 1.25 * W / (y1 - y0)
            self.wr = max(int(round((x1 - x0) * self.scale)), 16)
            W = self.LEFT + self.wr + self.RIGHT
            if W % 2:
                self.wr += 1
                W += 1
        self.hr = max(int(round((y1 - y0) * self.scale)), 16)
        H = self.hr + self.TOP + self.BOTTOM
        self.bottom = self.BOTTOM + H % 2  # even height for libx264
        self.W, self.H = W, H + H % 2
        d_px = dx * self.scale  # particle spacing in pixels
        # a few pixels per particle: discs that cover the lattice (r >= d / sqrt 2), else a moire of gaps
        self.radius = max((DISC_RADIUS if d_px >= 4.0 else 0.72) * d_px, 0.5)
        self.raster = Rasteriser(self.wr, self.hr, capacity)
        self.raster.set_cmap(FIELD_CMAPS.get(field))
        self.template = None
        self._base = None
        self._limits = None
        self._font = None
        self.timings = {"raster": 0.0, "compose": 0.0, "chrome": 0.0}

    # the chrome (drawn once per colour range)
    def _draw_chrome(self, limits):
        """The frame template: axes (drawn once) and the colour bar strip (redrawn when the range
        changes; a strip of RIGHT px costs a third of a whole figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        t0 = time.perf_counter()
        W, H = self.W, self.H
        c_strip = self.LEFT + self.wr + 2  # first column of the colour bar strip
        if self._base is None:
            fig = Figure(figsize=(W / 100.0, H / 100.0), dpi=100)
            FigureCanvasAgg(fig)
            ax = fig.add_axes([self.LEFT / W, self.bottom / H, self.wr / W, self.hr / H])
            x0, y0, x1, y1 = self.extent
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            if self.title:
                ax.set_title(self.title, loc="left", fontsize=10)
            if self.field == "particle_class":
                from matplotlib.patches import Patch
                handles = [Patch(color=np.array(c) / 255.0, label=n) for c, n in zip(CLASS_COLOURS, CLASS_NAMES)]
                handles.append(Patch(color=np.array(WALL_GREY) / 255.0, label="wall"))
                if self.has_solid:
                    handles.append(Patch(color=np.array(SOLID_FLAT) / 255.0, label="solid"))
                fig.legend(handles=handles, loc="upper left", bbox_to_anchor=((c_strip + 8) / W, 1 - self.TOP / H),
                           fontsize=8, frameon=False, handlelength=1.0)
            fig.canvas.draw()
            self._base = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
        self.template = self._base.copy()
        if self.field != "particle_class":
            from matplotlib import colormaps
            from matplotlib.cm import ScalarMappable
            from matplotlib.colors import Normalize
            from matplotlib.ticker import FormatStrFormatter
            ws = W - c_strip
            fig = Figure(figsize=(ws / 100.0, H / 100.0), dpi=100)
            FigureCanvasAgg(fig)
            cax = fig.add_axes([12 / ws, self.bottom / H, 14 / ws, self.hr / H])
            cb = fig.colorbar(ScalarMappable(Normalize(*limits), colormaps[FIELD_CMAPS[self.field]]), cax=cax)
            cb.set_label(FIELD_LABELS[self.field][2], fontsize=9)
            cb.ax.tick_params(labelsize=8)
            cb.formatter = FormatStrFormatter("%g")  # no offset text: every tick reads in the label's unit
            cb.update_ticks()
            fig.canvas.draw()
            strip = np.asarray(fig.canvas.buffer_rgba())[:, :, :3]
            ink = (strip != 255).any(axis=2, keepdims=True)  # keep the axes' tick labels under blank strip
            self.template[:, c_strip:] = np.where(ink, strip, self._base[:, c_strip:])
        self._limits = limits
        self.timings["chrome"] += time.perf_counter() - t0

    def _stamp(self, img, t):
        from PIL import Image, ImageDraw, ImageFont
        if self._font is None:
            from matplotlib import font_manager
            self._font = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), 15)
        w, h = 170, 22
        tile = Image.new("RGB", (w, h), BACKGROUND)
        ImageDraw.Draw(tile).text((0, 2), f"t = {t:.4f} s", fill=(0, 0, 0), font=self._font)
        r0, c0 = max(self.TOP - h - 6, 0), max(min(self.LEFT + self.wr, self.W) - w, 0)
        img[r0:r0 + h, c0:c0 + w] = np.asarray(tile)

    def rasterise(self, parts, limits):
        """The particle raster alone (hr, wr, 3) uint8."""
        t0 = time.perf_counter()
        r = self.raster
        layers = _layers(parts, self.field)
        if particle_count(parts) > r.capacity:  # a bigger snapshot than the one it was sized for
            cmap = r._lut_name
            self.raster = r = Rasteriser(self.wr, self.hr, particle_count(parts))
            r.set_cmap(cmap)
        spans = r.upload([(x, v) for x, v, _, _ in layers])
        r.clear(*BACKGROUND)
        x0, _, _, y1 = self.extent
        vmin, vmax = limits
        if vmax <= vmin:
            vmax = vmin + 1.0
        for (s, n), (_, _, mode, rgb) in zip(spans, layers):
            if n:
                r.splat(s, n, mode, *rgb, vmin, vmax, x0, y1, self.scale, self.radius)
        out = r.img.to_numpy()
        self.timings["raster"] += time.perf_counter() - t0
        return out

    def compose(self, parts, t, limits):
        """A full figure frame (H, W, 3) uint8."""
        raster = self.rasterise(parts, limits)
        if self.template is None or tuple(limits) != tuple(self._limits):
            self._draw_chrome(limits)
        t0 = time.perf_counter()
        img = self.template.copy()
        r0 = self.H - self.bottom - self.hr
        c0 = self.LEFT
        img[r0:r0 + self.hr, c0:c0 + self.wr] = raster
        img[r0 - 1, c0 - 1:c0 + self.wr + 1] = 0  # the axes frame, over the raster's edge
        img[r0 + self.hr, c0 - 1:c0 + self.wr + 1] = 0
        img[r0 - 1:r0 + self.hr + 1, c0 - 1] = 0
        img[r0 - 1:r0 + self.hr + 1, c0 + self.wr] = 0
        self._stamp(img, t)
        self.timings["compose"] += time.perf_counter() - t0
        return img


def png_bytes(img, compress_level=1):
    """PNG encoding of an (H, W, 3) uint8 image: no row filter, zlib at `compress_level`.

    Frames are mostly flat colour, so filter 0 with fast zlib compresses them well (~40 kB for a
    960 px frame) in ~5 ms, about four times faster than PIL's adaptive filtering at level 1."""
    import struct
    import zlib
    img = np.ascontiguousarray(img, np.uint8)
    h, w = img.shape[:2]
    rows = np.zeros((h, 1 + 3 * w), np.uint8)  # a filter-type byte (0) in front of each row
    rows[:, 1:] = img.reshape(h, 3 * w)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows.tobytes(), compress_level)) + chunk(b"IEND", b""))


def write_png(path, img, compress_level=1):
    io.atomic_write_bytes(path, png_bytes(img, compress_level))


class VideoWriter:
    """video.mp4 assembled frame by frame (libx264, yuv420p) into a temporary name, renamed on close."""

    def __init__(self, path, fps, size):
        import imageio.v2 as imageio
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.path.with_name(f".{self.path.stem}.part{self.path.suffix}")
        self.size = size
        self.frames = 0
        self.writer = imageio.get_writer(str(self.tmp), format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                         pixelformat="yuv420p", macro_block_size=1, quality=None,
                                         ffmpeg_log_level="error",
                                         output_params=["-preset", "veryfast", "-crf", "23", "-threads", "1"])

    def append(self, img):
        self.writer.append_data(img)
        self.frames += 1

    def close(self):
        if self.writer is None:
            return
        self.writer.close()
        self.writer = None
        if self.frames:
            os.replace(self.tmp, self.path)
        elif self.tmp.exists():
            self.tmp.unlink()


def _scene_extent(cfg):
    return (cfg.domain.min[0], cfg.domain.min[1], cfg.domain.max[0], cfg.domain.max[1])


class RunRenderer:
    """Frames, video and named snapshots while a run goes; figure mirrors at its end."""

    def __init__(self, cfg, out_dir, field=None, fps=None, colour_range=None, capacity=None):
        self.cfg = cfg
        self.out_dir = Path(out_dir)
        oc = cfg.output
        self.field = resolve_field(cfg, field)
        self.do_frames = bool(oc.frames)
        self.do_video = bool(oc.video)
        self.fps = int(fps or oc.fps)
        self.snap_times = sorted(float(s) for s in oc.snapshots)
        self._snap_next = 0
        self._snap_checked = False
        self.crange = ColourRange(self.field, colour_range or physical_range(cfg, self.field))
        self.composer = None
        self.video = None
        self.capacity = capacity
        self.frames_written = 0
        self.frame_times = []
        self.io_s = {"png": 0.0, "video": 0.0}
        self.snapshots = []

    def _composer(self, parts):
        if self.composer is None:
            cap = self.capacity or particle_count(parts)
            self.composer = FrameComposer(_scene_extent(self.cfg), self.cfg.output.image_width, self.field,
                                          self.cfg.dx, title=self.cfg.name, capacity=cap,
                                          has_solid=self.cfg.has_solid)
        return self.composer

    def render(self, parts, t):
        self.crange.update(coloured_values(parts, self.field))
        return self._composer(parts).compose(parts, t, self.crange.limits())

    def write_frame(self, parts, t, index):
        if not (self.do_frames or self.do_video):
            return
        t0 = time.perf_counter()
        img = self.render(parts, t)
        t1 = time.perf_counter()
        if self.do_frames:
            write_png(self.out_dir / "frames" / f"{index:05d}.png", img)
        t2 = time.perf_counter()
        if self.do_video:
            if self.video is None:
                self.video = VideoWriter(self.out_dir / "video.mp4", self.fps, (img.shape[1], img.shape[0]))
                self._prepend_earlier_frames(index, img.shape)
            self.video.append(img)
        self.io_s["png"] += t2 - t1
        self.io_s["video"] += time.perf_counter() - t2
        self.frames_written += 1
        self.frame_times.append(time.perf_counter() - t0)

    def _prepend_earlier_frames(self, index, shape):
        """A resumed run (first frame index > 0): the frames written before the checkpoint go into
        the video first, decoded one at a time, so video.mp4 is that of an unbroken run."""
        if index <= 0:
            return
        import imageio.v2 as imageio
        for k in range(index):
            p = self.out_dir / "frames" / f"{k:05d}.png"
            if p.exists():
                im = np.asarray(imageio.imread(p))[:, :, :3]
                if im.shape == shape:
                    self.video.append(im)

    # ---- stepper hooks ----
    def frame(self, sim, index):
        """Called inside the stepper's render timer, at output.every."""
        last = getattr(sim, "_last_good", None)  # the stepper's snapshot of this very step, if it took one
        parts = last[2] if last is not None and last[0] == sim.t and last[1] == sim.steps else sim.particles()
        self.write_frame(parts, sim.t, index)

    def maybe_snapshot(self, sim):
        """Named snapshots: the first step at or after each output.snapshots time."""
        if not self._snap_checked:  # a resumed run: snapshots before its start were written already
            self._snap_checked = True
            while (self._snap_next < len(self.snap_times) and self.snap_times[self._snap_next] < sim.t - 1e-12
                   and (self.out_dir / "snapshots" / f"t_{self.snap_times[self._snap_next]:g}.png").exists()):
                self._snap_next += 1
        if self._snap_next >= len(self.snap_times) or sim.t + 1e-12 < self.snap_times[self._snap_next]:
            return
        t0 = time.perf_counter()
        parts = sim.particles()
        img = None
        while self._snap_next < len(self.snap_times) and sim.t + 1e-12 >= self.snap_times[self._snap_next]:
            img = self.render(parts, sim.t) if img is None else img
            name = f"t_{self.snap_times[self._snap_next]:g}"
            write_png(self.out_dir / "snapshots" / f"{name}.png", img, compress_level=6)
            io.write_npz(self.out_dir / "snapshots" / f"{name}.npz", flatten_state(parts, sim.t))  # for sheets
            self.snapshots.append(f"snapshots/{name}.png")
            self._snap_next += 1
        sim.timers["render"] += time.perf_counter() - t0  # the stepper times frame() only

    def finish(self):
        t0 = time.perf_counter()
        if self.video is not None:
            self.video.close()
        dt = time.perf_counter() - t0
        ft = np.asarray(self.frame_times[1:] if len(self.frame_times) > 1 else self.frame_times)
        info = {"field": self.field, "range": list(self.crange.limits()),
                "range_kind": "fixed" if self.crange.fixed else "ratchet",
                "range_changes": self.crange.changes, "frames": self.frames_written,
                "video": "video.mp4" if self.video is not None else None,
                "frame_ms_mean": float(ft.mean() * 1e3) if len(ft) else None,
                "first_frame_ms": float(self.frame_times[0] * 1e3) if self.frame_times else None,
                "snapshots": self.snapshots}
        if self.composer is not None:
            info["size"] = [self.composer.W, self.composer.H]
            info["stage_s"] = {**self.composer.timings, **self.io_s}
        return info, dt

    def close(self, sim, summary):
        info, dt = self.finish()
        sim.timers["render"] += dt
        t0 = time.perf_counter()
        from .benchmarks import make_figures
        try:
            snaps = load_snapshots(self.out_dir, self.snap_times)
            if len(snaps) >= 2:  # all named snapshots as one panel sheet (paper Fig. 7 for the gate)
                snapshot_sheet(self.out_dir / "snapshots" / "sheet.png", snaps, self.field, self.cfg.dx,
                               ncols=math.ceil(len(snaps) / math.ceil(len(snaps) / 5)), suptitle=f"{self.cfg.name}: {FIELD_LABELS[self.field][2]}")
                info["sheet"] = "snapshots/sheet.png"
            figs = make_figures(self.out_dir, self.cfg, sim.probe_arrays(), sim, summary)
            summary["figures"] = [str(Path(f).relative_to(self.out_dir)) for f in figs]
        finally:
            info["figures_s"] = time.perf_counter() - t0
            wall = summary.get("wall_time_s") or getattr(sim, "wall_time", 0.0) or 0.0
            render_s = sim.timers.get("render", 0.0)
            info["render_s"] = render_s
            info["render_share_of_wall"] = render_s / wall if wall > 0 else None
            summary.setdefault("timers_s", {})["render"] = render_s
            summary["render"] = info


# ---- remake frames and video from saved states --------------------------------------------------
def unflatten_state(flat):
    """states/NNNNN.npz contents ("phase/key" arrays and "t") -> (particles dict, t)."""
    parts = {}
    t = float(flat["t"]) if "t" in flat else 0.0
    for k in flat:
        if "/" not in k:
            continue
        phase, key = k.split("/", 1)
        parts.setdefault(phase, {})[key] = np.asarray(flat[k])
    return parts, t


def flatten_state(parts, t):
    """A particle snapshot as npz arrays: "phase/key" and "t" (the states/NNNNN.npz layout)."""
    flat = {f"{ph}/{k}": np.asarray(v) for ph, d in parts.items() for k, v in d.items()}
    flat["t"] = np.float64(t)
    return flat


def load_snapshots(run_dir, times=None):
    """[(particles, t)] of a run's named snapshots (snapshots/t_<time>.npz), in time order; `times`
    picks the requested ones (missing files are skipped). For benchmark figures (snapshot_sheet)."""
    d = Path(run_dir) / "snapshots"
    if times is None:
        files = sorted(d.glob("t_*.npz"), key=lambda p: float(p.stem[2:]))
    else:
        files = [d / f"t_{float(t):g}.npz" for t in sorted(times)]
    return [load_state(p) for p in files if p.exists()]


def load_state(path):
    with np.load(path) as z:
        return unflatten_state({k: z[k] for k in z.files})


def render_run_dir(run_dir, field=None, fps=None):
    """Remake frames/NNNNN.png and video.mp4 of a run from its states/NNNNN.npz (no simulation).

    One colour range for the whole run: the physical scale (pressure, velocity) or the round number
    above the largest value over all states. Returns the render info dict."""
    from .config import load_scene
    run_dir = Path(run_dir)
    cfg, _ = load_scene(run_dir / "scene.resolved.yaml")
    files = sorted((run_dir / "states").glob("[0-9]*.npz"))
    if not files:
        raise FileNotFoundError(f"{run_dir / 'states'}: no NNNNN.npz states (run with output.states: true)")
    f = resolve_field(cfg, field)
    fixed = physical_range(cfg, f)
    cap = 0
    if fixed is None and f != "particle_class":
        m = 0.0
        for p in files:
            parts, _ = load_state(p)
            v = coloured_values(parts, f)
            if v is not None and len(v) and np.isfinite(v).any():
                m = max(m, float(np.nanmax(np.abs(np.where(np.isfinite(v), v, 0.0)))))
            cap = max(cap, particle_count(parts))
        hi = nice_ceil(m) if m > 0 else 1.0
        fixed = (-hi if f in SIGNED_FIELDS else 0.0, hi)
    rr = RunRenderer(cfg, run_dir, field=f, fps=fps, colour_range=fixed, capacity=cap or None)
    rr.do_frames = rr.do_video = True
    for i, p in enumerate(files):
        parts, t = load_state(p)
        rr.write_frame(parts, t, int(p.stem) if p.stem.isdigit() else i)
    keep = {p.stem for p in files}
    for old in (run_dir / "frames").glob("[0-9]*.png"):  # frames of an earlier, longer rendering
        if old.stem not in keep:
            old.unlink()
    info, _ = rr.finish()
    return info


# ---- the figure path (matplotlib) ---------------------------------------------------------------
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


def draw_particles(ax, parts, field, dx, cmap=None, vmin=None, vmax=None, colorbar=True,
                   solid_field=None, extent=None, solid_vmin=None, solid_vmax=None):
    """Draw walls (grey), fluid and solid particles. `field` colours its phase; the other phase is
    drawn in a flat colour unless `solid_field` names a solid field too. Marker size ~ dx.

    extent (x0, y0, x1, y1): axis limits (default: limits the caller set on `ax`, else the
    particles' bounding box + dx). cmap default:
    the field's own (FIELD_CMAPS); signed fields default to a range symmetric about zero;
    particle_class draws categorical colours with a legend. Returns the main scatter (or None)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap
    fig = ax.figure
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
    ppm = min(bbox.width / max(x1 - x0, 1e-12), bbox.height / max(y1 - y0, 1e-12)) * 72.0 / fig.dpi
    s = max((dx * ppm) ** 2, 0.05)  # marker area in points^2: one dx wide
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
            if field == "particle_class":
                cm = ListedColormap(np.array(CLASS_COLOURS) / 255.0)
                sc_main = ax.scatter(x[:, 0], x[:, 1], s=s, c=vals, cmap=cm,
                                     norm=BoundaryNorm(np.arange(len(CLASS_NAMES) + 1) - 0.5, cm.N), linewidths=0)
            else:
                lo, hi = _default_limits(field, vals, vmin, vmax)
                sc_main = ax.scatter(x[:, 0], x[:, 1], s=s, c=vals, cmap=cmap or FIELD_CMAPS[field],
                                     vmin=lo, vmax=hi, linewidths=0)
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
        if field == "particle_class":
            from matplotlib.patches import Patch
            ax.legend(handles=[Patch(color=np.array(c) / 255.0, label=n) for c, n in zip(CLASS_COLOURS, CLASS_NAMES)],
                      loc="upper right", fontsize=7)
        else:
            plt.colorbar(sc_main, ax=ax, label=FIELD_LABELS[field][2], shrink=0.8)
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
        ext = np.array([_data_extent(p, dx) for p, _ in items])
        extent = (ext[:, 0].min(), ext[:, 1].min(), ext[:, 2].max(), ext[:, 3].max())
    if vmin is None and vmax is None and field != "particle_class":
        allv = [field_values(p, field)[1] for p, _ in items]
        allv = np.concatenate([v for v in allv if v is not None and len(v)] or [np.zeros(1)])
        vmin, vmax = _default_limits(field, allv, None, None)
        if vmin is None:
            vmin, vmax = float(np.nanmin(allv)), float(np.nanmax(allv))
            vmin = min(vmin, 0.0) if field not in SIGNED_FIELDS else vmin
    svmin = svmax = None
    if solid_field is not None:
        sv = [field_values(p, solid_field)[1] for p, _ in items]
        sv = np.concatenate([v for v in sv if v is not None and len(v)] or [np.zeros(1)])
        svmin, svmax = _default_limits(solid_field, sv, None, None)
        if svmin is None:
            svmin, svmax = min(float(np.nanmin(sv)), 0.0), float(np.nanmax(sv))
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
    if sc is not None:
        if field == "particle_class":
            from matplotlib.patches import Patch
            fig.legend(handles=[Patch(color=np.array(c) / 255.0, label=n) for c, n in zip(CLASS_COLOURS, CLASS_NAMES)],
                       loc="outside lower center", ncols=len(CLASS_NAMES), fontsize=8)
        else:
            fig.colorbar(sc, ax=axes, label=FIELD_LABELS[field][2], shrink=0.9)
    if solid_field is not None:
        from matplotlib import colormaps
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize
        fig.colorbar(ScalarMappable(Normalize(svmin, svmax), colormaps[FIELD_CMAPS[solid_field]]), ax=axes,
                     label="solid: " + FIELD_LABELS[solid_field][2], shrink=0.9)
    return save_figure(fig, path, dpi, suptitle)


# ---- cost of the frame path ---------------------------------------------------------------------
def layout_snapshot(cfg):
    """A particle snapshot of a scene's initial layout (geometry only, no solver): hydrostatic
    pressure, zero velocity, stress and displacement. For timing and testing the renderer."""
    from .geometry import fluid_layout, solid_layout, wall_layout
    parts = {}
    g = float(np.hypot(*cfg.gravity))
    fl, wl, sl = fluid_layout(cfg), wall_layout(cfg), solid_layout(cfg)
    if fl.n:
        top = np.array([b.shape.box.max[1] for b in cfg.fluids.values()])[fl.block]
        rho = np.array([b.density for b in cfg.fluids.values()])[fl.block]
        parts["fluid"] = {"x": fl.x, "v": np.zeros_like(fl.x), "p": rho * g * (top - fl.x[:, 1]),
                          "cls": np.zeros(fl.n, np.int32), "div_r": np.full(fl.n, 2.0)}
    if wl.n:
        parts["wall"] = {"x": wl.x, "p": np.zeros(wl.n)}
    if sl.n:
        parts["solid"] = {"x": sl.x, "X0": sl.x, "u": np.zeros_like(sl.x), "v": np.zeros_like(sl.x),
                          "sigma": np.zeros((sl.n, 2, 2)), "block": sl.block, "clamped": sl.extra["clamped"]}
    return parts


def frame_cost(scene, overrides=None, frames=30, field=None):
    """Milliseconds per frame of the frame path (raster, compose, PNG, video) on a scene's initial
    layout, after one warm-up frame (kernel compilation, matplotlib import, ffmpeg start). Taichi
    must be initialised. Example:

        python -c "import taichi_fsi as t; t.init(); from taichi_fsi.render import frame_cost; \\
                   print(frame_cost('scenes/dam_break_elastic_gate.yaml'))"
    """
    import tempfile
    from .config import load_scene
    cfg, _ = load_scene(scene, overrides)
    parts = layout_snapshot(cfg)
    with tempfile.TemporaryDirectory() as d:
        rr = RunRenderer(cfg, d, field=field)
        rr.do_frames = rr.do_video = True
        t0 = time.perf_counter()
        rr.write_frame(parts, 0.0, 0)
        first = time.perf_counter() - t0
        c = rr.composer
        c.timings = {k: 0.0 for k in c.timings}
        rr.io_s = {k: 0.0 for k in rr.io_s}
        t0 = time.perf_counter()
        for i in range(1, frames + 1):
            rr.write_frame(parts, 0.001 * i, i)
        total = time.perf_counter() - t0
        stages = {k: v / frames * 1e3 for k, v in {**c.timings, **rr.io_s}.items()}
        t1 = time.perf_counter()
        rr.finish()
        close = time.perf_counter() - t1
    return {"scene": cfg.name, "particles": particle_count(parts), "size": [c.W, c.H], "field": rr.field,
            "first_frame_ms": first * 1e3, "frame_ms": total / frames * 1e3, "stage_ms": stages,
            "video_close_ms": close * 1e3}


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
