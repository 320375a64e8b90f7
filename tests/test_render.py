"""Off-screen rendering: raster colours at known particle positions, the MP4 frame count and size,
named snapshots, and `render_run_dir` remaking frames from saved states. Synthetic particle
snapshots only (no physics), so these stay fast."""
import numpy as np
import pytest

from taichi_fsi import output as io
from taichi_fsi import render
from taichi_fsi.config import build_scene, load_scene, resolved_dict
from taichi_fsi.geometry import solid_layout


def _plate(scene_path, **over):
    ov = {"output.image_width": 401, "benchmark": "none", **over}  # odd on purpose: frames must come out even
    cfg, _ = load_scene(scene_path("oscillating_plate"), ov)
    return cfg


def _plate_parts(cfg, t):
    lay = solid_layout(cfg)
    X = lay.x
    xi = np.clip(X[:, 0], 0, None) / 0.2
    u = np.zeros_like(X)
    u[:, 1] = 0.03 * np.sin(2 * np.pi * t) * xi ** 2
    sig = np.zeros((len(X), 2, 2))
    sig[:, 0, 0] = -2e5 * np.sin(2 * np.pi * t) * X[:, 1] / 0.01 * (1 - xi)
    return {"solid": {"x": X + u, "X0": X, "u": u, "v": np.zeros_like(X), "sigma": sig,
                      "block": lay.block, "clamped": lay.extra["clamped"]}}


class FakeSim:
    def __init__(self, cfg):
        self.cfg, self.t, self.steps, self.timers = cfg, 0.0, 0, {"render": 0.0}

    def particles(self):
        return _plate_parts(self.cfg, self.t)

    def probe_arrays(self):
        return {}


def test_raster_colours_particles_and_background():
    W, H = 64, 48
    r = render.Rasteriser(W, H, 3)
    scale = 10.0  # px per metre, extent x in [0, 6.4], y in [0, 4.8]
    x = np.array([[1.0, 1.0], [3.0, 2.4], [5.0, 4.0]])
    spans = r.upload([(x[:1], None), (x[1:], np.array([0.0, 1.0]))])
    r.set_cmap("viridis")
    r.clear(*render.BACKGROUND)
    r.splat(*spans[0], 0, *render.WALL_GREY, 0.0, 1.0, 0.0, 4.8, scale, 5.0)
    r.splat(*spans[1], 1, 0, 0, 0, 0.0, 1.0, 0.0, 4.8, scale, 5.0)
    img = r.img.to_numpy()
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    lut = render.cmap_lut("viridis").astype(np.uint8)  # the kernel truncates the +0.5-rounded table
    px = lambda p: (int((4.8 - p[1]) * scale), int(p[0] * scale))  # (row, col), row 0 at the top
    assert tuple(img[px(x[0])]) == render.WALL_GREY
    assert tuple(img[px(x[1])]) == tuple(lut[0])  # value 0 -> low end of the colormap
    assert tuple(img[px(x[2])]) == tuple(lut[255])
    # a disc of radius 5 px: 4 px away is coloured, 7 px away is background
    j, i = px(x[1])
    assert tuple(img[j, i + 4]) == tuple(lut[0])
    assert tuple(img[j, i + 7]) == render.BACKGROUND
    painted = (img != 255).any(axis=2)
    assert 3 * 60 < painted.sum() < 3 * 100  # ~ pi 5^2 = 79 px per particle, no stray pixels


def test_frame_png_has_particles_where_they_are(tmp_path, scene_path):
    import imageio.v2 as imageio
    cfg = _plate(scene_path)
    rr = render.RunRenderer(cfg, tmp_path, colour_range=(-0.03, 0.03))
    sim = FakeSim(cfg)
    sim.t = 0.25  # tip up: uy = 0.03 at x = 0.2
    rr.frame(sim, 0)
    rr.finish()
    img = imageio.imread(tmp_path / "frames" / "00000.png")[:, :, :3]
    c = rr.composer
    assert img.shape == (c.H, c.W, 3) and c.W % 2 == 0 and c.H % 2 == 0
    r0 = c.H - c.bottom - c.hr

    def at(x, y):
        return img[r0 + int((c.extent[3] - y) * c.scale), c.LEFT + int((x - c.extent[0]) * c.scale)]
    parts = sim.particles()["solid"]
    k = int(np.argmax(parts["u"][:, 1]))  # the tip particle, red end of coolwarm
    tip = at(*parts["x"][k])
    assert tip[0] > 150 and tip[2] < 80, tip
    assert tuple(at(-0.004, 0.0)) == render.CLAMP_GREY  # clamp
    assert tuple(at(0.1, -0.1)) == render.BACKGROUND  # empty domain
    assert tuple(at(0.25, 0.1)) == render.BACKGROUND


