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
