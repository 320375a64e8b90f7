"""The renderer of a run: ``RunRenderer`` (frames, video and named snapshots while the stepper
runs, the snapshot sheet and benchmark figures at its end), loading saved snapshots and states,
``render_run_dir`` (frames and video remade from states/NNNNN.npz) and ``frame_cost``."""
import math
import time
from pathlib import Path

import numpy as np

from .. import output as io
from ..output import flatten_state, unflatten_state
from .fields import (FIELD_LABELS, ColourRange, colour_limits, coloured_values, damping_bands, physical_range,
                     physical_scale, range_top, resolve_field)
from .figures import snapshot_sheet
from .frame import FrameComposer, VideoWriter, particle_count, write_png

FRAME_PAD = 2.0  # the frame's margin round the particles of the layout, in dx


def _domain_extent(cfg):
    return (cfg.domain.min[0], cfg.domain.min[1], cfg.domain.max[0], cfg.domain.max[1])


def frame_extent(cfg, parts=None):
    """The frames' view (x0, y0, x1, y1): where the bodies are, not the whole domain. A scene with
    walls: the bounding box of every particle of its layout at t = 0 (walls, fluid, solids; `parts`, a
    snapshot of it, else ``layout_snapshot``), a moving wall's over its travel, + FRAME_PAD dx, inside
    the domain; the water stays inside the walls' box but for spray over an open top (counted per frame,
    summary.json ``render.outside_frame``). A scene without walls (free bodies that may move anywhere
    in it): the domain."""
    dom = _domain_extent(cfg)
    if not cfg.walls:
        return dom
    parts = layout_snapshot(cfg) if parts is None else parts
    x = np.concatenate([d["x"] for d in parts.values() if len(d["x"])], axis=0)
    lo, hi = x.min(axis=0), x.max(axis=0)
    if any(w.motion is not None for w in cfg.walls.values()):
        from ..motion import moving_walls
        reach = max((travel for travel, _ in moving_walls(cfg).values()), default=0.0)
        lo, hi = lo - reach, hi + reach
    pad = FRAME_PAD * cfg.dx
    return (max(dom[0], lo[0] - pad), max(dom[1], lo[1] - pad), min(dom[2], hi[0] + pad), min(dom[3], hi[1] + pad))


