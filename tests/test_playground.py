"""The playground: live changes act at the next step without a rebuild, with the physics they imply;
scripted play headless; the window under Xvfb draws the particles, the colour bar and the live plot."""
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import SCENES

PLATE = SCENES / "oscillating_plate.yaml"


def _cli(args, env=None, timeout=300):
    r = subprocess.run([sys.executable, "-m", "taichi_fsi", "playground", *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def _csv(path):
    with open(path) as f:
        cols = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {c: data[:, k] for k, c in enumerate(cols)}


def _half_periods(t, u, t0, t1):
    """Mean spacing of the zero crossings of u inside (t0, t1): half the period."""
    from taichi_fsi.benchmarks.oscillating_plate import zero_crossings
    z = np.asarray(zero_crossings(t, u))
    z = z[(z > t0) & (z < t1)]
    assert len(z) >= 3, z
    return float(np.polyfit(np.arange(len(z)), z, 1)[0])


def test_plate_with_its_modulus_raised_fourfold_at_0_4_s_oscillates_at_half_its_period(tmp_path):
    """Scripted play through the CLI: --headless --until --at --probes. Period ~ 1 / sqrt(E): four times
    the modulus at t = 0.4 s halves the period from then on (measured from the tip probe's crossings)."""
    from taichi_fsi.config import load_scene
    K = load_scene(PLATE)[0].solids["plate"].material.K
    csv = tmp_path / "probes.csv"
    _cli([PLATE, "--headless", "--until", 0.9, "--at", 0.4, f"solids.plate.material.bulk_modulus={4 * K}",
          "--probes", csv])
    p = _csv(csv)
    t, u = p["t"], p["tip_uy"]
    assert t[-1] == pytest.approx(0.9)
    before = _half_periods(t, u, 0.0, 0.4)
    after = _half_periods(t, u, 0.45, 0.9)
    assert after / before == pytest.approx(0.5, rel=0.05), (before, after)


@pytest.mark.parametrize("scene", ["elastic_baffle", "dam_break_elastic_gate", "oscillating_plate",
                                   "dam_break_lobovsky", "dam_break", "hydrostatic"])
def test_live_plot_draws_the_benchmarks_references_and_the_run(scene):
    """benchmarks.live_plot through each benchmark's own loaders: references with data, and the run's curve
    from the probe columns (here a made-up series of the scene's probes)."""
    from taichi_fsi.benchmarks import live_plot
    from taichi_fsi.config import load_scene
    cfg, _ = load_scene(SCENES / f"{scene}.yaml")
    t = np.linspace(0.0, 0.2, 21)
    probes = {"t": t}
    for name, pr in cfg.probes.items():
        cols = [f"{name}_ux", f"{name}_uy"] if pr.kind == "solid_point" else [name]
        probes.update({c: 0.01 + 0.001 * t for c in cols})
    spec = live_plot(cfg, probes)
    runs = [c for c in spec["curves"] if c[3] == "run"]
    refs = [c for c in spec["curves"] if c[3] != "run"]
    assert runs and all(len(c[1]) == len(t) for c in runs)
    if cfg.benchmark != "hydrostatic":  # the still tank's benchmark has no reference curve to show
        assert refs and all(len(c[1]) > 3 and np.all(np.isfinite(c[2])) for c in refs)
    assert spec["xlabel"] and spec["ylabel"]


FALLING = """
name: falling_block
domain: {min: [-0.2, -1.5], max: [0.6, 0.3]}
resolution: {dx: 0.01}
time: {end: 1.0, dt: 0.002}
gravity: [0.0, -9.81]
fluids:
  water: {shape: {box: {min: [0.0, 0.0], max: [0.1, 0.1]}}, density: 1000, dynamic_viscosity: 1.0e-3}
solids:
  post:
    shape: {box: {min: [0.4, 0.0], max: [0.42, 0.1]}}
    clamp: {box: {min: [0.4, -0.02], max: [0.42, 0.0]}}
    material: {density: 1200, youngs_modulus: 2.0e6, poisson: 0.3}
probes:
  post_tip: {kind: solid_point, body: post, at: [0.4, 0.1]}
"""


@pytest.fixture(scope="module")
def falling(tmp_path_factory):
    """A water block in free fall beside a clamped post, in the headless playground (one build)."""
    from taichi_fsi.playground import Playground
    path = tmp_path_factory.mktemp("falling") / "falling_block.yaml"
    path.write_text(FALLING)
    pg = Playground(path, headless=True)
    pg.advance(2)  # compiles the step's kernels
    pg.apply("pull", [0.5, -1.0])  # and the hand's own one (a pull out of reach: nothing moves)
    pg.advance(1)
    pg.apply("pull", "off")
    return pg


def _mean_vy(pg):
    return float(np.mean(pg.sim.particles()["fluid"]["v"][:, 1]))


def test_gravity_set_to_zero_stops_the_falling_blocks_acceleration_within_one_step(falling):
    pg = falling
    dt = pg.sim.cfg.time.dt
    v0 = _mean_vy(pg)
    pg.advance(1)
    v1 = _mean_vy(pg)
    assert v1 - v0 == pytest.approx(-9.81 * dt, rel=1e-3)  # free fall: no pressure, g dt per step
    pg.apply("gravity", [0.0, 0.0])
    pg.advance(1)
    v2 = _mean_vy(pg)
    assert abs(v2 - v1) < 1e-3 * 9.81 * dt  # the very next step: no acceleration left
    pg.advance(2)
    assert abs(_mean_vy(pg) - v1) < 1e-3 * 9.81 * dt
    pg.apply("gravity", [0.0, -9.81])


def test_live_changes_build_and_compile_nothing_and_rederive_the_solid_substeps(falling):
    """No rebuild: Simulation.builds (every Simulation made) and Taichi's count of compiled kernels
    (profile.compiled_kernels) stand still across a change of every live parameter and the steps after it,
    and the solids' stable step follows timestep.py's rule for the new material."""
    from taichi_fsi.profile import compiled_kernels
    from taichi_fsi.simulation import Simulation
    from taichi_fsi.timestep import outer_step, solid_p_wave_speed, solid_stable_dt
    pg = falling
    sim = pg.sim
    solver_ids = (id(sim.fluid), id(sim.solid))
    builds, kernels = Simulation.builds, compiled_kernels()
    dt_s = sim.solid.stable_dt()
    pg.apply("solids.post.material.youngs_modulus", 8.0e6)  # four times: c_p twice, dt_S half
    pg.apply("solids.post.material.density", 1200.0)
    pg.apply("fluids.water.dynamic_viscosity", 5.0e-3)
    pg.apply("shifting.eps", 0.1)
    pg.apply("time.cfl", 0.15)
    pg.apply("pull", [0.05, 0.0, 0.5, 0.0])
    pg.advance(2)
    pg.apply("pull", "off")
    pg.advance(1)
    assert (Simulation.builds, compiled_kernels()) == (builds, kernels)
    assert (id(sim.fluid), id(sim.solid)) == solver_ids and pg.sim is sim
    assert sim.solid.stable_dt() == pytest.approx(0.5 * dt_s, rel=1e-12)
    assert sim.solid.stable_dt() == solid_stable_dt(sim.cfg, solid_p_wave_speed(sim.cfg))
    _, nsub = outer_step(sim.cfg, sim.t, sim.cfg.time.dt, sim.solid.stable_dt())
    assert sim.substeps_total >= nsub
    assert sim.fluid.visc.nu_k[None] == pytest.approx(5.0e-6)
    assert sim.fluid.shift.eps[None] == 0.1


def test_a_key_that_needs_a_rebuild_is_refused_naming_it(falling):
    from taichi_fsi.config import SceneError
    with pytest.raises(SceneError, match="resolution.dx: not a live key"):
        falling.sim.set("resolution.dx", 0.02)
    with pytest.raises(SceneError, match="time.cfl"):
        falling.sim.set("time.cfl", 5.0)  # validated like a scene: the rule's range


def test_the_hand_drags_the_fluid_near_it_along_with_it(falling):
    """The hand at the block's side moving at 1 m/s in +x with grip k: in one step the particles within
    reach gain dt k (1 - r/R)^2 (U - u) through u* and the pressure solve; the far side does not feel it."""
    from taichi_fsi.fluid.viscosity import PULL_RADIUS
    pg = falling
    pg.apply("gravity", [0.0, 0.0])
    pg.advance(1)
    f0 = pg.sim.particles()["fluid"]
    at = (float(f0["x"][:, 0].max()), float(np.mean(f0["x"][:, 1])))
    pg.apply("pull_grip", 100.0)
    pg.apply("pull", [at[0], at[1], 1.0, 0.0])
    pg.advance(1)
    pg.apply("pull", "off")
    f = pg.sim.particles()["fluid"]
    dv = f["v"] - f0["v"]
    R = PULL_RADIUS * pg.sim.cfg.h
    r = np.hypot(f0["x"][:, 0] - at[0], f0["x"][:, 1] - at[1])
    near, far = r < 0.5 * R, r > 1.5 * R
    assert near.sum() >= 3 and far.sum() > 10
    expected = pg.sim.cfg.time.dt * 100.0 * (1.0 - r[near] / R) ** 2 * (1.0 - f0["v"][near, 0])
    assert np.mean(dv[near, 0]) > 0.3 * np.mean(expected)  # the pressure solve spreads some of it
    assert np.mean(np.abs(dv[near, 0])) > 10 * np.mean(np.abs(dv[far, 0]))
    pg.apply("gravity", [0.0, -9.81])


class _Window:
    """The window's input as _events reads it: queued (type, key) events and a cursor (0..1, origin bottom left)."""

    def __init__(self, cursor):
        self.cursor, self.queue = cursor, []

    def get_events(self):
        out, self.queue = [type("Event", (), {"type": t, "key": k})() for t, k in self.queue], []
        return out

    def get_cursor_pos(self):
        return self.cursor


def test_the_hand_follows_the_cursor_only_while_the_button_is_held_and_a_scripted_hand_stays_put(falling):
    """A scripted hand (--at T pull=[x, y]) stays where the script put it whatever the cursor does over the view;
    a press of the left button in the view grabs the hand there, it follows the cursor while held, and lets go on
    release."""
    import taichi as ti
    pg = falling
    saved, gui = (pg.gui, pg.ti), _Window((0.2, 0.5))
    pg.gui, pg.ti = gui, ti
    pg.apply("pull", [0.1, 0.05])
    for _ in range(3):
        pg._events()
    assert pg.pull_at == (0.1, 0.05)  # the cursor sits over the view, no button: the script's hand
    gui.queue.append((ti.GUI.PRESS, ti.GUI.LMB))
    pg._events()
    grabbed = pg._to_domain(0.2, 0.5)
    assert grabbed is not None and pg.pull_at == pytest.approx(grabbed)
    gui.cursor = (0.25, 0.5)
    pg._events()
    assert pg.pull_at == pytest.approx(pg._to_domain(0.25, 0.5)) and pg.pull_at[0] > grabbed[0]
    gui.queue.append((ti.GUI.RELEASE, ti.GUI.LMB))
    pg._events()
    assert pg.pull_at is None
    pg.gui, pg.ti = saved


def test_a_saved_scene_reruns_to_the_same_probes(tmp_path):
    """Start values (--at 0) in the playground, then `save`: Simulation.from_scene on the saved file runs to
    the same probes, bit for bit."""
    from taichi_fsi.playground import Playground, parse_at
    from taichi_fsi.simulation import Simulation
    pg = Playground(PLATE, headless=True, schedule=parse_at([("0", "solids.plate.material.density=1500"),
                                                             ("0", "solids.plate.material.youngs_modulus=6e6")]))
    pg.loop(until=0.08)
    saved = pg.save(tmp_path / "found.yaml")
    sim = Simulation.from_scene(saved, render=False)
    sim.run(until=0.08)
    a, b = pg.sim.probes(), sim.probes()
    assert list(a) == list(b) and len(a["t"]) > 10
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert sim.cfg.solids["plate"].material.density == 1500.0
    pg.apply("solids.plate.material.poisson", 0.35)  # a change during the run: the saved scene has it
    from taichi_fsi.config import load_scene
    assert load_scene(pg.save(tmp_path / "later.yaml"))[0].solids["plate"].material.poisson == 0.35


def test_a_bad_at_is_a_scene_error_before_anything_runs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "taichi_fsi", "playground", str(PLATE), "--headless",
                        "--at", "0.1", "resolution.dx=0.01"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "resolution.dx: not a live key" in r.stderr


@pytest.fixture
def display():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb not installed (.ci/run installs it)")
    disp = f":{90 + os.getpid() % 50}"
    proc = subprocess.Popen(["Xvfb", disp, "-screen", "0", "1600x1000x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    yield disp
    proc.terminate()
    proc.wait(timeout=10)


def test_window_shows_the_moving_plate_its_colour_bar_and_the_live_plot(tmp_path, display):
    """A real window under Xvfb: 15 frames, then the screenshot. The plate's pixels are coloured where the
    frame composer puts them, the tip has risen, and the plot panel has the run's red curve."""
    import imageio.v3 as iio

    from taichi_fsi.config import load_scene
    from taichi_fsi.playground import FRAME_W, PANEL, PLOT_W
    from taichi_fsi.render.frame import FrameComposer
    shot = tmp_path / "pg.png"
    _cli([PLATE, "--frames", 15, "--screenshot", shot, "--field", "displacement"],
         env=dict(os.environ, DISPLAY=display))
    img = iio.imread(shot)[..., :3].astype(int)
    cfg, _ = load_scene(PLATE)
    (x0, y0), (x1, y1) = cfg.domain.min, cfg.domain.max
    c = FrameComposer((x0, y0, x1, y1), FRAME_W, "displacement", cfg.dx)
    assert img.shape[1] == c.W + PLOT_W + PANEL
    col = lambda x: int(c.LEFT + (x - x0) * c.scale)  # noqa: E731
    row = lambda y: int(c.H - c.bottom - c.hr + (y1 - y) * c.scale)  # noqa: E731
    coloured_px = np.abs(img - 255).sum(axis=2) > 60
    assert coloured_px[row(0.0) - 2:row(0.0) + 3, col(0.1) - 2:col(0.1) + 3].mean() > 0.5  # particles
    assert np.all(img[row(0.045), col(0.05)] >= 250)  # background
    tip = np.flatnonzero(coloured_px[:, col(0.19) - 2:col(0.19) + 3].any(axis=1))
    assert tip.size and tip.min() < row(0.0105)  # the tip has moved up from the lattice's top y = 0.01
    plot = img[:, c.W:c.W + PLOT_W]
    red = (plot[..., 0] > 180) & (plot[..., 1] < 90) & (plot[..., 2] < 90)
    assert red.sum() > 30  # the run's curve
    bar = img[row(y1) + 5:row(y0) - 5, c.LEFT + c.wr + 14:c.LEFT + c.wr + 26]
    assert len({tuple(p) for p in bar.reshape(-1, 3)}) > 50  # the colour bar's ramp
