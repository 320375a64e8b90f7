"""The sinking block (scenes/sinking_block.yaml, taichi_fsi/benchmarks/sinking_block.py) and the wall friction
that holds it (solids.<name>.friction): the metrics on columns whose answer is known, Coulomb's law on a block
sliding on the floor, and the shipped scene, coarse and short, against its bounds."""
from types import SimpleNamespace

import numpy as np
import pytest

from taichi_fsi.benchmarks import sinking_block as sb
from taichi_fsi.config import SceneError, build_scene, load_scene
from taichi_fsi.simulation import Simulation
from taichi_fsi.validate import BENCHMARKS, judge

from conftest import SCENES


def _cfg(**over):
    return load_scene(SCENES / "sinking_block.yaml", overrides=over or None)[0]


def test_the_theory_is_the_net_weight_on_the_tank_s_floor():
    """(1,500 - 1,000) x 9.81 x 0.04^2 = 7.848 N/m; the floor is the tank's inner face under the block, y = 0."""
    y, net, H, W = sb.theory(_cfg())
    assert (y, net, H, W) == pytest.approx((0.0, 7.848, 0.04, 0.04))


def _probes(cfg, t, face, cx=None):
    """The scene's probe columns for a level block whose bottom face is at height `face` (and centre at x `cx`)."""
    pr = {"t": t}
    for name, p in cfg.probes.items():
        if p.kind == "solid_point":
            pr[f"{name}_ux"] = (np.zeros_like(t) if cx is None else cx - 0.15)
            pr[f"{name}_uy"] = face - 0.05
    pr["load_fx"] = np.zeros_like(t)
    pr["load_fy"] = np.full_like(t, -3.0)
    return pr


def test_the_rest_starts_where_the_speed_stays_under_its_threshold_and_the_metrics_read_from_there():
    """Sinking at 0.25 m/s from 50 mm, landing at 0.2 s with a bounce that dies out by 0.3 s, pressed 0.2 of a
    spacing in at the impact: the rest starts at 0.3 s (found, not given), the bottom face 0.01 spacing over the
    floor there, the impact's 0.2 spacing the deepest; a block that creeps 2 mm at 1 % of its peak speed never
    rests; one that slides 1.5 mm sideways after landing slower than that does, and misses the 1 mm bound."""
    cfg = _cfg()
    sdx = cfg.solid_dx
    t = np.linspace(0.0, 1.0, 2001)
    bounce = np.where((t > 0.2) & (t < 0.3), 0.2 * sdx * np.sin(np.pi * (t - 0.2) / 0.1), 0.0)
    face = np.where(t < 0.2, 0.05 - 0.25 * t, 0.0) - bounce + np.where(t >= 0.3, 0.01 * sdx, 0.0)
    clean, squeezed = SimpleNamespace(wall_penetration_checks=0), SimpleNamespace(wall_penetration_checks=3)
    m = sb.metrics(cfg, _probes(cfg, t, face), clean)
    assert m["rest_start"] == pytest.approx(0.3, abs=1e-3)
    assert m["penetration_max"] == pytest.approx(0.2, rel=1e-3)
    assert m["rest_gap"] == pytest.approx(0.01, rel=1e-6) and m["rest_motion"] < 1e-12
    assert m["t_land"] == pytest.approx(0.2, abs=1e-3)
    assert m["sink_speed_max"] == pytest.approx(0.25, rel=1e-3)
    b = next(x for x in BENCHMARKS if x.name == "sinking_block")
    assert all(c["status"] == "pass" for c in judge(b, m) if c["bounded"])
    m3 = sb.metrics(cfg, _probes(cfg, t, face), squeezed)  # a fluid particle through the floor: not a clean landing
    assert {c["metric"]: c["status"] for c in judge(b, m3)}["wall_penetration_checks"] == "falls short"
    creep = sb.metrics(cfg, _probes(cfg, t, np.where(t < 0.2, 0.05 - 0.25 * t, -0.0025 * (t - 0.2))), None)
    assert "rest_start" not in creep and "rest_motion" not in creep
    slide = 0.15 + np.clip(t - 0.3, 0.0, None) * 0.0015 / 0.7  # 2.1 mm/s: under 1 % of 0.25 m/s
    m2 = sb.metrics(cfg, _probes(cfg, t, np.where(t < 0.2, 0.05 - 0.25 * t, 0.0), cx=slide), None)
    assert m2["rest_motion"] == pytest.approx(0.0015, rel=0.01)
    assert {c["metric"]: c["status"] for c in judge(b, m2)}["rest_motion"] == "falls short"