def outside(parts, extent):
    """The number of fluid and solid particles of a snapshot outside a view (x0, y0, x1, y1)."""
    n = 0
    for ph in ("fluid", "solid"):
        if ph in parts and len(parts[ph]["x"]):
            x = parts[ph]["x"]
            n += int(np.sum((x[:, 0] < extent[0]) | (x[:, 1] < extent[1]) | (x[:, 0] > extent[2])
                            | (x[:, 1] > extent[3])))
    return n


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
        self.crange = ColourRange(self.field, physical_range(cfg, self.field), fixed=colour_range)
        self.bands = damping_bands(cfg, frame_extent(cfg))  # the damping zones, drawn in frames and the sheet
        self.composer = None
        self.video = None
        self.capacity = capacity
        self.frames_written = 0
        self.frame_times = []
        self.io_s = {"png": 0.0, "video": 0.0}
        self.snapshots = []
        self.outside_frame = 0

    def _composer(self, parts):
        if self.composer is None:
            cap = self.capacity or particle_count(parts)
            self.composer = FrameComposer(frame_extent(self.cfg), self.cfg.output.image_width, self.field,
                                          self.cfg.dx, title=self.cfg.name, capacity=cap,
                                          has_solid=self.cfg.has_solid,
                                          bands=self.bands)
        return self.composer

    def render(self, parts, t):
        self.crange.update(coloured_values(parts, self.field))
        c = self._composer(parts)
        self.outside_frame = max(self.outside_frame, outside(parts, c.extent))
        return c.compose(parts, t, self.crange.limits())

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
                "outside_frame": self.outside_frame,
                "video": "video.mp4" if self.video is not None else None,
                "frame_ms_mean": float(ft.mean() * 1e3) if len(ft) else None,
                "first_frame_ms": float(self.frame_times[0] * 1e3) if self.frame_times else None,
                "snapshots": self.snapshots}
        if self.composer is not None:
            info["size"] = [self.composer.W, self.composer.H]
            info["extent"] = [float(v) for v in self.composer.extent]
            info["stage_s"] = {**self.composer.timings, **self.io_s}
        return info, dt

    def close(self, sim, summary, figures=None):
        """The end of the run: the video closed, the snapshot sheet, and the benchmark's figure mirrors
        from ``figures(run_dir, cfg, probes, sim, summary)`` (the stepper passes
        ``benchmarks.make_figures``; the renderer imports no benchmark)."""
        info, dt = self.finish()
        sim.timers["render"] += dt
        t0 = time.perf_counter()
        try:
            snaps = load_snapshots(self.out_dir, self.snap_times)
            if len(snaps) >= 2:  # all named snapshots as one panel sheet (paper Fig. 7 for the gate)
                # the frames' range at the end: the rule over every frame and snapshot drawn, so that a
                # snapshot reads the same colours in the sheet as in the last frames
                lo, hi = self.crange.limits() if not self.crange.categorical else (None, None)
                snapshot_sheet(self.out_dir / "snapshots" / "sheet.png", snaps, self.field, self.cfg.dx,
                               ncols=math.ceil(len(snaps) / math.ceil(len(snaps) / 5)),
                               suptitle=f"{self.cfg.name}: {FIELD_LABELS[self.field][2]}", vmin=lo, vmax=hi,
                               scale=physical_scale(self.cfg, self.field),
                               bands=self.bands)
                info["sheet"] = "snapshots/sheet.png"
            figs = figures(self.out_dir, self.cfg, sim.probe_arrays(), sim, summary) if figures is not None else []
            summary["figures"] = [str(Path(f).relative_to(self.out_dir)) for f in figs]
        finally:
            info["figures_s"] = time.perf_counter() - t0
            wall = summary.get("wall_time_s") or getattr(sim, "wall_time", 0.0) or 0.0
            render_s = sim.timers.get("render", 0.0)
            info["render_s"] = render_s
            info["render_share_of_wall"] = render_s / wall if wall > 0 else None
            summary.setdefault("timers_s", {})["render"] = render_s
            summary["render"] = info


# ---- saved snapshots and states: loading them, remaking frames and video from them --------------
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

    One colour range for the whole run: the colour range rule (``fields.colour_limits``) over all
    states. Returns the render info dict."""
    from ..config import load_scene
    run_dir = Path(run_dir)
    cfg, _ = load_scene(run_dir / "scene.resolved.yaml")
    files = sorted((run_dir / "states").glob("[0-9]*.npz"))
    if not files:
        raise FileNotFoundError(f"{run_dir / 'states'}: no NNNNN.npz states (run with output.states: true)")
    f = resolve_field(cfg, field)
    cap, tops = 0, []
    for p in files:
        parts, _ = load_state(p)
        tops.append(range_top(coloured_values(parts, f)))
        cap = max(cap, particle_count(parts))
    fixed = colour_limits(f, max(tops), physical_scale(cfg, f))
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


# ---- cost of the frame path ---------------------------------------------------------------------
def layout_snapshot(cfg):
    """A particle snapshot of a scene's initial layout (geometry only, no solver): hydrostatic
    pressure, zero velocity, stress and displacement. For timing and testing the renderer."""
    from ..geometry import fluid_layout, solid_layout, wall_layout
    parts = {}
    g = float(np.hypot(*cfg.gravity))
    fl, wl, sl = fluid_layout(cfg), wall_layout(cfg), solid_layout(cfg)
    if fl.n:
        top = np.array([b.shape.bounds().max[1] for b in cfg.fluids.values()])[fl.block]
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
    from ..config import load_scene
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
