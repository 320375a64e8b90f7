"""Damping zones (``damping_zones``, taichi_fsi/fluid/damping.py): the fluid's velocity relaxed to rest at
the rate the zone sets, nothing outside it touched, and bad zones refused naming the key."""
import math

import numpy as np
import pytest

from taichi_fsi.config import SceneError, build_scene


def _falling_blocks(zone):
    """Two blocks of water 5 cm square falling freely from rest (no walls: no pressure, the exact answer
    v = -g t), one at x < 0.1 m, the other at x > 1 m, with ``zone`` the scene's damping zones."""
    return {"name": "falling", "domain": {"min": [-0.1, -1.0], "max": [1.2, 0.3]},
            "resolution": {"dx": 0.01}, "time": {"end": 0.2}, "gravity": [0.0, -9.81],
            "fluids": {"a": {"shape": {"box": {"min": [0.0, 0.0], "max": [0.05, 0.05]}}, "dynamic_viscosity": 0.0},
                       "b": {"shape": {"box": {"min": [1.0, 0.0], "max": [1.05, 0.05]}}, "dynamic_viscosity": 0.0}},
            "damping_zones": zone, "output": {"every": 0.1}}


def test_water_past_a_zone_falls_to_its_terminal_speed_and_water_before_it_falls_freely():
    """A zone from x = 0.5 to 0.6 m at rate 20 1/s: the block past its outer edge has dv/dt = -g - rate v, so
    v = -(g / rate)(1 - exp(-rate t)) (0.48 m/s at 0.2 s, against free fall's 1.96); the block before its inner
    edge keeps v = -g t (to 0.5 %: the projection's pressure in a falling blob is not exactly zero). The step applies exp(-rate dt) after each step's gravity: the damped block follows that
    recurrence over the run's own steps (to the blob's 0.5 %) and, a first-order split, the analytic speed to
    rate dt / 2 (3 % here)."""
    from taichi_fsi.simulation import Simulation
    rate, g = 20.0, 9.81
    raw = _falling_blocks({"end_zone": {"start": [0.5, 0.0], "end": [0.6, 0.0], "rate": rate}})
    sim = Simulation(build_scene(raw), raw, render=False)
    assert "damping" in sim.stages
    dts = []
    while sim.t < 0.2 - 1e-9:
        t0 = sim.t
        sim.step()
        dts.append(sim.t - t0)
    t = sim.t
    f = sim.fluid.snapshot()["fluid"]
    free, damped = f["x"][:, 0] < 0.5, f["x"][:, 0] > 0.6
    assert free.sum() == damped.sum() == 25
    assert f["v"][free, 1].mean() == pytest.approx(-g * t, rel=0.01)  # the blob's own pressure: 0.5 % at most
    exact = -(g / rate) * (1 - math.exp(-rate * t))
    stepped = 0.0
    for dt in dts:  # the step's own sequence: gravity, then exp(-rate dt)
        stepped = (stepped - g * dt) * math.exp(-rate * dt)
    assert f["v"][damped, 1].mean() == pytest.approx(stepped, rel=0.01)
    assert f["v"][damped, 1].mean() == pytest.approx(exact, rel=0.03)


def test_the_damping_grows_as_the_square_of_the_depth_into_the_zone():
    """A zone 10 m wide from x = -4 m: the blocks at x = 0.025 and 1.025 m lie 0.4025 and 0.5025 of its width
    in, so their rates are 20 s^2 = 3.24 and 5.05 1/s (the block's 5 cm changes s by 0.005: nearly one rate per
    block); each block's speed follows the step's recurrence at its centre's rate to 1 %, and a rate linear in s
    (8.05 / 10.05 1/s) would miss it by far."""
    from taichi_fsi.simulation import Simulation
    rate, g = 20.0, 9.81
    raw = _falling_blocks({"wide": {"start": [-4.0, 0.0], "end": [6.0, 0.0], "rate": rate}})
    sim = Simulation(build_scene(raw), raw, render=False)
    dts = []
    while sim.t < 0.2 - 1e-9:
        t0 = sim.t
        sim.step()
        dts.append(sim.t - t0)
    f = sim.fluid.snapshot()["fluid"]
    for lo, hi in ((0.0, 0.05), (1.0, 1.05)):
        block = (f["x"][:, 0] > lo - 0.05) & (f["x"][:, 0] < hi + 0.05)
        sigma = rate * ((0.5 * (lo + hi) + 4.0) / 10.0) ** 2
        stepped = 0.0
        for dt in dts:
            stepped = (stepped - g * dt) * math.exp(-sigma * dt)
        assert f["v"][block, 1].mean() == pytest.approx(stepped, rel=0.01)


@pytest.mark.parametrize("zone, message", [
    ({"z": {"start": [0.5, 0.0], "end": [0.5, 0.0], "rate": 20.0}}, "damping_zones.z.end = [0.5, 0.0]: equals start"),
    ({"z": {"start": [0.5, 0.0], "end": [0.6, 0.0], "rate": 0.0}}, "damping_zones.z.rate = 0.0: must be > 0"),
    ({"z": {"start": [0.5, 0.0], "end": [0.6, 0.0]}}, "damping_zones.z.rate: required key is missing"),
])
def test_a_bad_damping_zone_is_a_scene_error_naming_its_key(zone, message):
    with pytest.raises(SceneError, match=message.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        build_scene(_falling_blocks(zone))


def test_a_damping_zone_in_a_scene_without_fluid_is_a_scene_error():
    raw = {"name": "plate", "domain": {"min": [0.0, 0.0], "max": [1.0, 1.0]}, "resolution": {"dx": 0.1},
           "time": {"end": 0.1}, "damping_zones": {"z": {"start": [0.5, 0.0], "end": [0.6, 0.0], "rate": 20.0}}}
    with pytest.raises(SceneError, match="damping_zones.z: the scene has no fluid to damp"):
        build_scene(raw)