def test_video_frame_count_size_and_snapshots(tmp_path, scene_path):
    import imageio.v2 as imageio
    cfg = _plate(scene_path, **{"output.snapshots": [0.05, 0.1], "output.fps": 10})
    rr = render.RunRenderer(cfg, tmp_path)
    sim = FakeSim(cfg)
    n = 7
    for i in range(n):
        sim.t, sim.steps = 0.02 * i, i
        rr.frame(sim, i)
        rr.maybe_snapshot(sim)
    summary = {"wall_time_s": 1.0}
    rr.close(sim, summary)
    assert summary["render"]["frames"] == n
    assert sorted(p.name for p in (tmp_path / "snapshots").glob("*.png")) == ["sheet.png", "t_0.05.png", "t_0.1.png"]
    snaps = render.load_snapshots(tmp_path)
    assert [t for _, t in snaps] == pytest.approx([0.06, 0.1])  # the first frame at or after each time
    assert snaps[0][0]["solid"]["sigma"].shape[1:] == (2, 2)
    assert len(list((tmp_path / "frames").glob("*.png"))) == n
    reader = imageio.get_reader(tmp_path / "video.mp4")
    frames = [f for f in reader]
    meta = reader.get_meta_data()
    reader.close()
    assert len(frames) == n
    assert frames[0].shape == (rr.composer.H, rr.composer.W, 3)
    assert meta["fps"] == 10
    assert not list(tmp_path.glob(".video*"))  # the temporary name is gone
    assert sim.timers["render"] > 0  # snapshots and closing the video count as rendering


def test_colour_range_ratchet_and_physical_scale():
    """The frames' ratchet is the colour range rule over the frames so far: the round number at or above
    the 99th percentile of |value| (and the physical scale), widened only, never narrowed."""
    cr = render.ColourRange("sigma_xx")
    assert cr.limits() == (-1.0, 1.0) and not cr.update(np.zeros(5))
    assert cr.update(np.array([3.0e4, -7.9e4]))  # 99th percentile 7.85e4 -> 8e4
    assert cr.limits() == (-8.0e4, 8.0e4)
    assert not cr.update(np.array([7.9e4]))  # inside: no change, no flicker
    assert not cr.update(np.array([1.0e3]))  # never narrowed
    assert cr.update(np.array([1.2e5])) and cr.limits() == (-1.5e5, 1.5e5) and cr.changes == 2
    raw = {"name": "tank", "domain": {"min": [-0.1, -0.1], "max": [1.1, 1.1]}, "resolution": {"dx": 0.02},
           "time": {"end": 0.1}, "fluids": {"water": {"shape": {"box": {"min": [0, 0], "max": [1.0, 0.5]}}}}}
    cfg = build_scene(raw)
    lo, hi = render.physical_range(cfg, "pressure")
    assert lo == 0.0 and hi == pytest.approx(1000 * 9.81 * 0.5)
    assert render.physical_range(cfg, "velocity")[1] == pytest.approx(np.sqrt(2 * 9.81 * 0.5))
    assert render.resolve_field(cfg) == "pressure"
    # pressure: [0, the round number above rho g H] from the first frame; a spike in under 1 % of the
    # particles leaves it, an impact that lifts the percentile widens it
    cr = render.ColourRange("pressure", render.physical_range(cfg, "pressure"))
    assert cr.limits() == (0.0, 5000.0)
    p = np.linspace(0.0, 4905.0, 1000)
    assert not cr.update(np.concatenate([p, [9.0e4] * 5]))
    assert cr.update(np.concatenate([p, [7.0e3] * 50])) and cr.limits() == (0.0, 8000.0)


