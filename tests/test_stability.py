"""A run never returns garbage silently: driven past its limits on purpose, it stops with status
"unstable", a message naming what / where / when, the last good state, and a non-zero exit."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from taichi_fsi.simulation import Simulation

from conftest import SCENES

PLATE = SCENES / "oscillating_plate.yaml"
COARSE = {"resolution.dx": 0.004, "time.end": 0.02}


def test_a_solid_1000_times_stiffer_with_a_fixed_substep_count_stops_with_a_time_step_violation(tmp_path):
    sim = Simulation.from_scene(PLATE, overrides={**COARSE, "solids.plate.material.bulk_modulus": 3.25e9,
                                                  "solid_solver.substeps": 40}, out_dir=tmp_path, render=False)
    s = sim.run()
    assert s["status"] == "unstable"
    assert "solid time-step violation" in s["message"] and "step 0" in s["message"]
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "unstable"
    assert (tmp_path / "last_good_state.npz").exists()


def test_a_nan_planted_in_a_velocity_is_caught_with_particle_and_position(tmp_path):
    sim = Simulation.from_scene(PLATE, overrides=COARSE, out_dir=tmp_path, render=False)
    sim.run(until=0.005)
    steps = sim.steps
    sim.solid.v[7] = [math.nan, 0.0]
    s = sim.run()
    assert s["status"] == "unstable"
    # caught at the first check after the plant (it has spread to the neighbours by then, and the
    # message names one of the particles it reached, with its position, and the step and time)
    assert "solid particle" in s["message"] and "at (" in s["message"] and "non-finite" in s["message"]
    assert f"at step {steps + 1}," in s["message"] and "t = " in s["message"]
    st = np.load(tmp_path / "last_good_state.npz")
    assert np.all(np.isfinite(st["solid/v"])) and float(st["t"]) <= 0.005 + 1e-12


def test_cli_exits_nonzero_on_an_unstable_run(tmp_path):
    r = subprocess.run([sys.executable, "-m", "taichi_fsi", "run", str(PLATE), "--quiet", "--no-render",
                        "--out", str(tmp_path), "--set", "resolution.dx=0.004", "--set", "time.end=0.01",
                        "--set", "solid_solver.substeps=1", "--set", "time.dt=0.001"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 3
    assert "unstable" in r.stderr and "time-step violation" in r.stderr


DAM = SCENES / "dam_break.yaml"
DAM_COARSE = {"resolution.dx": 0.0097}  # 15 x 30 fluid particles


def test_a_fluid_step_fixed_too_large_for_the_speed_stops_with_a_cfl_violation(tmp_path):
    """With time.dt fixed the stepper checks the fluid Courant number dt U_max / h after each step
    (U_max: the fluid's largest speed of that step). With a fixed step of 20 ms (h = 11.6 mm) the released
    column's front passes h / dt = 0.58 m/s within its first two steps and the run stops there; a fixed step
    of 1 ms (Courant number ~0.1) runs."""
    sim = Simulation.from_scene(DAM, overrides={**DAM_COARSE, "time.dt": 0.001, "time.end": 0.005}, render=False)
    assert sim.run()["status"] == "ok"
    sim = Simulation.from_scene(DAM, overrides={**DAM_COARSE, "time.dt": 0.02, "time.end": 0.1},
                                out_dir=tmp_path, render=False)
    s = sim.run()
    assert s["status"] == "unstable"
    assert s["message"].startswith("CFL violation: dt = 0.02 s"), s["message"]
    assert "(time.dt fixed) at step 0" in s["message"] or "(time.dt fixed) at step 1," in s["message"], s["message"]
    assert s["steps"] <= 2
    assert (tmp_path / "last_good_state.npz").exists()


TANK = SCENES / "hydrostatic.yaml"
TANK_COARSE = {"resolution.dx": 0.02, "time.end": 0.2, "shifting.scheme": "none"}


def _plant_in_floor(sim, depth):
    """Move one fluid particle of the bottom row `depth` (in dx) below the floor's face (its first
    wall row is at -dx/2, the second at -1.5 dx)."""
    f = sim.fluid
    x = f.ps.x.to_numpy()
    kind = f.ps.kind.to_numpy()
    oid = f.ps.oid.to_numpy()
    fluid = np.flatnonzero(kind[:f.n] == 0)
    k = fluid[np.argmin(x[fluid, 1] + 1e-3 * np.abs(x[fluid, 0] - 0.25))]  # bottom row, mid tank
    x[k, 1] = -depth * f.ps.dx
    f.ps.x.from_numpy(x)
    f.ps.xs.from_numpy(x)
    return int(oid[k])


@pytest.mark.parametrize("mode", ["warn", "stop", "off"])
def test_a_fluid_particle_through_a_wall_row_is_reported_with_particle_and_position(tmp_path, mode):
    """Nothing else sees it (it never leaves the domain): a still tank has no such particle, nor
    one moved 0.15 dx past the floor's face (into the first row's cells, where the run-up along a
    wall brushes); one on top of a first-row particle is found, and one planted 1.2 dx deep, behind
    the first row, is named (warn: in summary.json,
    the run goes on; stop: unstable; off: not checked, the run goes on with nothing reported)."""
    sim = Simulation.from_scene(TANK, overrides={**TANK_COARSE, "stability.wall_penetration": mode},
                                out_dir=tmp_path, render=False)
    sim.run(until=0.05)
    assert sim.wall_penetration_checks == 0 and sim.warnings == []  # resting water: 1 dx from the floor row
    _plant_in_floor(sim, 0.15)
    assert sim.fluid.wall_penetration() is None
    k = _plant_in_floor(sim, 0.45)  # 0.05 dx from the first row's particle: on top of it
    assert sim.fluid.wall_penetration()[0] == k
    planted = _plant_in_floor(sim, 1.2)
    assert sim.fluid.wall_penetration()[0] == planted
    s = sim.run()
    if mode == "stop":
        assert s["status"] == "unstable"
        assert f"fluid particle {planted} at (" in s["message"] and "through a wall" in s["message"]
        assert "at step" in s["message"] and "t = " in s["message"]
    elif mode == "off":
        assert s["status"] == "ok", s["message"]
        assert s["wall_penetration_checks"] == 0 and s["warnings"] == []
    else:
        assert s["status"] == "ok", s["message"]
        saved = json.loads((tmp_path / "summary.json").read_text())
        assert saved["wall_penetration_checks"] >= 1
        assert len(saved["warnings"]) == 1 and f"fluid particle {planted} at (" in saved["warnings"][0]


def _kick_surface_particle(sim, vy):
    """Give the top-row fluid particle nearest mid-tank an upward velocity vy (a free-surface particle:
    P = 0, so the projection leaves the kick alone)."""
    f = sim.fluid
    x, v = f.ps.x.to_numpy(), f.ps.v.to_numpy()
    fluid = np.flatnonzero(f.ps.kind.to_numpy()[:f.n] == 0)
    k = fluid[np.argmax(x[fluid, 1] - 1e-3 * np.abs(x[fluid, 0] - 0.25))]
    v[k] = [0.0, vy]
    f.ps.v.from_numpy(v)
    return int(f.ps.oid.to_numpy()[k])


@pytest.mark.parametrize("mode", ["warn", "stop"])
def test_a_fluid_particle_shot_off_with_garbage_energy_is_reported_with_particle_and_speed(tmp_path, mode):
    """The whole-run energy check cannot see one particle. The still tank's largest specific energy at
    the start is g (H - dx) = 2.75 J/kg; a surface particle kicked up at 5 m/s (about 5 x that) is left
    alone, one at 20 m/s (about 73 x, over the default bound of 25) is named with its position and
    speed (warn: in the summary, the run goes on; stop: unstable)."""
    from taichi_fsi.simulation import UnstableError
    sim = Simulation.from_scene(TANK, overrides={**TANK_COARSE, "stability.particle_energy": mode},
                                out_dir=tmp_path, render=False)
    sim.run(until=0.02)
    assert sim.particle_energy_checks == 0 and sim.warnings == []
    assert 0.9 < sim.particle_energy_max_ratio < 1.1  # still water: the start's own largest
    _kick_surface_particle(sim, 5.0)
    sim.step()
    assert sim.particle_energy_checks == 0 and 3.0 < sim.particle_energy_max_ratio < 10.0
    k = _kick_surface_particle(sim, 20.0)
    if mode == "stop":
        with pytest.raises(UnstableError, match=rf"fluid particle {k} at \(.*speed 2\d\.?\d* m/s.*at step"):
            sim.step()
    else:
        sim.step()
        assert sim.particle_energy_checks == 1 and sim.particle_energy_max_ratio > 50
        assert len(sim.warnings) == 1 and f"fluid particle {k} at (" in sim.warnings[0]
