"""The elastic tank floor (scenes/hydrostatic_plate.yaml, taichi_fsi/benchmarks/hydrostatic_plate.py): a plate
clamped at both ends under still water against clamped-clamped plate theory, the metrics on known columns, the
shipped scene coarse (CI) and as shipped (slow)."""
import math

import numpy as np
import pytest

from taichi_fsi.benchmarks import hydrostatic_plate as hp
from taichi_fsi.config import load_scene
from taichi_fsi.simulation import Simulation
from taichi_fsi.validate import BENCHMARKS, judge

from conftest import SCENES


def _cfg(**over):
    return load_scene(SCENES / "hydrostatic_plate.yaml", overrides=over or None)[0]


def test_the_theory_is_the_clamped_clamped_plate_under_the_water_s_weight_and_its_own():
    """q = 1000 g 0.1 + 2500 g 0.008 = 1177.2 Pa; D = 1.3e8 x 0.008^3 / (12 x 0.91) = 6.095 N m; w = q L^4 / (384 D)
    = 0.8047 mm; Timoshenko's shear adds q L^2 / (8 (5/6) G t) = 8 t^2 / ((1 - nu) kappa L^2) of it, 2.19 %; the water
    weighs 196.2 N/m. Each follows the scene (a deeper column, a stiffer plate)."""
    th = hp.theory(_cfg())
    assert (th["L"], th["t"], th["H"]) == pytest.approx((0.2, 0.008, 0.1))
    assert th["q"] == pytest.approx(1177.2)
    assert th["D"] == pytest.approx(1.3e8 * 0.008 ** 3 / (12 * 0.91))
    assert th["w_bending"] == pytest.approx(0.8047e-3, rel=1e-4)
    assert th["w_shear"] / th["w_bending"] == pytest.approx(8 * (0.008 / 0.2) ** 2 / (0.7 * 5 / 6))
    assert th["water_weight"] == pytest.approx(196.2)
    th2 = hp.theory(_cfg(**{"fluids.water.shape.box.max": [0.2, 0.2], "domain.max": [0.22, 0.3],
                            "solids.plate.material.youngs_modulus": 2.6e8}))
    assert th2["w_bending"] == pytest.approx(0.5 * th["w_bending"] * (1000 * 9.81 * 0.2 + 2500 * 9.81 * 0.008) / 1177.2)


def _probes(t, w, load):
    return {"t": t, "mid_ux": 0 * t, "mid_uy": -w, "quarter_ux": 0 * t, "quarter_uy": -0.7 * w, "load_fx": 0 * t,
            "load_fy": -load}


def test_the_deflection_is_the_last_third_s_mean_and_a_swing_left_there_is_shown_and_bounded():
    """A deflection ringing about 0.85 mm, decaying at 60 /s (the damped plate): over the last third of 0.15 s its mean
    is 0.85 mm within 0.2 %, the swing under 2 %, and the checks pass; the same ringing undamped swings +-50 % and
    misses the swing bound, while its mean over the whole periods in the window is the static value."""
    cfg = _cfg()
    wb = hp.theory(cfg)["w_bending"]
    t = np.linspace(0.0, 0.15, 1501)
    w0 = 1.0567 * wb
    damped = w0 * (1 - np.exp(-60 * t) * np.cos(2 * np.pi * t / 0.045))
    m = hp.metrics(cfg, _probes(t, damped, np.full_like(t, 196.2)), None)
    assert m["deflection"] == pytest.approx(w0, rel=2e-3)
    assert m["deflection_error"] == pytest.approx(0.0567, abs=2e-3) and m["swing"] < 0.02
    assert m["load_error"] == pytest.approx(0.0, abs=1e-12)
    b = next(x for x in BENCHMARKS if x.name == "hydrostatic_plate")
    st = {c["metric"]: c["status"] for c in judge(b, m)}
    assert st["swing"] == "pass" and st["deflection_error"] == "falls short" and st["deflection_error_timoshenko"] == "pass"
    ringing = w0 * (1 - 0.5 * np.cos(2 * np.pi * t / 0.012))
    m2 = hp.metrics(cfg, _probes(t, ringing, np.full_like(t, 196.2)), None)
    assert m2["swing"] == pytest.approx(1.0, rel=0.03)
    assert {c["metric"]: c["status"] for c in judge(b, m2)}["swing"] == "falls short"
    assert m2["deflection_error_periods"] == pytest.approx(0.0567, abs=1e-3)


def _settle(over):
    sim = Simulation.from_scene(SCENES / "hydrostatic_plate.yaml", render=False, overrides=over)
    while sim.t < sim.cfg.time.end - 1e-12:
        sim.advance()  # an UnstableError fails the test
    return hp.metrics(sim.cfg, sim.probes(), sim)


def test_the_plate_coarse_settles_under_its_water_at_the_deflection_of_the_theory_and_its_clamps():
    """The validation's quick run (the plate 4 particles thick, 2 mm, under the scene's 2 mm water; 0.15 s, ~9 s):
    the damped plate settles (swing over the last third under 2 %, measured 0.4 %), the water's load on it is its
    weight within 2 % (measured +0.1 %), and the mid-span deflection lies over Timoshenko's by less than 15 % and
    never under it (measured +11.6 %, +1.9 % at the scene's 8 particles: the mirror clamps act some fraction of a
    spacing outside their faces, and the deflection goes as L^4). With water 4 mm coarse the load swings +-8 % about
    the weight for the whole run and the plate with it (swing 11 %)."""
    b = next(x for x in BENCHMARKS if x.name == "hydrostatic_plate")
    over = {k: float(v) for k, v in (o.split("=", 1) for o in b.quick)}
    m = _settle({**over, "time.end": b.quick_end})
    assert m["swing"] < 0.02, m
    assert abs(m["load_error"]) < 0.02, m
    assert 0.0 < m["deflection_error_timoshenko"] < 0.15, m


@pytest.mark.slow
def test_the_shipped_plate_settles_within_5_percent_of_clamped_clamped_theory():
    """The scene as shipped (2 / 1 mm, the plate 8 particles thick, 0.15 s, ~30 s): the mid-span deflection within
    5 % of q L^4 / (384 D) and of the theory with Timoshenko's shear (measured +4.17 % and +1.93 %: 0.838 mm against
    0.805 and 0.822), settled (swing 0.4 %), the water's load its weight within 2 % (measured +0.9 %)."""
    m = _settle({})
    assert abs(m["deflection_error"]) < 0.05 and abs(m["deflection_error_timoshenko"]) < 0.05, m
    assert m["swing"] < 0.02 and abs(m["load_error"]) < 0.02, m