def test_render_run_dir_remakes_frames_from_states(tmp_path, scene_path):
    import imageio.v2 as imageio
    import yaml
    cfg = _plate(scene_path, **{"output.states": True})
    io.atomic_write_text(tmp_path / "scene.resolved.yaml", yaml.safe_dump(resolved_dict(cfg), sort_keys=False))
    n = 5
    for i in range(n):
        flat = {"t": np.float64(0.05 * i)}
        for ph, d in _plate_parts(cfg, 0.05 * i).items():
            flat.update({f"{ph}/{k}": v for k, v in d.items()})
        io.write_npz(tmp_path / "states" / f"{i:05d}.npz", flat)
    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "00099.png").write_bytes(b"stale")
    info = render.render_run_dir(tmp_path, field="sigma_xx", fps=5)
    assert info["frames"] == n and info["field"] == "sigma_xx" and info["range_kind"] == "fixed"
    # one range for the whole run: the colour range rule over all states, the round number above the
    # largest 99th percentile of |sigma_xx| (the clamp's particles left out: drawn grey)
    m = max(np.quantile(np.abs(render.coloured_values(_plate_parts(cfg, 0.05 * i), "sigma_xx")), 0.99)
            for i in range(n))
    assert info["range"] == [-render.nice_ceil(m), render.nice_ceil(m)] and render.nice_ceil(m) >= m
    assert sorted(p.stem for p in (tmp_path / "frames").glob("*.png")) == [f"{i:05d}" for i in range(n)]
    reader = imageio.get_reader(tmp_path / "video.mp4")
    assert sum(1 for _ in reader) == n
    reader.close()
    a = imageio.imread(tmp_path / "frames" / "00000.png")
    b = imageio.imread(tmp_path / "frames" / "00001.png")
    assert a.shape == b.shape and (a != b).any()  # the frames follow the states


def test_snapshot_sheet_and_draw_particles(tmp_path, scene_path):
    import imageio.v2 as imageio
    cfg = _plate(scene_path)
    snaps = [(_plate_parts(cfg, t), t) for t in (0.0, 0.1, 0.2, 0.25)]
    p = render.snapshot_sheet(tmp_path / "sheet.png", snaps, "uy", cfg.dx, ncols=2)
    img = imageio.imread(p)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    p = render.field_panels(tmp_path / "fig5.png", snaps[-1][0], ["uy", "sigma_xx"], cfg.dx, t=0.25)
    assert imageio.imread(p).shape[1] > imageio.imread(p).shape[0]  # panels side by side


def test_class_sheet_draws_each_particle_in_its_class_colour_where_it_is(tmp_path):
    """Two fluid particles, class 0 at (0, 0) and class 3 at (0.1, 0), dx = 0.02: the axes span their
    bounding box + dx, so x = -0.02..0.12 and y = -0.02..0.02 fill the frame lines."""
    import imageio.v2 as imageio
    cls = {"fluid": {"x": np.array([[0.0, 0.0], [0.1, 0.0]]), "cls": np.array([0, 3])}}
    img = imageio.imread(render.snapshot_sheet(tmp_path / "cls.png", [cls], "particle_class", 0.02))
    img = img[:, :, :3].astype(int)
    interior, near, surface, splashed = [(img == c).all(axis=2) for c in render.CLASS_COLOURS]
    legend = min(np.nonzero(near)[0].min(), np.nonzero(surface)[0].min())  # only the legend has these
    assert all(m[legend:].any() for m in (interior, near, surface, splashed))  # the legend: all four
    for m in (interior, near, surface, splashed):
        m[legend - 2:] = False  # the axes above the legend from here on
    assert not near.any() and not surface.any()
    (rb, cb), (rr, cr) = [np.nonzero(m) for m in (interior, splashed)]
    dark = lambda line: np.nonzero(line.max(axis=1) < 100)[0]  # frame lines, ticks, labels
    row = int(round(rb.mean()))
    left = dark(img[row, :cb.min()]).max() - 0.5  # the frame lines either side of the particles
    right = dark(img[row]).max()
    scale = (right - left) / 0.14  # px per metre
    x_px = lambda x: left + (x + 0.02) * scale
    top, bottom = dark(img[:legend - 2, int(round(x_px(0.03)))])[[0, -1]]  # a column clear of tick labels
    assert (bottom - top) / 0.04 == pytest.approx(scale, rel=0.02)  # equal aspect
    for r, c, x in ((rb, cb, 0.0), (rr, cr, 0.1)):
        assert abs(c.mean() - x_px(x)) < 2 and abs(r.mean() - (top + bottom) / 2) < 2  # where it is
        d = c.max() - c.min() + 1
        assert 0.9 * 0.02 * scale < d <= 0.02 * scale + 1  # a disc one dx wide
        assert np.hypot(r - r.mean(), c - c.mean()).max() <= d / 2 + 1  # and nothing elsewhere
        assert len(r) == pytest.approx(np.pi / 4 * d ** 2, rel=0.1)


