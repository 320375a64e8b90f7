"""The Python API, checkpoint/resume and sweeps, on the coarse plate (fast)."""
import csv

import numpy as np
import pytest

from taichi_fsi.config import SceneError
from taichi_fsi.simulation import Simulation

from conftest import SCENES

PLATE = SCENES / "oscillating_plate.yaml"
COARSE = {"resolution.dx": 0.004, "output.probe_every": 0.0005}


def _mode(x, kL, L):
    k = kL / L
    return ((np.cos(kL) + np.cosh(kL)) * (np.cosh(k * x) - np.cos(k * x))
            + (np.sin(kL) - np.sinh(kL)) * (np.sinh(k * x) - np.sin(k * x)))


def test_api_runs_the_plate_in_a_few_lines_and_the_tip_moves_as_the_mode_shape_says():
    sim = Simulation.from_scene(PLATE, overrides={**COARSE, "time.end": 0.02})
    sim.run()
    pr = sim.probes()
    assert set(pr) == {"t", "tip_ux", "tip_uy"} and len(pr["t"]) > 10
    parts = sim.particles()
    assert parts["solid"]["x"].shape == (sim.solid.n, 2)
    # early on, u_y(x) ~ v0(x) t with v0 proportional to the clamped-free mode shape f(x)
    X, uy = parts["solid"]["X0"], parts["solid"]["u"][:, 1]
    free = X[:, 0] > 0
    f = _mode(X[free, 0], 1.875, 0.2)
    assert np.corrcoef(f, uy[free])[0, 1] > 0.99
    c0 = np.sqrt(3.25e6 / 1000)
    tip_v0 = 0.01 * c0  # V0 c0
    assert pr["tip_uy"][-1] == pytest.approx(tip_v0 * pr["t"][-1], rel=0.1)  # still in the linear start
    assert pr["tip_uy"][-1] > 0


def test_from_scene_takes_the_same_overrides_and_errors_as_set():
    with pytest.raises(SceneError, match="did you mean 'material'"):
        Simulation.from_scene(PLATE, overrides={"solids.plate.materail.density": 3})
    with pytest.raises(SceneError, match="resolution.dx"):
        Simulation.from_scene(PLATE, overrides=["resolution.dx=-1"])


def test_checkpoint_and_resume_give_the_result_of_an_unbroken_run(tmp_path):
    ov = {**COARSE, "time.end": 0.04}
    full = Simulation.from_scene(PLATE, overrides=ov, out_dir=tmp_path / "full", render=False)
    full.run()
    part = Simulation.from_scene(PLATE, overrides=ov, out_dir=tmp_path / "broken", render=False)
    part.run(until=0.02, checkpoint_every=0.01)
    assert (tmp_path / "broken" / "checkpoint.npz").exists()
    resumed = Simulation.resume(tmp_path / "broken", render=False)
    assert resumed.t == pytest.approx(0.02, abs=1e-9)
    resumed.run()
    a, b = full.probes(), resumed.probes()
    assert len(a["t"]) == len(b["t"])
    np.testing.assert_allclose(b["t"], a["t"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["tip_uy"], a["tip_uy"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(resumed.particles()["solid"]["x"], full.particles()["solid"]["x"], atol=1e-12)
    # the runaway-energy check's budget is the unbroken run's, not re-set from the state at the resume
    assert resumed._energy_budget == full._energy_budget


def test_sweep_runs_each_point_and_a_failing_point_is_a_row(tmp_path):
    from taichi_fsi.sweep import run_sweep
    out = tmp_path / "sweep"
    rows = run_sweep(str(PLATE), [("solid_solver.substeps", [20, 1])],
                     overrides=["resolution.dx=0.004", "time.end=0.02", "time.dt=0.0005"], jobs=2, out=out)
    assert [r["solid_solver.substeps"] for r in rows] == [20, 1]
    assert rows[0]["status"] == "ok"
    assert rows[1]["status"] == "unstable" and rows[1]["message"]
    with open(out / "sweep.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 2 and {"status", "message", "wall_time_s"} <= set(table[0])
    assert (out / rows[0]["folder"] / "summary.json").exists()
    assert list(out.glob("sweep_*.png"))


def test_bench_and_stress_find_the_repository_scenes_and_refuse_to_run_without_them(tmp_path, monkeypatch):
    """`pip install .` copies the package without scenes/: the commands then read ./scenes (the README runs them
    from the repository root). Without either, they stop with the places they looked in, before any run."""
    from taichi_fsi import bench
    from taichi_fsi.cli import main

    assert bench.scene_file("hydrostatic").resolve() == (SCENES / "hydrostatic.yaml").resolve()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(bench, "PACKAGE_SCENES", tmp_path / "site-packages" / "scenes")
    with pytest.raises(FileNotFoundError, match="hydrostatic.yaml"):
        bench.scene_file("hydrostatic")
    assert main(["bench", "--scene", "hydrostatic", "--out", str(tmp_path / "b")]) == 2
    assert main(["stress", "--case", "hydrostatic", "--out", str(tmp_path / "s")]) == 2
    assert not (tmp_path / "b").exists() and not (tmp_path / "s").exists()
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / "hydrostatic.yaml").write_text((SCENES / "hydrostatic.yaml").read_text())
    assert bench.scene_file("hydrostatic") == tmp_path / "scenes" / "hydrostatic.yaml"


def test_a_physics_module_imported_before_init_sums_in_the_precision_init_chose(tmp_path):
    """A script that imports the solvers before taichi_fsi.init (as `from taichi_fsi.simulation import
    Simulation` does) gets the run's f64 in the kernels' accumulators: a PPE row's divergence keeps 1e-12
    next to 1 (f32 keeps nothing under 6e-8)."""
    import subprocess
    import sys
    script = tmp_path / "order.py"
    script.write_text(
        "import taichi as ti\n"
        "from taichi_fsi.fluid.ppe import Div\n"
        "from taichi_fsi.fluid.surface import Geo\n"
        "import taichi_fsi\n"
        "taichi_fsi.init('cpu', 'f64')\n"
        "@ti.kernel\n"
        "def k() -> ti.types.vector(2, ti.f64):\n"
        "    d = Div(div=0.0, diag=0.0, bdir=0.0, n_surf=0, near=0.0, cnt=0, ws=0.0, wps=0.0)\n"
        "    d.div = 1.0 + 1e-12\n"
        "    g = Geo(div_r=0.0, M=ti.Matrix.zero(float, 2, 2), G=ti.Matrix.zero(float, 2, 2),\n"
        "            lap_u=ti.Vector.zero(float, 2), sigma=0.0, gs=ti.Vector.zero(float, 2), cnt=0)\n"
        "    g.sigma = 1.0 + 1e-12\n"
        "    return ti.Vector([d.div - 1.0, g.sigma - 1.0])\n"
        "print(*k().to_numpy())\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    kept = [float(x) for x in out.stdout.split()[-2:]]
    assert kept == pytest.approx([1e-12, 1e-12], rel=1e-3, abs=0.0), kept
