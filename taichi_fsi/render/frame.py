"""The frame path's pixels: the Taichi rasteriser (particles splatted as discs into one image
field), the frame composer (the raster pasted into a matplotlib chrome template drawn once per
colour range, a PIL time stamp), and the PNG and MP4 writers."""
import os
import time
from pathlib import Path

import numpy as np
import taichi as ti

from .. import output as io
from .fields import (BACKGROUND, CLAMP_GREY, CLASS_COLOURS, DISC_RADIUS, FIELD_CMAPS, FIELD_LABELS, FONT,
                     FLUID_FLAT, SOLID_FLAT, WALL_GREY, ZONE_TINT, class_legend_handles, cmap_lut, field_values,
                     unit_scale, use_style)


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
            self.lut.from_numpy(cmap_lut(name))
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

    def __init__(self, extent, width, field, dx, title="", capacity=1, has_solid=False, bands=()):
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
        self.bands = self._band_mask(bands)  # the damping zones' pixels (ZONE_TINT where no particle is)
        self.raster = Rasteriser(self.wr, self.hr, capacity)
        self.raster.set_cmap(FIELD_CMAPS.get(field))
        self.template = None
        self._base = None
        self._limits = None
        self._font = None
        self.timings = {"raster": 0.0, "compose": 0.0, "chrome": 0.0}

    def _band_mask(self, bands):
        """(hr, wr) bool: the raster's pixels whose centres lie in one of the bands (polygons in metres), or None."""
        if not len(bands):
            return None
        from matplotlib.path import Path
        x0, _, _, y1 = self.extent
        cols, rows = np.meshgrid(np.arange(self.wr) + 0.5, np.arange(self.hr) + 0.5)
        pts = np.column_stack([x0 + cols.ravel() / self.scale, y1 - rows.ravel() / self.scale])
        inside = np.zeros(len(pts), bool)
        for poly in bands:
            inside |= Path(poly).contains_points(pts)
        return inside.reshape(self.hr, self.wr)

    # the chrome (drawn once per colour range)
    def _draw_chrome(self, limits):
        """The frame template: axes (drawn once) and the colour bar strip (redrawn when the range
        changes; a strip of RIGHT px costs a third of a whole figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        t0 = time.perf_counter()
        use_style()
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
                handles = class_legend_handles()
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
            from matplotlib.ticker import FuncFormatter, MaxNLocator
            ws = W - c_strip
            fig = Figure(figsize=(ws / 100.0, H / 100.0), dpi=100)
            FigureCanvasAgg(fig)
            cax = fig.add_axes([12 / ws, self.bottom / H, 14 / ws, self.hr / H])
            cb = fig.colorbar(ScalarMappable(Normalize(*limits), colormaps[FIELD_CMAPS[self.field]]), cax=cax)
            label, f = unit_scale(FIELD_LABELS[self.field][2], *limits)  # short tick labels: kPa, mm
            cb.set_label(label, fontsize=9)
            cb.ax.tick_params(labelsize=8)
            cb.locator = MaxNLocator(5 if self.hr >= 150 else 3)
            # no offset text: every tick reads in the label's unit
            cb.formatter = FuncFormatter(lambda v, _: f"{v * f:g}")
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
            self._font = ImageFont.truetype(font_manager.findfont(FONT), 15)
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
        if self.bands is not None:  # the damping zones behind the particles
            out[self.bands & (out == BACKGROUND).all(axis=2)] = ZONE_TINT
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


# ---- PNG and MP4 writers ------------------------------------------------------------------------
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