def test_png_writer_round_trip():
    import imageio.v2 as imageio
    import io as _io
    a = (np.random.default_rng(0).random((37, 51, 3)) * 255).astype(np.uint8)
    b = imageio.imread(_io.BytesIO(render.png_bytes(a)), format="png")
    assert b.shape == a.shape and (b == a).all()


def test_resumed_run_video_holds_every_frame(tmp_path, scene_path):
    import imageio.v2 as imageio
    cfg = _plate(scene_path, **{"output.snapshots": [0.02]})
    sim = FakeSim(cfg)
    for first, last in ((0, 3), (3, 5)):  # a run stopped after frame 2, then resumed
        rr = render.RunRenderer(cfg, tmp_path)
        for i in range(first, last):
            sim.t, sim.steps = 0.02 * i, i
            rr.frame(sim, i)
            rr.maybe_snapshot(sim)
        rr.finish()
        if first:
            assert rr.snapshots == []  # t = 0.02 was written before the resume
    reader = imageio.get_reader(tmp_path / "video.mp4")
    assert sum(1 for _ in reader) == 5
    reader.close()


def test_run_with_the_stepper_writes_frames_video_and_timer(tmp_path, scene_path):
    """End to end through Simulation (coarse plate, 3 output intervals): the stepper's hooks."""
    import json
    import imageio.v2 as imageio
    from taichi_fsi.simulation import Simulation
    ov = {"resolution.dx": 0.005, "time.end": 0.03, "output.every": 0.01, "output.snapshots": [0.02],
          "output.image_width": 320, "benchmark": "none"}
    sim = Simulation.from_scene(scene_path("oscillating_plate"), overrides=ov, out_dir=tmp_path)
    summary = sim.run()
    assert summary["status"] == "ok", summary["message"]
    s = json.loads((tmp_path / "summary.json").read_text())
    r = s["render"]
    assert r["frames"] == 4 and r["snapshots"] == ["snapshots/t_0.02.png"]
    assert 0 < s["timers_s"]["render"] < s["wall_time_s"] and 0 < r["render_share_of_wall"] < 1
    reader = imageio.get_reader(tmp_path / "video.mp4")
    assert sum(1 for _ in reader) == 4
    reader.close()


def test_geometry_reads_the_scene_without_importing_config():
    """config imports geometry (its shape checks fill shapes); geometry imports config only for its
    annotations (under TYPE_CHECKING), so the two are no import cycle; a fresh interpreter importing
    geometry does not load config."""
    import ast
    import subprocess
    import sys
    from pathlib import Path

    import taichi_fsi.geometry as geometry
    tree = ast.parse(Path(geometry.__file__).read_text())
    guarded = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
               for b in node.body for n in ast.walk(b)}
    runtime = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and id(n) not in guarded
               and (n.module or "").split(".")[0] == "config" and n.level == 1]
    assert not runtime
    code = "import sys, taichi_fsi.geometry; print('taichi_fsi.config' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False"


def test_config_imports_no_solid_module(scene_path):
    """config's validate checks a mirror clamp with geometry.mirror_partners (re-exported by solid.reference);
    solid imports config, so a fresh interpreter importing config, and loading a scene with a mirror clamp,
    loads no taichi_fsi.solid module (no config <-> solid import cycle)."""
    import subprocess
    import sys
    solid = "print('solid:', [m for m in sys.modules if m.startswith('taichi_fsi.solid')])"
    code = f"import sys, taichi_fsi.config as c; {solid}; c.load_scene({str(scene_path('oscillating_plate'))!r}); {solid}"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert [ln for ln in out.splitlines() if ln.startswith("solid:")] == ["solid: []", "solid: []"]


def test_no_module_imports_the_package_root():
    """The package's root re-exports the API (``init``, ``Simulation``) and imports ``simulation`` lazily; no module
    of the package but its entry points (cli, __main__: nothing imports them) imports the root (``from . import x``
    with x no submodule, ``import taichi_fsi``, ``from taichi_fsi import x``), so the root and its modules form no
    import cycle."""
    import ast
    from pathlib import Path

    import taichi_fsi
    root = Path(taichi_fsi.__file__).parent
    subs = {p.stem for p in root.iterdir() if p.suffix == ".py"} | {p.name for p in root.iterdir() if p.is_dir()}
    bad = []
    for path in root.rglob("*.py"):
        if path.relative_to(root).as_posix() in ("__init__.py", "cli.py", "__main__.py"):
            continue
        depth = len(path.relative_to(root).parts) - (path.name == "__init__.py")  # the level that names the root
        for n in ast.walk(ast.parse(path.read_text())):
            if isinstance(n, ast.ImportFrom):
                to_root = (n.level == depth and not n.module) or (n.level == 0 and n.module == "taichi_fsi")
                if to_root and any(a.name not in subs for a in n.names):
                    bad.append(f"{path.relative_to(root)}:{n.lineno}")
            if isinstance(n, ast.Import) and any(a.name == "taichi_fsi" for a in n.names):
                bad.append(f"{path.relative_to(root)}:{n.lineno}")
    assert not bad, bad


