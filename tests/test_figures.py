"""Figures that read: the one colour-range rule (frames, sheets and mirrors), frames cropped to the
bodies, colour bars and legends whose labels do not overlap each other or the data, the wave gauge's
references about the signal's own mean, one font family. Synthetic snapshots and probes (no physics)."""
import math

import numpy as np
import pytest

from taichi_fsi import render
from taichi_fsi.config import load_scene
from taichi_fsi.render import figures as figmod


@pytest.fixture
def captured(monkeypatch):
    """The figures the package makes, kept open (save_figure replaced): [(fig, path)]."""
    out = []

    def keep(fig, path, dpi=130, title=None):
        figmod.finish_figure(fig, dpi, title)
        fig.canvas.draw()
        out.append((fig, path))
        return path
    monkeypatch.setattr(figmod, "save_figure", keep)
    monkeypatch.setattr(render, "save_figure", keep)
    yield out
    import matplotlib.pyplot as plt
    for fig, _ in out:
        plt.close(fig)


def _plate(scene_path):
    from taichi_fsi.geometry import solid_layout
    cfg, _ = load_scene(scene_path("oscillating_plate"), {"benchmark": "none"})
    lay = solid_layout(cfg)
    X = lay.x
    xi = np.clip(X[:, 0], 0, None) / 0.2
    u = np.zeros_like(X)
    u[:, 1] = 0.02 * xi ** 2
    sig = np.zeros((len(X), 2, 2))
    sig[:, 0, 0] = -6.0e4 * X[:, 1] / 0.01 * (1 - xi)
    sig[:, 1, 1] = 6.0e5 * X[:, 1] / 0.01 * (1 - xi)  # Fig. 8's sigma_yy: tick labels of six digits
    return cfg, {"solid": {"x": X + u, "X0": X, "u": u, "v": np.zeros_like(X), "sigma": sig,
                           "block": lay.block, "clamped": lay.extra["clamped"]}}


def _scatter_clims(fig):
    return [tuple(c.get_clim()) for ax in fig.axes for c in ax.collections if c.get_array() is not None]


def test_the_colour_range_rule():
    # magnitudes from 0, signed fields symmetric, the round number at or above the larger of the
    # percentile and the physical scale
    assert render.colour_limits("pressure", 1234.0) == (0.0, 1500.0)
    assert render.colour_limits("pressure", 1234.0, scale=2900.0) == (0.0, 3000.0)
    assert render.colour_limits("pressure", 1234.0, scale=(0.0, 2900.0)) == (0.0, 3000.0)
    assert render.colour_limits("sigma_yy", 5.1e5) == (-6.0e5, 6.0e5)
    assert render.colour_limits("uy", 0.0) == (-1.0, 1.0) and render.colour_limits("von_mises", 0.0) == (0.0, 1.0)
    assert render.colour_limits("particle_class", 7.0) == (0.0, 4.0)
    # the percentile: a spike in under 1 % of the particles does not set the range
    v = np.concatenate([np.linspace(0.0, 1.0e3, 995), [5.0e4] * 5, [np.nan]])
    assert render.range_top(v) == pytest.approx(1.0e3, rel=0.02)
    assert render.snapshots_limits("pressure", [v, None, np.array([1.6e3])]) == (0.0, 2000.0)


def test_frames_sheets_and_mirrors_share_the_rule(captured, tmp_path, scene_path):
    """The same snapshot gives the same range in a frame (ColourRange), a sheet and a field panel."""
    cfg, parts = _plate(scene_path)
    for field in ("sigma_yy", "uy"):
        vals = render.coloured_values(parts, field)
        rule = render.colour_limits(field, render.range_top(vals))
        cr = render.ColourRange(field)
        cr.update(vals)
        assert cr.limits() == rule
        render.snapshot_sheet(tmp_path / "sheet.png", [(parts, 0.1)], field, cfg.dx)
        render.field_panels(tmp_path / "panel.png", parts, [field], cfg.dx)
        sheet, panel = captured[-2][0], captured[-1][0]
        assert set(_scatter_clims(sheet)) == {rule} and set(_scatter_clims(panel)) == {rule}
    # pressure with its physical scale: frames, sheets and the run's sheet read rho g H the same way
    cfg_t, _ = load_scene(scene_path("hydrostatic"))
    fl = render.layout_snapshot(cfg_t)
    scale = render.physical_scale(cfg_t, "pressure")
    rule = render.colour_limits("pressure", render.range_top(fl["fluid"]["p"]), scale)
    cr = render.ColourRange("pressure", render.physical_range(cfg_t, "pressure"))
    cr.update(fl["fluid"]["p"])
    assert cr.limits() == rule
    render.snapshot_sheet(tmp_path / "sheet.png", [(fl, 0.0)], "pressure", cfg_t.dx, scale=scale)
    assert set(_scatter_clims(captured[-1][0])) == {rule}


