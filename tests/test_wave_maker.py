"""The wave maker benchmark's theory: the dispersion relation, Biesel's transfer functions against their
shallow- and deep-water limits, the height fit, and the scene's window before the reflection."""
import math

import numpy as np
import pytest

from taichi_fsi.benchmarks.wave_maker import biesel_flap, biesel_piston, dispersion_k, fit_height, theory
from taichi_fsi.config import load_scene

from conftest import SCENES


@pytest.mark.parametrize("T, d", [(0.5, 0.3), (1.0, 0.2), (3.0, 0.1)])
def test_the_wavenumber_solves_the_linear_dispersion_relation(T, d):
    k = dispersion_k(T, d, 9.81)
    assert (2 * math.pi / T) ** 2 == pytest.approx(9.81 * k * math.tanh(k * d), rel=1e-12)


def test_biesel_piston_and_flap_reach_their_shallow_and_deep_water_limits():
    # shallow water: the piston's H / S -> kd (the paddle's swept volume spread over a wavelength), the
    # flap's half of it (its stroke falls linearly to the floor); deep water: both 2 (the flap as
    # 2 (1 - 1 / kd): only the water near the surface moves)
    for kd in (1e-3, 1e-2):
        assert biesel_piston(kd) == pytest.approx(kd, rel=1e-4)
        assert biesel_flap(kd) == pytest.approx(0.5 * kd, rel=1e-4)
    assert biesel_piston(20.0) == pytest.approx(2.0, rel=1e-6)
    assert biesel_flap(20.0) == pytest.approx(2.0 * (1.0 - 1.0 / 20.0), rel=1e-6)
    # Dean & Dalrymple's Fig. 6.3 at kd = 1: piston 0.98, flap 0.53
    assert biesel_piston(1.0) == pytest.approx(0.982, abs=1e-3)
    assert biesel_flap(1.0) == pytest.approx(0.528, abs=1e-3)


def test_the_fit_recovers_a_known_wave_height_through_noise():
    t = np.linspace(0.0, 4.0, 2001)
    eta = 0.01 * np.sin(2 * math.pi * t / 0.9 + 0.4) + 0.002 + 5e-4 * np.random.default_rng(0).standard_normal(len(t))
    H, _ = fit_height(t, eta, 0.9, (1.0, 4.0))
    assert H == pytest.approx(0.02, rel=0.01)


def test_the_scene_measures_a_period_and_more_before_the_reflection_returns():
    cfg, _ = load_scene(SCENES / "wave_maker.yaml")
    kd, H, (t0, t1) = theory(cfg)
    assert 0.9 < kd < 1.2 and t1 - t0 > 1.4 * 1.0
    assert H == pytest.approx(0.01 * biesel_piston(kd))


def test_the_validated_wave_makers_share_one_stroke_and_the_periods_named():
    """validate's four wave makers (piston and flap, T = 1.0 and 0.8 s): the piston's stroke S / d = 0.05, the
    flap's at the water line twice that, so that both make the same wave height (within 15 %), and each runs
    the period its name gives."""
    from taichi_fsi.benchmarks.wave_maker import setup
    from taichi_fsi.validate import BENCHMARKS
    runs = [b for b in BENCHMARKS if b.scene == "wave_maker"]
    assert len(runs) == 4
    heights = {}
    for b in runs:
        cfg, _ = load_scene(SCENES / "wave_maker.yaml", overrides=list(b.overrides))
        kind, S, T, d, *_ = setup(cfg)
        assert b.name == f"wave_maker_{kind}_T{T}"
        assert S / d == pytest.approx(0.05 if kind == "piston" else 0.1, rel=1e-3)
        heights.setdefault(T, []).append(theory(cfg)[1])
    for T, (h_piston, h_flap) in heights.items():
        assert h_flap == pytest.approx(h_piston, rel=0.15)