def _slide(friction, speed=0.3, end=0.15):
    """A 4 cm block (1,500 kg/m^3, E 1 MPa) resting on a tank's floor, no water, sliding at `speed`."""
    raw = {"name": "slide", "domain": {"min": [-0.05, -0.05], "max": [0.25, 0.1]}, "resolution": {"dx": 0.002},
           "time": {"end": end}, "gravity": [0.0, -9.81],
           "walls": {"tank": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [0.2, 0.08]}}, "open_top": True}},
           "solids": {"block": {"shape": {"box": {"min": [0.01, 0.0], "max": [0.05, 0.04]}}, "friction": friction,
                                "material": {"density": 1500.0, "youngs_modulus": 1.0e6, "poisson": 0.3},
                                "initial_velocity": {"uniform": {"value": [speed, 0.0]}}}},
           "output": {"every": end / 5, "frames": False, "video": False},
           "stability": {"energy_growth": 1.0e9}}
    return Simulation(build_scene(raw), render=False)


def test_a_block_sliding_on_a_floor_with_friction_slows_at_mu_g_and_then_stays_put():
    """Coulomb's law: the floor's friction on a block sliding under its own weight decelerates it at mu g (0.3 x
    9.81 = 2.94 m/s^2), so from 0.3 m/s it stops at 0.102 s after v^2 / (2 mu g) = 15.3 mm (measured 15.28 mm);
    then it stays put (the friction never drives it back: over 0.12-0.15 s its centre moves under 20 micrometres,
    measured 4, its mean speed the decaying rocking of the sudden stop, under 2 mm/s) with its face on the floor.
    The deceleration is fitted over 0.02-0.08 s (the start's settling on the floor left out)."""
    mu, v0, g = 0.3, 0.3, 9.81
    sim = _slide(mu, v0)
    rows = []
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.step()
        p = sim.particles()["solid"]
        rows.append((sim.t, p["v"][:, 0].mean(), p["x"][:, 0].mean(), p["x"][:, 1].min()))
    t, v, x, ymin = np.array(rows).T
    fit = (t > 0.02) & (t < 0.08)
    decel = -np.polyfit(t[fit], v[fit], 1)[0]
    assert decel == pytest.approx(mu * g, rel=0.03), decel
    assert x[-1] - 0.03 == pytest.approx(v0 ** 2 / (2 * mu * g), abs=1e-3)
    stopped = t > 0.12
    assert np.abs(v[stopped]).max() < 2e-3 and np.ptp(x[stopped]) < 2e-5
    assert abs(ymin[stopped].mean() - 0.001) < 0.05 * 0.002  # its lowest row half a spacing over the face


def test_friction_is_a_live_key_that_a_frictionless_block_feels_from_the_next_step():
    """A block sliding frictionless at 0.3 m/s keeps its speed; solids.block.friction set to 0.3 at 0.03 s (live,
    no rebuild) decelerates it at mu g from there (fitted over 0.05-0.09 s, within 3 %)."""
    mu, g = 0.3, 9.81
    sim = _slide(0.0, 0.3, end=0.09)
    rows = []
    while sim.t < sim.cfg.time.end - 1e-12:
        if sim.t >= 0.03 and sim.cfg.solids["block"].friction == 0.0:
            sim.set("solids.block.friction", mu)
        sim.step()
        rows.append((sim.t, sim.particles()["solid"]["v"][:, 0].mean()))
    t, v = np.array(rows).T
    assert np.abs(v[(t > 0.01) & (t < 0.03)] - 0.3).max() < 1e-3
    fit = t > 0.05
    assert -np.polyfit(t[fit], v[fit], 1)[0] == pytest.approx(mu * g, rel=0.03)


def test_a_negative_friction_is_a_scene_error_naming_the_key():
    with pytest.raises(SceneError, match=r"solids\.block\.friction.*>= 0"):
        build_scene({"name": "x", "domain": {"min": [0, 0], "max": [1, 1]}, "resolution": {"dx": 0.01},
                     "time": {"end": 0.1},
                     "solids": {"block": {"shape": {"box": {"min": [0.1, 0.1], "max": [0.2, 0.2]}}, "friction": -0.1,
                                          "material": {"density": 1000.0, "youngs_modulus": 1.0e6, "poisson": 0.3}}}})


def test_the_shipped_scene_coarse_sinks_lands_and_rests_on_the_floor_within_its_bounds():
    """The validation's quick run (8 / 4 mm, 0.6 s): the block lands (measured at 0.26 s), no particle through the
    floor, and once at rest (found from the run) it moves under 1 mm with its face on the floor's within 0.1 of a
    spacing, at rest over at least the last 0.2 s."""
    b = next(x for x in BENCHMARKS if x.name == "sinking_block")
    over = dict(o.split("=", 1) for o in b.quick)
    sim = Simulation.from_scene(SCENES / "sinking_block.yaml", render=False,
                                overrides={**{k: float(v) for k, v in over.items()}, "time.end": b.quick_end})
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.advance()  # an UnstableError fails the test
    m = sb.metrics(sim.cfg, sim.probes(), sim)
    assert 0.2 < m["t_land"] < 0.35, m
    assert m["rest_window"] > 0.2, m
    checks = {c["metric"]: c for c in judge(b, m)}
    for name in ("penetration_max", "wall_penetration_checks", "rest_motion", "rest_gap"):
        assert checks[name]["status"] == "pass", (name, m)