def test_frames_are_cropped_to_the_bodies(tmp_path, scene_path):
    """The gate's frames: a box holding every fluid and solid particle (and the tank), well inside
    the domain (0.84 x 0.62 m: room for spray); a scene without walls keeps its domain."""
    cfg, _ = load_scene(scene_path("dam_break_elastic_gate"), {"resolution.dx": 0.006, "resolution.solid_dx": 0.0025})
    ext = render.frame_extent(cfg)
    parts = render.layout_snapshot(cfg)
    for ph in ("fluid", "solid", "wall"):
        x = parts[ph]["x"]
        assert (x[:, 0] >= ext[0]).all() and (x[:, 1] >= ext[1]).all() and (x[:, 0] <= ext[2]).all() \
            and (x[:, 1] <= ext[3]).all(), ph
    assert render.outside(parts, ext) == 0
    dom = (cfg.domain.min[0], cfg.domain.min[1], cfg.domain.max[0], cfg.domain.max[1])
    assert dom[0] <= ext[0] and dom[1] <= ext[1] and ext[2] <= dom[2] and ext[3] <= dom[3]
    area = (ext[2] - ext[0]) * (ext[3] - ext[1])
    assert area < 0.45 * (dom[2] - dom[0]) * (dom[3] - dom[1])
    assert ext[3] < 0.21  # the tank's walls are 0.2 m high; the domain goes to 0.6 m
    rr = render.RunRenderer(cfg, tmp_path, colour_range=(0.0, 1.0))
    rr.render(parts, 0.0)
    assert rr.composer.extent == pytest.approx(ext)
    spray = {"fluid": {"x": np.array([[0.05, 0.5]]), "p": np.zeros(1)}}
    assert render.outside(spray, ext) == 1
    cfg_p, _ = load_scene(scene_path("oscillating_plate"))
    assert render.frame_extent(cfg_p) == (cfg_p.domain.min[0], cfg_p.domain.min[1], cfg_p.domain.max[0],
                                          cfg_p.domain.max[1])


def _boxes(fig, texts):
    r = fig.canvas.get_renderer()
    return [t.get_window_extent(r) for t in texts if t.get_visible() and t.get_text()]


def _overlaps(boxes):
    return [(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:] if a.overlaps(b)]


def test_colour_bar_tick_labels_do_not_overlap(captured, tmp_path, scene_path):
    """Fig. 8's layout (two horizontal colour bars of stresses up to 6e5 Pa): short units (kPa), few
    ticks, no two tick labels touching."""
    cfg, parts = _plate(scene_path)
    render.field_panels(tmp_path / "fig8.png", parts, ["sigma_xx", "sigma_yy"], cfg.dx, t=0.14, title="stresses")
    fig = captured[-1][0]
    bars = [ax for ax in fig.axes if hasattr(ax, "_colorbar")]
    assert len(bars) == 2
    for cax in bars:
        labels = cax.xaxis.get_ticklabels()
        assert 2 <= len([t for t in labels if t.get_text()]) <= 6
        assert not _overlaps(_boxes(fig, labels))
        assert "[kPa]" in cax.xaxis.get_label().get_text()
    assert render.unit_scale("p [Pa]", 0.0, 1500.0) == ("p [Pa]", 1.0)
    assert render.unit_scale("s [Pa]", -6e5, 6e5) == ("s [kPa]", 1e-3)
    assert render.unit_scale("s [Pa]", 0.0, 2e7) == ("s [MPa]", 1e-6)
    assert render.unit_scale("u [m]", -0.02, 0.02) == ("u [mm]", 1e3)


def _wave_case(scene_path):
    from taichi_fsi.benchmarks import wave_maker as wm
    cfg, _ = load_scene(scene_path("wave_maker"), {"time.end": 12.0})
    kind, S, T, d, *_, gauge, xg, g = wm.setup(cfg)
    kd, H, (t0, t1) = wm.theory(cfg)
    t = np.linspace(0.0, 12.0, 4801)
    # the still-water gauge reads 5 mm low (a particle's half spacing), the wave 0.8 H about it
    eta = -0.005 + np.where(t > t0 - 1.5 * T, 0.4 * H * np.sin(2 * np.pi / T * t), 0.0)
    return wm, cfg, gauge, d, H, (t0, t1), t, eta


