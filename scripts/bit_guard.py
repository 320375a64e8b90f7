"""Bit-for-bit guard for refactors: every shipped scene (and the method variants that stay) stepped a
fixed number of times at a coarse resolution; the particle positions, velocities, pressures and the
solid's displacements are written to one .npz per case, or compared with a folder written earlier.

    python scripts/bit_guard.py record renders/guard_ref      # on the code before a change
    python scripts/bit_guard.py compare renders/guard_ref     # after it: exit 1 on any bit that moved

A refactor that is meant to leave results alone passes `compare` with every array equal to the last
bit (np.array_equal). A case may be picked with --case NAME (repeatable).
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# name: (scene, overrides, steps). Coarse, so that all of them compile and run in a few minutes.
CASES = {
    "hydrostatic": ("hydrostatic", {"resolution.dx": 0.025}, 20),
    "dam_break": ("dam_break", {"resolution.dx": 0.0097}, 30),
    "dam_break_fickian": ("dam_break", {"resolution.dx": 0.0097, "shifting.scheme": "fickian"}, 20),
    "dam_break_sps_clip": ("dam_break", {"resolution.dx": 0.0097, "fluid_solver.turbulence.model": "smagorinsky",
                                         "fluid_solver.negative_pressure": "clip", "shifting.scheme": "none"}, 20),
    "dam_break_jacobi": ("dam_break", {"resolution.dx": 0.0097, "fluid_solver.pcg.preconditioner": "jacobi"}, 10),
    "dam_break_dfsph": ("dam_break_dfsph", {"resolution.dx": 0.03}, 20),
    "lobovsky": ("dam_break_lobovsky", {"resolution.dx": 0.015}, 20),
    "elastic_gate": ("dam_break_elastic_gate", {"resolution.dx": 0.003, "resolution.solid_dx": 0.0015}, 15),
    "elastic_baffle": ("elastic_baffle", {"resolution.dx": 0.006, "resolution.solid_dx": 0.003}, 15),
    "beach": ("beach", {"resolution.dx": 0.01}, 15),
    "walkthrough": ("walkthrough", {"resolution.dx": 0.01, "resolution.solid_dx": 0.005}, 15),
    "oscillating_plate": ("oscillating_plate", {"resolution.dx": 0.004,
                                                "solids.plate.clamp.box.min": [-0.012, -0.01]}, 10),
}


def run_case(name):
    from taichi_fsi.simulation import Simulation
    scene, over, steps = CASES[name]
    sim = Simulation.from_scene(ROOT / "scenes" / f"{scene}.yaml", overrides=dict(over), render=False)
    for _ in range(steps):
        sim.step()
    out = {"t": np.float64(sim.t)}
    for phase, d in sim.particles().items():
        for k, v in d.items():
            if k in ("x", "v", "p", "u", "sigma"):
                out[f"{phase}/{k}"] = np.asarray(v)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("folder")
    ap.add_argument("--case", action="append", help="only this case (repeatable)")
    a = ap.parse_args(argv)
    import taichi_fsi
    taichi_fsi.init("cpu", "f64")
    folder = Path(a.folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = a.case or list(CASES)
    bad = 0
    for name in names:
        got = run_case(name)
        path = folder / f"{name}.npz"
        if a.mode == "record":
            np.savez(path, **got)
            print(f"{name}: recorded t = {float(got['t']):.6g} s, {len(got)} arrays")
            continue
        if not path.exists():
            bad += 1
            print(f"{name}: no reference {path} (record it first)")
            continue
        ref = np.load(path)
        moved = [k for k in ref.files if k not in got or not np.array_equal(ref[k], got[k])]
        moved += [k for k in got if k not in ref.files]
        if moved:
            bad += 1
            worst = {k: float(np.max(np.abs(ref[k] - got[k]))) for k in moved
                     if k in got and k in ref.files and ref[k].shape == got[k].shape}
            print(f"{name}: MOVED {moved} (largest differences {worst})")
        else:
            print(f"{name}: identical ({len(got)} arrays, t = {float(got['t']):.6g} s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
