"""Peer codes run side by side with ``taichi-fsi bench`` (``--splishsplash PATH``).

SPlisHSPlasH (Bender et al., C++, OpenMP): its ``SPHSimulator`` binary, built by the user, runs its 2D
DFSPH dam break on the geometry of ``scenes/dam_break_dfsph.yaml`` at that scene's spacing. The scene
file is written here from the scene config: SPlisHSPlasH's own settings for its 2D dam break
(``data/Scenes/DamBreakModel_2D.json`` of its 2.15 release: DFSPH with the divergence solver, 0.1 %
density and divergence error, CFL factor 1 up to 5 ms, volume-map walls, standard viscosity 0.01,
micropolar vorticity 0.1), with the particle radius dx / 2, the water block and the tank of the scene
(the tank as a box mesh written beside it). The binary runs with one OpenMP thread per core, as
Taichi does; its own sum of the simulation steps' time (``Time sum: SimStep``) is what is compared: the
steps alone, without its set-up (its 2D volume map is rebuilt every run) and without our compilation.

The row it adds to ``results.csv`` has ``option_set`` ``splishsplash_dfsph``, the fluid particle count it
reports, ``steps`` (its own count) and ``us_per_particle_sim_s`` = step time / (particles x simulated time).
"""
import json
import os
import re
import subprocess
from pathlib import Path

# a unit cube centred on the origin: 8 corners, 12 triangles, faces wound outwards
_BOX_OBJ = """# unit box, written by taichi_fsi.peers
v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 0.5 -0.5
v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 0.5
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 4 7 3
f 4 8 7
f 1 5 8
f 1 8 4
f 2 3 7
f 2 7 6
"""


def splishsplash_scene(cfg, box_obj: str) -> dict:
    """The SPlisHSPlasH scene (a dict for JSON) of a 2D dam-break config: one box fluid block, one box tank."""
    (water,) = cfg.fluids.values()
    (tank,) = cfg.walls.values()
    wb, tb = water.shape.bounds(), tank.shape.bounds()
    dx = float(cfg.dx)
    centre = [0.5 * (tb.min[0] + tb.max[0]), 0.5 * (tb.min[1] + tb.max[1]), 0.0]
    size = [tb.max[0] - tb.min[0], tb.max[1] - tb.min[1], 1.0]
    return {
        "Configuration": {
            "sim2D": True, "particleRadius": 0.5 * dx, "density0": float(water.density),
            "gravitation": [float(cfg.gravity[0]), float(cfg.gravity[1]), 0.0],
            "simulationMethod": 4, "enableDivergenceSolver": True,  # DFSPH
            "cflMethod": 1, "cflFactor": 1, "cflMaxTimeStepSize": 0.005,
            "maxIterations": 100, "maxError": 0.1, "maxIterationsV": 100, "maxErrorV": 0.1,
            "boundaryHandlingMethod": 2,  # volume maps (Bender et al. 2019)
        },
        "Materials": [{"id": "Fluid", "viscosityMethod": 1, "viscosity": 0.01,
                       "vorticityMethod": 1, "vorticity": 0.1, "viscosityOmega": 0.05, "inertiaInverse": 0.5}],
        "RigidBodies": [{"geometryFile": box_obj, "translation": centre, "rotationAxis": [1, 0, 0],
                         "rotationAngle": 0, "scale": size, "isDynamic": False, "isWall": True,
                         "mapInvert": True, "mapThickness": 0.0, "mapResolution": [30, 30, 20]}],
        # a block's particles sit at start + dx (j + 1), j < round((end - start) / dx) - 1: half a spacing out
        # on each side, they are the scene's lattice, dx / 2 inside the box (74 x 74 in the DFSPH case)
        "FluidBlocks": [{"denseMode": 0, "start": [wb.min[0] - 0.5 * dx, wb.min[1] - 0.5 * dx, -1.0],
                         "end": [wb.max[0] + 0.5 * dx, wb.max[1] + 0.5 * dx, 1.0], "translation": [0.0, 0.0, 0.0],
                         "scale": [1, 1, 1]}],
    }


_SIMSTEP = re.compile(r"Time sum: SimStep:\s*([0-9.eE+-]+)\s*ms")
_NFLUID = re.compile(r"Number of fluid particles:\s*(\d+)")
_STEPS = re.compile(r"Average time: SimStep:\s*([0-9.eE+-]+)\s*ms")


def parse_log(text: str) -> dict:
    """SimStep's summed time [s], the fluid particle count and the step count (sum / mean) of a log."""
    m, n, a = _SIMSTEP.findall(text), _NFLUID.findall(text), _STEPS.findall(text)
    if not m or not n:
        raise RuntimeError("no 'Time sum: SimStep' or 'Number of fluid particles' line in SPlisHSPlasH's output")
    total = float(m[-1]) / 1000.0
    steps = int(round(float(m[-1]) / float(a[-1]))) if a and float(a[-1]) > 0 else None
    return {"step_s": total, "fluid": int(n[-1]), "steps": steps}


def check_binary(binary) -> Path:
    """The path, if it is an executable file; else FileNotFoundError naming the flag and the path."""
    binary = Path(binary)
    if not binary.is_file() or not os.access(binary, os.X_OK):
        raise FileNotFoundError(f"--splishsplash {str(binary)!r}: not an executable file (SPlisHSPlasH's SPHSimulator)")
    return binary


def run_splishsplash(binary, cfg, folder: Path, timeout=None) -> dict:
    """Run SPHSimulator headless on the config's dam break in `folder`; the bench row."""
    binary = check_binary(binary)
    folder.mkdir(parents=True, exist_ok=True)
    obj = folder / "box.obj"
    obj.write_text(_BOX_OBJ)
    scene = folder / "scene.json"
    scene.write_text(json.dumps(splishsplash_scene(cfg, str(obj.resolve())), indent=1))
    env = dict(os.environ, OMP_NUM_THREADS=str(os.cpu_count() or 1))
    # absolute paths: SPHSimulator reads a relative scene path from its own folder, not the working one
    cmd = [str(binary), "--no-gui", "--no-initial-pause", "--stopAt", str(cfg.time.end),
           "--output-dir", str((folder / "output").resolve()), str(scene.resolve())]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    (folder / "splishsplash.log").write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"SPlisHSPlasH exited with {proc.returncode} (log: {folder / 'splishsplash.log'})")
    r = parse_log(proc.stdout + proc.stderr)
    sim_t = float(cfg.time.end)
    return {"option_set": "splishsplash_dfsph", "precision": "f32", "dx": float(cfg.dx), "particles": r["fluid"],
            "fluid": r["fluid"], "wall": 0, "solid": 0, "sim_time": sim_t, "steps": r["steps"], "status": "ok",
            "wall_s": r["step_s"], "compile_s": 0.0, "wall_warm_s": r["step_s"], "step_s": r["step_s"],
            "particle_steps_per_s": r["fluid"] * (r["steps"] or 0) / r["step_s"],
            "us_per_particle_sim_s": 1e6 * r["step_s"] / (r["fluid"] * sim_t),
            "step_us_per_particle_sim_s": 1e6 * r["step_s"] / (r["fluid"] * sim_t)}