def test_wave_gauge_references_are_drawn_about_the_signals_mean(captured, tmp_path, scene_path):
    """The still water reads -5 mm: Biesel's crest and trough lines sit H/2 either side of the gauge's mean
    level in the fitted window (the fit's C), not of 0."""
    wm, cfg, gauge, d, H, window, t, eta = _wave_case(scene_path)
    T = wm.setup(cfg)[2]
    lo, hi = wm.biesel_lines(t, eta, T, window, H)
    assert 0.5 * (lo + hi) == pytest.approx(wm.fit_height(t, eta, T, window)[1][2], abs=1e-12)
    assert 0.5 * (lo + hi) == pytest.approx(-0.005, abs=1e-6) and hi - lo == pytest.approx(H)
    m = (t >= window[0]) & (t <= window[1])
    assert 0.5 * (lo + hi) == pytest.approx(float(np.mean(eta[m])), abs=0.1 * H)  # near the plain mean
    # a window shorter than a period: the samples' mean in it
    short = (window[0], window[0] + 0.5 * T)
    m = (t >= short[0]) & (t <= short[1])
    assert 0.5 * sum(wm.biesel_lines(t, eta, T, short, H)) == pytest.approx(float(np.mean(eta[m])), abs=1e-12)
    wm.figures(tmp_path, cfg, {"t": t, gauge: eta + d}, None, {})
    fig = captured[-1][0]
    ax = fig.axes[0]
    levels = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == ":")
    assert levels == pytest.approx([1000 * lo, 1000 * hi])


def test_legends_sit_off_the_data(captured, tmp_path, scene_path):
    """The time-series figures' legends lie outside every axes."""
    from taichi_fsi.benchmarks import _fsi_common as fc
    wm, cfg, gauge, d, H, window, t, eta = _wave_case(scene_path)
    wm.figures(tmp_path, cfg, {"t": t, gauge: eta + d}, None, {})
    refs = fc.curves("elastic_gate_antoci2007", "x")
    fc.time_series_figure(tmp_path / "fig9.png", t[:200] / 30, {"run": 0.01 * np.sin(t[:200])}, refs, "u [mm]",
                          "gate", t_max=0.4)
    for fig, _ in captured:
        r = fig.canvas.get_renderer()
        legends = fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert legends
        for leg in legends:
            box = leg.get_window_extent(r)
            for ax in fig.axes:
                assert not box.overlaps(ax.get_window_extent(r))


def test_one_font_family_for_every_text(captured, tmp_path, scene_path):
    """Titles, labels, ticks, colour bars and mathtext of a sheet and a time series in one family."""
    from matplotlib import font_manager
    from matplotlib.text import Text
    cfg, parts = _plate(scene_path)
    render.snapshot_sheet(tmp_path / "sheet.png", [(parts, 0.1), (parts, 0.2)], "sigma_xx", cfg.dx, suptitle="sheet")
    wm, cfg_w, gauge, d, H, window, t, eta = _wave_case(scene_path)
    wm.figures(tmp_path, cfg_w, {"t": t, gauge: eta + d}, None, {})
    import matplotlib
    assert matplotlib.rcParams["mathtext.fontset"] == "dejavusans"
    for fig, _ in captured:
        files = {font_manager.findfont(tx.get_fontproperties()) for tx in fig.findobj(Text) if tx.get_text()}
        assert files and all("DejaVuSans" in f for f in files), files


def _drawn_texts(fig):
    """The texts a figure draws: its titles, the axes' titles and labels and the tick labels inside
    each axis's limits (legends apart: their entries are laid out in rows by matplotlib)."""
    out = [t for t in fig.texts]
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        out += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        for axis, (lo, hi) in ((ax.xaxis, sorted(ax.get_xlim())), (ax.yaxis, sorted(ax.get_ylim()))):
            k = 0 if axis is ax.xaxis else 1
            out += [t for t in axis.get_majorticklabels() if lo - 1e-12 <= t.get_position()[k] <= hi + 1e-12]
    return [t for t in out if t.get_visible() and t.get_text().strip()]


