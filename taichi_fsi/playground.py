"""``taichi-fsi playground SCENE``: a running scene in a window, changed while it runs.

Live, from the next step on, with no rebuild or recompile (``Simulation.set``, ``LIVE_KEYS``): the
sliders for gravity, the fluid's viscosity, each solid's Young's modulus and density (its stable step
and sub-steps follow, timestep.py), the shifting coefficient and the CFL number; and the hand: the left
mouse button held in the view drags the fluid within ``PULL_RADIUS`` h of the cursor along with the
cursor's motion, with the "hand grip" slider's k (``Simulation.pull``: a body force in u*, which the
pressure solve sees; the cursor's velocity is its motion over the simulated time between frames, so the
fluid keeps up with the hand on screen).
The dx slider and the "rebuild" button start the scene again at that resolution: the particle count
sizes every field and the geometry fixes the particles, so those need a new Simulation.

The view is one image, the same in the window and ``--headless``: the particles coloured by the field
of the menu ("field" button or keys 1-5: pressure, velocity, particle class, von Mises, displacement)
with its colour bar and time (``render.frame.FrameComposer``, the run frames' composer, and
``render.fields``' colour ranges), the run's steps per second and simulated seconds per wall second,
and the probes so far against the scene's references (``benchmarks.live_plot``).

"save" writes the scene as it is now to ``renders/playground/<name>.yaml`` (``Simulation.save_scene``):
``taichi-fsi run`` on it runs from t = 0 with the values found by playing.

The playground starts at the scene's ``resolution.playground_dx`` (and ``playground_solid_dx``), a
coarse spacing, unless ``--set resolution.dx=...`` is given.

Scripted play (tests, demos): ``--headless``, ``--until T`` (simulated seconds; time.end is raised to T
where it is shorter), ``--at T KEY=VALUE`` (repeatable: a live scene key, or the playground's own
``pull=[x, y]`` (the hand's velocity: its motion from the last pull), ``pull=[x, y, ux, uy]``,
``pull=off``, ``pull_grip=K``, ``field=NAME``, applied after the first step that
reaches T; a scene key at T = 0 is a start value, as ``--set``), ``--probes CSV``, ``--save YAML``,
``--frames N``, ``--screenshot PNG``.

A live change acts on the state as it is: a solid's material changed during the run leaves the initial
velocity its start was given (``cantilever_mode`` scales with the start's c0), where a saved scene starts
from the new values.
"""
import time
from pathlib import Path

import numpy as np

from .config import SceneError, apply_overrides, build_scene, load_raw, parse_assignment

FIELDS = ("pressure", "velocity", "particle_class", "von_mises", "displacement")
PANEL = 200  # px: the column on the right where ti.GUI draws its widgets
PLOT_W = 460  # px: the live plot beside the particles
FRAME_W = 640  # px: the particle view with its axes and colour bar
PULL_GRIP = 50.0  # 1/s: the hand's default grip k
HAND_SPEED_MAX = 5.0  # m/s: the fastest the hand drags the fluid
PLOT_EVERY = 0.25  # wall seconds between redraws of the live plot in the window
CONTROLS = ("pull", "pull_grip", "field")  # --at keys that are the playground's, not the scene's


def playground_raw(scene, overrides=()):
    """The scene mapping the playground starts from: the scene, at resolution.playground_dx /
    playground_solid_dx where the scene sets them and --set gives no resolution.dx, then the overrides."""
    raw = load_raw(scene)
    cfg = build_scene(apply_overrides(raw, list(overrides)))
    given = {parse_assignment(o)[0] for o in overrides}
    r = cfg.resolution
    coarse = {}
    if r.playground_dx is not None and "resolution.dx" not in given and "resolution.solid_dx" not in given:
        coarse["resolution.dx"] = r.playground_dx
        if r.playground_solid_dx is not None:
            coarse["resolution.solid_dx"] = r.playground_solid_dx
        elif r.solid_dx is not None:
            coarse["resolution.solid_dx"] = r.solid_dx * r.playground_dx / r.dx
    return apply_overrides(apply_overrides(raw, coarse), list(overrides))