def test_no_module_over_500_lines_and_no_class_over_400():
    """The package's layout stays readable: every module under 500 lines, every class under 400 (a module that
    grows past them is split by what its parts do, as validate.py's benchmark registry went to bounds.py)."""
    import ast
    from pathlib import Path

    import taichi_fsi
    root = Path(taichi_fsi.__file__).parent
    long_modules, long_classes = [], []
    for path in root.rglob("*.py"):
        text = path.read_text()
        if len(text.splitlines()) > 500:
            long_modules.append(f"{path.relative_to(root)}: {len(text.splitlines())}")
        for n in ast.walk(ast.parse(text)):
            if isinstance(n, ast.ClassDef) and n.end_lineno - n.lineno + 1 > 400:
                long_classes.append(f"{path.relative_to(root)}:{n.name}: {n.end_lineno - n.lineno + 1}")
    assert not long_modules and not long_classes, (long_modules, long_classes)


def _zoned(zones):
    from taichi_fsi.config import build_scene
    return build_scene({"name": "z", "domain": {"min": [0.0, 0.0], "max": [1.0, 0.5]}, "resolution": {"dx": 0.05},
                        "time": {"end": 0.1}, "fluids": {"w": {"shape": {"box": {"min": [0.2, 0.1],
                                                                                  "max": [0.4, 0.3]}}}},
                        "damping_zones": zones})


def test_a_damping_zones_band_is_the_extents_part_past_its_inner_edge():
    """In the extent [0, 1] x [0, 0.5]: a zone along -x from x = 0.2 is the strip x < 0.2 (0.1 m^2); a diagonal
    one from (0.8, 0) towards (1, 0.2) is the trapezoid x + y >= 0.8, 0.2 wide at y = 0 and 0.7 at y = 0.5
    (0.225 m^2); one wholly outside the extent draws nothing."""
    extent = (0.0, 0.0, 1.0, 0.5)
    area = lambda p: 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], 1)) - np.dot(p[:, 1], np.roll(p[:, 0], 1)))
    (strip,) = render.damping_bands(_zoned({"a": {"start": [0.2, 0.3], "end": [0.0, 0.3], "rate": 5.0}}), extent)
    assert strip[:, 0].min() == 0.0 and strip[:, 0].max() == pytest.approx(0.2) and area(strip) == pytest.approx(0.1)
    (corner,) = render.damping_bands(_zoned({"b": {"start": [0.8, 0.0], "end": [1.0, 0.2], "rate": 5.0}}), extent)
    assert area(corner) == pytest.approx(0.225)
    assert render.damping_bands(_zoned({"c": {"start": [1.5, 0.0], "end": [2.0, 0.0], "rate": 5.0}}), extent) == []


def test_a_frame_tints_the_damping_zone_behind_the_particles_and_nothing_else():
    """The strip x < 0.2 m of a 1 m wide frame: its background pixels are ZONE_TINT, the rest white; a particle
    inside the strip keeps its own colour."""
    from taichi_fsi.render.frame import FrameComposer
    cfg = _zoned({"a": {"start": [0.2, 0.0], "end": [0.0, 0.0], "rate": 5.0}})
    extent = (0.0, 0.0, 1.0, 0.5)
    c = FrameComposer(extent, 500, "pressure", 0.05, bands=render.damping_bands(cfg, extent))
    parts = {"fluid": {"x": np.array([[0.1, 0.25]]), "p": np.array([0.0]), "v": np.zeros((1, 2))}}
    img = c.rasterise(parts, (0.0, 1.0))
    cols = (np.arange(c.wr) + 0.5) / c.scale  # each column's x
    tinted = (img == render.ZONE_TINT).all(axis=2)
    white = (img == render.BACKGROUND).all(axis=2)
    assert tinted[:, cols < 0.195].mean() > 0.97 and not tinted[:, cols > 0.205].any()
    assert white[:, cols > 0.205].all()
    row, col = int(0.25 * c.scale), int(0.1 * c.scale)  # the particle's centre
    assert not tinted[row, col] and not white[row, col]