def test_no_two_labels_overlap(captured, tmp_path, scene_path):
    """Every text of a snapshot sheet (the run's sheet of the gate, four wide panels, a suptitle), a
    two-field sheet (Fig. 7), field panels (Fig. 8) and a time series: no two boxes overlap."""
    from taichi_fsi.benchmarks import _fsi_common as fc
    cfg, _ = load_scene(scene_path("dam_break_elastic_gate"), {"resolution.dx": 0.006, "resolution.solid_dx": 0.0025})
    lp = render.layout_snapshot(cfg)
    lp["solid"]["sigma"][:, 1, 1] = 1.3e6 * (lp["solid"]["x"][:, 0] - 0.1025) / 0.0025  # +-6.5e5 Pa, as in Fig. 8
    snaps = [(lp, t) for t in (0.04, 0.08, 0.12, 0.14)]
    render.snapshot_sheet(tmp_path / "sheet.png", snaps, "pressure", cfg.dx, ncols=4,
                          suptitle="dam_break_elastic_gate: pressure [Pa]", scale=render.physical_scale(cfg, "pressure"))
    render.snapshot_sheet(tmp_path / "fig7.png", snaps[:3], "pressure", cfg.dx, extent=(-0.01, -0.01, 0.35, 0.16),
                          solid_field="von_mises", suptitle="Elastic gate: pressure and gate von Mises stress")
    render.field_panels(tmp_path / "fig8.png", lp, ["sigma_xx", "sigma_yy"], cfg.dx, extent=(0.07, -0.005, 0.16, 0.09),
                        t=0.14, skip=("fluid",), title="Elastic gate stresses at t = 0.14 s, the water left out (paper Fig. 8)")
    fc.time_series_figure(tmp_path / "fig9.png", np.linspace(0, 0.4, 50), {"run": np.linspace(0, 0.04, 50)},
                          fc.curves("elastic_gate_antoci2007", "x"), "u [mm]", "Elastic gate: free end", t_max=0.4)
    for fig, path in captured:
        texts = _drawn_texts(fig)
        assert len(texts) > 10
        bad = [(a.get_text(), b.get_text()) for a, b in
               ((texts[i], texts[j]) for i in range(len(texts)) for j in range(i + 1, len(texts)))
               if a.get_window_extent().overlaps(b.get_window_extent())]
        assert not bad, (path.name, bad)


def test_a_runs_sheet_reads_its_frames_range(captured, tmp_path, scene_path):
    """The run's snapshots/sheet.png is drawn on the frames' range at the end of the run (the rule over
    every frame), not on its snapshots' own: a snapshot has one colour scale in both."""
    cfg, _ = load_scene(scene_path("oscillating_plate"), {"benchmark": "none", "output.snapshots": [0.02, 0.04],
                                                          "output.frames": False, "output.video": False})
    _, parts = _plate(scene_path)

    class Sim:
        t, steps, timers = 0.0, 0, {"render": 0.0}

        def particles(self):
            p = {"solid": dict(parts["solid"])}
            p["solid"]["u"] = parts["solid"]["u"] * (1.0 + 3.0 * (self.t > 0.05))  # a late swing, after the snapshots
            return p

        def probe_arrays(self):
            return {}
    sim = Sim()
    rr = render.RunRenderer(cfg, tmp_path)
    for i in range(4):
        sim.t, sim.steps = 0.02 * (i + 1), i
        rr.maybe_snapshot(sim)
        rr.render(sim.particles(), sim.t)  # a frame's range update
    rr.close(sim, {"wall_time_s": 1.0})
    sheet = captured[-1][0]
    own = render.shared_limits(render.load_snapshots(tmp_path), render.resolve_field(cfg))
    assert set(_scatter_clims(sheet)) == {rr.crange.limits()} and rr.crange.limits() != own


def test_every_label_lies_inside_its_figure(captured, tmp_path, scene_path):
    """The still tank's figure (an equal-aspect particle panel with its colour bar beside a time series): the
    trimmed height keeps every text inside the figure, the particle panel's y label too."""
    from taichi_fsi.benchmarks import hydrostatic
    cfg, _ = load_scene(scene_path("hydrostatic"))
    lp = render.layout_snapshot(cfg)

    class Sim:
        t = 2.0

        def particles(self):
            return lp
    t = np.linspace(0.0, 2.0, 50)
    hydrostatic.figures(tmp_path, cfg, {"t": t, "p_bottom": 2890.0 + 0.0 * t}, Sim(), {})
    (fig, path), = captured
    box = fig.bbox
    out = [tx.get_text() for tx in _drawn_texts(fig)
           if not (box.x0 - 0.5 <= tx.get_window_extent().x0 and tx.get_window_extent().x1 <= box.x1 + 0.5
                   and box.y0 - 0.5 <= tx.get_window_extent().y0 and tx.get_window_extent().y1 <= box.y1 + 0.5)]
    assert not out, (path.name, out)