def parse_at(items, raw=None):
    """--at T KEY=VALUE pairs -> [(T, key, value)] in time order. With the scene mapping `raw`, each scene
    key is checked before anything runs: a live key (Simulation.set) whose value the scene takes."""
    from .simulation import live_overrides
    out = []
    for t, kv in items:
        key, value = parse_assignment(kv, "--at")
        try:
            t = float(t)
        except ValueError:
            raise SceneError(f"--at {t} {kv}: the time must be a number of seconds") from None
        if key not in CONTROLS and raw is not None:
            build_scene(apply_overrides(raw, live_overrides({key: value})))
        out.append((t, key, value))
    return sorted(out, key=lambda e: e[0])


class Playground:
    """The window (or, headless, the same drawing off-screen) over one Simulation."""

    def __init__(self, scene, overrides=(), headless=False, field=None, log=None, schedule=()):
        import taichi as ti
        from .simulation import live_overrides
        self.ti = ti
        self.scene = Path(scene)
        self.headless = headless
        self.log = log or (lambda m: None)
        self.pull_grip = PULL_GRIP
        self.pull_at = None
        self.pull_u = (0.0, 0.0)
        self._pull_t = 0.0
        self.paused = False
        self._dragging = False  # the left button held in the view: the hand follows the cursor
        self.status = ""
        self.frames = 0
        # [(T, key, value)] of --at, applied in order as the run reaches each T; the scene keys at T <= 0
        # are the start's values (the scene is built with them, as --set would)
        self.schedule = list(schedule)
        start = {k: v for t, k, v in self.schedule if t <= 0.0 and k not in CONTROLS}
        self.schedule = [e for e in self.schedule if not (e[0] <= 0.0 and e[1] not in CONTROLS)]
        self.raw = apply_overrides(playground_raw(scene, overrides), live_overrides(start))
        self._build(self.raw)
        self.field = field or ("pressure" if self.sim.cfg.has_fluid else "displacement")
        c = self._composer(self.field)
        self.width = c.W + PLOT_W + PANEL
        self.height = max(c.H, 40 * self._widget_count() + 8)
        self.gui = ti.GUI(f"taichi_fsi playground: {self.sim.cfg.name}", res=(self.width, self.height),
                          background_color=0xFFFFFF, show_gui=not headless)
        self._make_widgets()

    # ---- the simulation ---------------------------------------------------------------------------
    def _build(self, raw):
        from .simulation import Simulation
        self.sim = Simulation(build_scene(raw), raw, out_dir=None, render=False)
        self._composers = {}
        self._ranges = {}
        self._plot_img = None
        self._plot_state = None
        self._plot_t = -1e9
        self._clock = (time.perf_counter(), 0, 0.0)  # wall, steps, t at the last rate reading
        self.rates = (0.0, 0.0)  # steps per wall second, simulated seconds per wall second
        self.finished = False
        if self.pull_at is not None:
            self.sim.pull(self.pull_at, self.pull_u, self.pull_grip)

    def rebuild(self, dx):
        """Start again at fluid spacing dx (the solid's scaled alike), keeping the live changes."""
        cfg = self.sim.cfg
        o = {"resolution.dx": float(dx)}
        if cfg.resolution.solid_dx is not None:
            o["resolution.solid_dx"] = cfg.resolution.solid_dx * float(dx) / cfg.dx
        self.raw = apply_overrides(self.sim.raw, o)
        self._build(self.raw)
        self.status = f"rebuilt at dx = {1000 * dx:.3g} mm"

    def apply(self, key, value):
        """One change: a live scene key (Simulation.set) or a playground control (CONTROLS)."""
        if key == "pull":
            if value in (None, False, "off"):
                self.hand(None)
            elif isinstance(value, (list, tuple)) and len(value) in (2, 4):
                self.hand(value[:2], value[2:] if len(value) == 4 else None)
            else:
                raise SceneError(f"pull = {value!r}: must be [x, y], [x, y, ux, uy] or off")
        elif key == "pull_grip":
            self.pull_grip = float(value)
            if self.pull_at is not None:
                self.sim.pull(self.pull_at, self.pull_u, self.pull_grip)
        elif key == "field":
            if value not in FIELDS:
                raise SceneError(f"field = {value!r}: must be one of {', '.join(FIELDS)}")
            self.field = value
        else:
            self.sim.set(key, value)
        slider = "gravity" if key == "gravity" else key
        if getattr(self, "sliders", None) and slider in self.sliders:  # the window shows the value in use
            s, scale, _ = self.sliders[slider]
            s.value = (value[1] if key == "gravity" else value) / scale
            self.sliders[slider] = (s, scale, float(s.value))
        self.status = f"t = {self.sim.t:.4f} s: {key} = {value}"
        self.log(f"playground: {self.status}")

    def hand(self, at, velocity=None):
        """The hand at `at` (None: it lets go), moving at `velocity`, else at its motion since the last
        call over the simulated time between (at most HAND_SPEED_MAX)."""
        if at is None or self.sim.fluid is None:
            self.pull_at, self.pull_u = None, (0.0, 0.0)
            self.sim.pull()
            return
        at = (float(at[0]), float(at[1]))
        if velocity is None:
            velocity = (0.0, 0.0)
            if self.pull_at is not None:
                dt = self.sim.t - self._pull_t
                velocity = self.pull_u if dt <= 0 else ((at[0] - self.pull_at[0]) / dt, (at[1] - self.pull_at[1]) / dt)
        u = np.asarray(velocity, float)
        u *= min(1.0, HAND_SPEED_MAX / max(float(np.hypot(*u)), 1e-300))
        self.pull_at, self.pull_u, self._pull_t = at, (float(u[0]), float(u[1])), self.sim.t
        self.sim.pull(self.pull_at, self.pull_u, self.pull_grip)

    def advance(self, steps):
        """Up to `steps` steps (fewer at time.end or on a failure, which pauses with its message)."""
        from .neighbors import DomainError
        from .stability import UnstableError
        for _ in range(steps):
            if self.sim.t >= self.sim.cfg.time.end - 1e-12:
                self.finished = True
                self.status = f"time.end = {self.sim.cfg.time.end:g} s reached"
                return
            try:
                self.sim.advance()
            except (UnstableError, DomainError) as e:
                self.finished = True
                self.paused = True
                self.status = f"stopped: {e}"
                self.log(f"playground: {self.status}")
                return
            self._run_schedule()
        wall, n, t = self._clock
        now = time.perf_counter()
        if now - wall > 0.5:
            self.rates = ((self.sim.steps - n) / (now - wall), (self.sim.t - t) / (now - wall))
            self._clock = (now, self.sim.steps, self.sim.t)

    def _run_schedule(self):
        while self.schedule and self.schedule[0][0] <= self.sim.t + 1e-12:
            _, key, value = self.schedule.pop(0)
            self.apply(key, value)

    # ---- the view ---------------------------------------------------------------------------------
    def _composer(self, field):
        from .render.fields import ColourRange, damping_bands, physical_range
        from .render.frame import FrameComposer, particle_count
        if field not in self._composers:
            cfg = self.sim.cfg
            (x0, y0), (x1, y1) = cfg.domain.min, cfg.domain.max
            self._composers[field] = FrameComposer((x0, y0, x1, y1), FRAME_W, field, cfg.dx, title=cfg.name,
                                                   capacity=particle_count(self.sim.particles()),
                                                   has_solid=cfg.has_solid,
                                                   bands=damping_bands(cfg, (x0, y0, x1, y1)))
            self._ranges[field] = ColourRange(field, physical_range(cfg, field))
        return self._composers[field]

    def _plot(self, height):
        """The live plot (height x PLOT_W x 3 uint8): the probes so far against the references. The
        references are drawn once per scene state (a live change can move a theory curve); a frame redraws
        only the run's curves over them, unless these leave the axes."""
        from .benchmarks import live_plot
        spec = live_plot(self.sim.cfg, self.sim.probes())
        runs = [(np.asarray(x, float), np.asarray(y, float)) for _, x, y, kind in spec["curves"] if kind == "run"]
        st = self._plot_state
        if st is None or st["cfg"] is not self.sim.cfg or st["height"] != height or len(st["lines"]) != len(runs) \
                or any(len(x) and (x.max() > st["xlim"][1] or y.min() < st["ylim"][0] or y.max() > st["ylim"][1])
                       for x, y in runs):
            st = self._plot_state = self._plot_background(spec, height)
        canvas = st["fig"].canvas
        canvas.restore_region(st["bg"])
        for line, (x, y) in zip(st["lines"], runs):
            line.set_data(x, y)
            st["ax"].draw_artist(line)
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def _plot_background(self, spec, height):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = Figure(figsize=(PLOT_W / 100.0, height / 100.0), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_axes([0.15, 0.36, 0.81, 0.6])
        others = iter(["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                       "tab:cyan", "tab:gray"] * 4)  # red is the run's
        lines, x_max = [], 0.0
        for label, x, y, kind in spec["curves"]:
            x, y = np.asarray(x, float), np.asarray(y, float)
            if len(x):
                x_max = max(x_max, float(np.nanmax(x)))
            if kind == "run":  # drawn per frame over the background
                lines.append(ax.plot(x, y, "-", color="tab:red", lw=2.0, label=label, zorder=3, animated=True)[0])
            elif kind == "experiment":
                ax.plot(x, y, "ks", ms=3, mfc="none", label=label)
            else:
                ax.plot(x, y, "--", color=next(others), lw=1.0, label=label)
        ax.relim()
        ax.autoscale_view()
        y0, y1 = ax.get_ylim()
        ax.set_ylim(y0 - 0.1 * (y1 - y0), y1 + 0.1 * (y1 - y0))  # room for the run to grow into
        ax.set_xlim(0.0, 1.05 * x_max if x_max > 0 else 1.0)
        ax.set_xlabel(spec["xlabel"], fontsize=9)
        ax.set_ylabel(spec["ylabel"], fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
        if spec["curves"]:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.45, -0.12), ncol=2, frameon=False)
        fig.canvas.draw()
        return {"fig": fig, "ax": ax, "lines": lines, "bg": fig.canvas.copy_from_bbox(fig.bbox), "cfg": self.sim.cfg,
                "height": height, "xlim": ax.get_xlim(), "ylim": ax.get_ylim()}

    def _stats_lines(self):
        sim = self.sim
        sps, rate = self.rates
        dt = sim.last_dt or 0.0
        lines = [f"t = {sim.t:.4f} s   step {sim.steps}   dt = {dt:.2e} s",
                 f"{sps:.1f} steps/s   {rate:.3g} simulated s per wall s",
                 f"field: {self.field}   dx = {1000 * sim.cfg.dx:.3g} mm" + ("   [paused]" if self.paused else "")]
        if self.pull_at is not None:
            lines.append(f"hand at ({self.pull_at[0]:.3f}, {self.pull_at[1]:.3f}) m, moving ({self.pull_u[0]:.2f}, "
                         f"{self.pull_u[1]:.2f}) m/s, grip {self.pull_grip:g} 1/s")
        if self.status:
            lines.append(self.status[:90])
        return lines

    def image(self, plot=True):
        """The view as an (height, width, 3) uint8 image."""
        from PIL import Image, ImageDraw, ImageFont

        from .render.fields import coloured_values
        parts = self.sim.particles()
        comp = self._composer(self.field)
        rng = self._ranges[self.field]
        rng.update(coloured_values(parts, self.field))
        frame = comp.compose(parts, self.sim.t, rng.limits())
        img = np.full((self.height, self.width, 3), 255, np.uint8)
        img[:comp.H, :comp.W] = frame
        if self.pull_at is not None:
            self._draw_hand(img, comp)
        text_h = 96
        if plot or self._plot_img is None:
            self._plot_img = self._plot(max(self.height - text_h, 120))
            self._plot_t = time.perf_counter()
        p = self._plot_img
        img[text_h:text_h + p.shape[0], comp.W:comp.W + PLOT_W] = p[:self.height - text_h]
        if not hasattr(self, "_font"):
            from matplotlib import font_manager
            self._font = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), 13)
        tile = Image.new("RGB", (PLOT_W, text_h), (255, 255, 255))
        draw = ImageDraw.Draw(tile)
        for k, line in enumerate(self._stats_lines()):
            draw.text((8, 6 + 17 * k), line, fill=(0, 0, 0), font=self._font)
        img[:text_h, comp.W:comp.W + PLOT_W] = np.asarray(tile)
        return img

    def _to_domain(self, cx, cy):
        """Window coordinates (0..1, origin bottom left) -> domain point, or None outside the view."""
        comp = self._composer(self.field)
        col = cx * self.width - comp.LEFT
        row = (1.0 - cy) * self.height - (comp.H - comp.bottom - comp.hr)
        if not (0 <= col < comp.wr and 0 <= row < comp.hr):
            return None
        x0, _, _, y1 = comp.extent
        return (x0 + col / comp.scale, y1 - row / comp.scale)

    def _draw_hand(self, img, comp):
        """A ring of the hand's reach around the point it pulls towards."""
        from .fluid.viscosity import PULL_RADIUS
        x0, _, _, y1 = comp.extent
        c = comp.LEFT + (self.pull_at[0] - x0) * comp.scale
        r = comp.H - comp.bottom - comp.hr + (y1 - self.pull_at[1]) * comp.scale
        R = PULL_RADIUS * self.sim.cfg.h * comp.scale
        yy, xx = np.mgrid[0:comp.H, 0:comp.W]
        d = np.hypot(xx - c, yy - r)
        img[:comp.H, :comp.W][(np.abs(d - R) < 1.2) | (d < 2.5)] = (220, 30, 30)

    # ---- widgets (the window's) -------------------------------------------------------------------
    def _widget_count(self):
        cfg = self.sim.cfg
        return 5 + (2 if cfg.has_fluid else 0) + 2 * len(cfg.solids) + 4

    def _make_widgets(self):
        gui, cfg = self.gui, self.sim.cfg
        self.sliders = {}

        def slider(key, label, lo, hi, value, scale=1.0):
            s = gui.slider(label, lo, hi, step=(hi - lo) / 200.0)
            s.value = value / scale
            self.sliders[key] = (s, scale, s.value)

        slider("gravity", "gravity y [m/s^2]", -20.0, 0.0, cfg.gravity[1])
        if cfg.has_fluid:
            mu = max(b.dynamic_viscosity for b in cfg.fluids.values())
            slider("viscosity", "viscosity [mPa s]", 0.0, max(50.0, 2000 * mu), mu, 1e-3)
            slider("shifting.eps", "shifting eps", 0.0, 0.3, cfg.shifting.eps)
        slider("time.cfl", "CFL", 0.05, 0.5, cfg.time.cfl)
        for name, s in cfg.solids.items():
            E, rho = s.material.E, s.material.density
            slider(f"solids.{name}.material.youngs_modulus", f"{name}: E [MPa]", 0.1 * E / 1e6, 5 * E / 1e6, E, 1e6)
            slider(f"solids.{name}.material.density", f"{name}: density [t/m^3]", 0.25 * rho / 1e3, 4 * rho / 1e3, rho,
                   1e3)  # in t/m^3, as E in MPa: the value fits the panel
        if cfg.has_fluid:
            slider("pull_grip", "hand grip [1/s]", 0.0, 400.0, self.pull_grip)
        dx = cfg.dx
        self.s_dx = gui.slider("dx [mm] (rebuild)", 500 * dx, 4000 * dx, step=50 * dx)
        self.s_dx.value = 1000 * dx
        gui.button("field", "field")
        gui.button("pause", "pause")
        gui.button("save", "save")
        gui.button("rebuild", "rebuild")

    def _read_widgets(self):
        """Apply the sliders that moved since the last frame."""
        cfg = self.sim.cfg
        for key, (s, scale, last) in list(self.sliders.items()):
            v = float(s.value)
            if v == last:
                continue
            self.sliders[key] = (s, scale, v)
            value = v * scale
            try:
                if key == "gravity":
                    self.apply("gravity", [float(cfg.gravity[0]), value])
                elif key == "viscosity":
                    self.sim.set_many({f"fluids.{n}.dynamic_viscosity": value for n in cfg.fluids})
                    self.status = f"viscosity = {value:.3g} Pa s"
                else:
                    self.apply(key, value)
            except SceneError as e:
                self.status = str(e)

    def save(self, path=None):
        path = Path(path or Path("renders") / "playground" / f"{self.sim.cfg.name}.yaml")
        self.sim.save_scene(path)
        self.status = f"saved {path}"
        self.log(f"playground: {self.status}")
        return path

    def _events(self):
        ti, gui = self.ti, self.gui
        for e in gui.get_events():
            if e.type == ti.GUI.PRESS:
                if e.key == ti.GUI.ESCAPE:
                    gui.running = False
                elif e.key == "pause":
                    self.paused = not self.paused
                elif e.key == "field":
                    self.field = FIELDS[(FIELDS.index(self.field) + 1) % len(FIELDS)]
                elif e.key in "12345" and len(e.key) == 1:
                    self.field = FIELDS[int(e.key) - 1]
                elif e.key == "save":
                    self.save()
                elif e.key == "rebuild":
                    self.rebuild(float(self.s_dx.value) / 1000.0)
                elif e.key == ti.GUI.LMB and self.sim.fluid is not None:
                    at = self._to_domain(*gui.get_cursor_pos())
                    self._dragging = at is not None
                    if at is not None:
                        self.hand(at)
            elif e.type == ti.GUI.RELEASE and e.key == ti.GUI.LMB and self._dragging:
                self._dragging = False
                self.hand(None)
        if self._dragging:  # the hand follows the cursor while the button is held; a scripted hand stays put
            self.hand(self._to_domain(*gui.get_cursor_pos()) or self.pull_at)

    # ---- the loop ---------------------------------------------------------------------------------
    def loop(self, frames=None, until=None, screenshot=None, steps_per_frame=2):
        """Frames of `steps_per_frame` steps until `frames` frames, simulated time `until`, or the
        window closes (headless without either: to time.end). The last frame goes to `screenshot`."""
        wall0, steps0, t0 = time.perf_counter(), self.sim.steps, self.sim.t
        if until is not None and until > self.sim.cfg.time.end:
            self.sim.set("time.end", float(until))
        self._run_schedule()  # changes at T = 0
        if self.headless and frames is None and until is None:
            until = self.sim.cfg.time.end
        while self.gui.running:
            if not self.headless:
                self._events()
                self._read_widgets()
            if not self.paused:  # headless to a time: one frame, the last, at that time
                n = 10 ** 9 if self.headless and frames is None else steps_per_frame
                self._advance_to(n, until)
            self.frames += 1
            last = (frames is not None and self.frames >= frames) or (
                until is not None and self.sim.t >= until - 1e-12) or (self.headless and self.finished)
            if not self.headless or last:
                due = last or time.perf_counter() - self._plot_t > PLOT_EVERY
                img = self.image(plot=due)
                self.gui.set_image(np.ascontiguousarray(np.flipud(img).transpose(1, 0, 2)))
                self.gui.show(str(screenshot) if (last and screenshot) else None)
            if last:
                break
        wall = time.perf_counter() - wall0
        self.log(f"playground: {self.frames} frames, {self.sim.steps - steps0} steps, t = {t0:.4g} .. "
                 f"{self.sim.t:.4g} s in {wall:.1f} s wall: {self.frames / wall:.1f} frames/s, "
                 f"{(self.sim.steps - steps0) / wall:.1f} steps/s (compilation included)")
        self.gui.close()

    def _advance_to(self, n, until):
        if until is None:
            self.advance(n)
            return
        while n > 0 and self.sim.t < until - 1e-12 and not self.finished:
            self.advance(1)
            n -= 1


def run_playground(scene, overrides=(), frames=None, screenshot=None, steps_per_frame=2, headless=False,
                   until=None, at=(), probes=None, save=None, field=None, log=None):
    """The CLI's entry: build, play (the --at schedule), then write --probes and --save."""
    schedule = parse_at(at, playground_raw(scene, overrides))
    pg = Playground(scene, overrides, headless=headless, field=field, log=log, schedule=schedule)
    pg.loop(frames=frames, until=until, screenshot=screenshot, steps_per_frame=steps_per_frame)
    if probes:
        pg.sim.write_probes(probes)
    if save:
        pg.save(save)
    return pg
