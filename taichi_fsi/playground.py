"""``taichi-fsi playground SCENE``: an interactive Taichi GUI window over a running scene.

Sliders: Young's modulus (MPa, every solid), Poisson ratio, shifting eps, CFL, gravity. Material
constants and options are compiled into the kernels, so slider changes take effect on
**restart** (the button rebuilds the simulation from the scene with the sliders as overrides);
**pause** toggles stepping. The view colours fluid by pressure and solids by von Mises stress.

``--frames N --screenshot PNG`` runs N frames, saves the window and exits (for tests, under Xvfb).
"""
import numpy as np

from .config import apply_overrides, build_scene, load_raw


def _colors(values, cmap_name, vmin, vmax):
    import matplotlib
    cmap = matplotlib.colormaps[cmap_name]
    s = np.clip((values - vmin) / max(vmax - vmin, 1e-30), 0, 1)
    rgb = (cmap(s)[:, :3] * 255).astype(np.uint32)
    return (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]


class Playground:
    def __init__(self, scene, overrides=(), res=(960, 640)):
        import taichi as ti
        self.ti = ti
        self.scene = scene
        self.base = apply_overrides(load_raw(scene), list(overrides))
        self.cfg = build_scene(self.base)
        self.gui = ti.GUI(f"taichi_fsi playground: {self.cfg.name}", res=res, background_color=0xFFFFFF)
        c = self.cfg
        E0 = next((s.material.E for s in c.solids.values()), 1e6)
        nu0 = next((s.material.poisson for s in c.solids.values()), 0.3)
        self.s_E = self.gui.slider("E [MPa]", 0.1 * E0 / 1e6, 5 * E0 / 1e6, step=0.01 * E0 / 1e6)
        self.s_E.value = E0 / 1e6
        self.s_nu = self.gui.slider("Poisson", 0.0, 0.49, step=0.01)
        self.s_nu.value = nu0
        self.s_eps = self.gui.slider("shift eps", 0.0, 0.3, step=0.01)
        self.s_eps.value = c.shifting.eps
        self.s_cfl = self.gui.slider("CFL", 0.05, 1.0, step=0.05)
        self.s_cfl.value = c.time.cfl
        self.s_g = self.gui.slider("gravity y", -20.0, 0.0, step=0.1)
        self.s_g.value = c.gravity[1]
        self.b_restart = self.gui.button("restart", "restart")
        self.b_pause = self.gui.button("pause", "pause")
        self.paused = False
        self.frames = 0
        self.sim = self._build()

    def overrides(self):
        o = {"time.cfl": float(self.s_cfl.value), "shifting.eps": float(self.s_eps.value),
             "gravity": [float(self.cfg.gravity[0]), float(self.s_g.value)], "time.end": 1e6}
        for name in self.cfg.solids:
            o[f"solids.{name}.material.youngs_modulus"] = float(self.s_E.value) * 1e6
            o[f"solids.{name}.material.bulk_modulus"] = None
            o[f"solids.{name}.material.poisson"] = float(self.s_nu.value)
        return o

    def _build(self):
        from .simulation import Simulation
        cfg = build_scene(apply_overrides(self.base, self.overrides()))
        return Simulation(cfg, None, out_dir=None, render=False)

    def draw(self):
        gui, cfg = self.gui, self.sim.cfg
        (x0, y0), (x1, y1) = cfg.domain.min, cfg.domain.max
        w, h = self.gui.res
        scale = min(w / (x1 - x0), h / (y1 - y0))
        radius = max(1.0, 0.5 * cfg.dx * scale)
        norm = lambda x: np.stack([(x[:, 0] - x0) * scale / w, (x[:, 1] - y0) * scale / h], 1)
        parts = self.sim.particles()
        if "wall" in parts and len(parts["wall"]["x"]):
            gui.circles(norm(parts["wall"]["x"]), radius=radius, color=0x999999)
        if "fluid" in parts:
            f = parts["fluid"]
            pmax = max(float(np.max(np.abs(f["p"]))) if len(f["p"]) else 1.0, 1.0)
            gui.circles(norm(f["x"]), radius=radius, color=_colors(f["p"], "viridis", 0, pmax))
        if "solid" in parts:
            s = parts["solid"]["sigma"]
            vm = np.sqrt(s[:, 0, 0] ** 2 - s[:, 0, 0] * s[:, 1, 1] + s[:, 1, 1] ** 2 + 3 * s[:, 0, 1] ** 2)
            gui.circles(norm(parts["solid"]["x"]), radius=radius,
                        color=_colors(vm, "inferno", 0, max(float(vm.max()), 1.0)))
        gui.text(f"t = {self.sim.t:.4f} s  step {self.sim.steps}" + ("  [paused]" if self.paused else ""),
                 pos=(0.02, 0.97), color=0x000000, font_size=18)

    def loop(self, frames=None, steps_per_frame=2, screenshot=None):
        ti = self.ti
        while self.gui.running:
            for e in self.gui.get_events(ti.GUI.PRESS):
                if e.key == ti.GUI.ESCAPE:
                    self.gui.running = False
                elif e.key == "restart":
                    self.sim = self._build()
                elif e.key == "pause":
                    self.paused = not self.paused
            if not self.paused:
                for _ in range(steps_per_frame):
                    self.sim.step()
            self.draw()
            self.frames += 1
            last = frames is not None and self.frames >= frames
            self.gui.show(str(screenshot) if (last and screenshot) else None)
            if last:
                break
        self.gui.close()


def run_playground(scene, overrides=(), frames=None, screenshot=None, steps_per_frame=2):
    pg = Playground(scene, overrides)
    pg.loop(frames=frames, steps_per_frame=steps_per_frame, screenshot=screenshot)
    return pg
