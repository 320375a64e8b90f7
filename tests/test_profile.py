"""`taichi-fsi run --kernel-profile` (and `bench --profile`): the per-kernel table of a run."""
import json
import subprocess
import sys

from taichi_fsi import bench
from taichi_fsi.profile import markdown, pretty


def test_the_kernel_table_is_per_step_and_names_each_kernels_loop():
    assert pretty("_iterate_c104_0_kernel_1_range_for") == "_iterate, loop 1 (range_for)"
    assert pretty("plain") == "plain"
    rows = [{"kernel": "a", "calls": 40, "total_ms": 30.0, "mean_ms": 0.75},
            {"kernel": "b", "calls": 10, "total_ms": 10.0, "mean_ms": 1.0}]
    md = markdown(rows, 10, "t")
    assert "4.000 ms per step" in md
    assert "| `a` | 4 | 3 | 75.0 % |" in md and "| `b` | 1 | 1 | 25.0 % |" in md


def test_a_profiled_run_writes_the_table_of_its_own_kernels(tmp_path):
    """A short solid-only run in its own process (the profiler is set at ti.init): kernel_profile.md and
    summary.json's kernel_profile list the solid's step kernel, launched at least once per outer step."""
    out = tmp_path / "plate"
    cmd = [sys.executable, "-m", "taichi_fsi", "run", str(bench.scene_file("oscillating_plate")), "--quiet",
           "--no-render", "--out", str(out), "--end-time", "0.02", "--kernel-profile",
           "--set", "resolution.dx=0.004", "--set", "solids.plate.clamp.box.min=[-0.012,-0.01]"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=600)
    s = json.loads((out / "summary.json").read_text())
    rows = s["kernel_profile"]
    steps = [r for r in rows if r["kernel"].startswith("_steps")]
    assert steps and all(r["calls"] >= s["steps"] for r in steps), (s["steps"], steps)
    assert all(r["total_ms"] >= 0 for r in rows)
    assert f"{s['steps']} steps" in (out / "kernel_profile.md").read_text()
