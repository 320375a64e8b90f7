"""``taichi-fsi stress``: long and hard runs, and a table of what held and what did not.

Not part of CI's fast path. Each case runs as its own process (bench.run_scene_process); the
table (``renders/stress/stress.md`` and ``stress.csv``) gives status, the stop message, the
simulated time reached, the wall time, and what a run that went on reported (summary.json
``warnings``: a fluid particle through a wall or one shot off with garbage energy, with the count
of step checks that found one), and the largest particle-energy ratio seen.

The ``still_*`` cases are still tanks a user might build, 10 s each on the defaults (issue 42): the
shipped still tank with a block of wall on its floor, with a slope (a wall polygon), and shallower under a
third of gravity; each is held to still water's bounds (``STILL``: the largest speed over the run under
1 % of sqrt(g H), the bottom pressure within 1 % of rho g depth), the table's ``bounds`` column.

The ``dam_break_jitter<seed>`` cases start the scene's dam break 0.001 dx off its lattice (seeds
1-4): the violent phase after the far-wall impact is chaotic, so one run holding to 1 s says little;
four nearly identical starts show how often it holds (as the perturbed starts of docs/validation.md do).
"""
import csv
import io
from pathlib import Path

from .bench import run_scene_process, scene_file
from .output import atomic_write_text

STILL = {"max_speed_run_over_sqrt_gH": 0.01, "p_bottom_error": 0.01}  # still water's bounds (issue 42)
CASES = [
    ("hydrostatic_20s", "hydrostatic", [], 20.0, STILL),
    ("still_block_10s", "hydrostatic", ["walls.block={shape: {box: {min: [0.05, 0.0], max: [0.12, 0.08]}}}"], 10.0,
     STILL),
    ("still_slope_10s", "hydrostatic", ["walls.slope={shape: {polygon: {points: [[0.3, 0.0], [0.5, 0.0], [0.5, 0.15]]}}}",
                                        "probes.p_bottom.at=[0.15, 0.005]"], 10.0, STILL),
    ("still_shallow_low_g_10s", "hydrostatic", ["fluids.water.shape.box.max=[0.5, 0.12]", "gravity=[0.0, -3.0]"], 10.0,
     STILL),
    ("dam_break_shift_none", "dam_break", ["shifting.scheme=none"], 1.0),
    ("dam_break_shift_paper", "dam_break", ["shifting.scheme=paper"], 1.0),
    ("dam_break_shift_fickian", "dam_break", ["shifting.scheme=fickian"], 1.0),
    ("dam_break_shift_none_clip", "dam_break", ["shifting.scheme=none", "fluid_solver.negative_pressure=clip"], 1.0),
] + [(f"dam_break_jitter{k}", "dam_break", ["fluids.water.jitter=0.001", f"fluids.water.jitter_seed={k}"], 1.0)
     for k in (1, 2, 3, 4)] + [(f"gate_E{e}MPa", "dam_break_elastic_gate", [f"solids.gate.material.youngs_modulus={e}e6"], 0.4)
     for e in (1, 4, 12, 25, 50)] + [
    ("gate_E4MPa_clip", "dam_break_elastic_gate", ["solids.gate.material.youngs_modulus=4e6",
                                                   "fluid_solver.negative_pressure=clip"], 0.4),
]


def run_stress(out=None, only=None, quick=False, log=print):
    out = Path(out or "renders/stress")
    cases = [c for c in CASES if not only or any(o in c[0] for o in only)]
    if not cases:
        raise ValueError(f"no case matches {', '.join(only)} (cases: {', '.join(c[0] for c in CASES)})")
    for scene in {c[1] for c in cases}:
        scene_file(scene)  # every scene found before the first run starts
    rows = []
    for name, scene, overrides, end, *bounds in cases:
        if quick:
            end = min(end, 0.1)
        log(f"stress: {name} ...")
        s, err = run_scene_process(scene, overrides, out / name, end=end, render=False)
        row = {"case": name, "scene": scene, "overrides": " ".join(overrides), "end": end,
               "status": s["status"] if s else "error", "sim_time": s["sim_time"] if s else 0.0,
               "wall_s": s["wall_time_s"] if s else 0.0,
               "message": (s["message"] if s else err) or "",
               "warnings": _warnings(s),
               "energy_ratio": s.get("particle_energy_max_ratio", float("nan")) if s else float("nan"),
               "bounds": _bounds(s, bounds[0] if bounds else {})}
        rows.append(row)
        log(f"  {row['status']} at t = {row['sim_time']:.4g} s ({row['wall_s']:.0f} s wall) {row['message']}")
        write_tables(out, rows)
    return rows


def _bounds(s, bounds):
    """'metric value <= bound met|missed; ...' of the case's bounds ({metric: bound on its size}) on its summary's
    metrics, each judged as validate judges a bound ('' without)."""
    from .bounds import Bound
    out = []
    metrics = (s or {}).get("metrics", {})
    for key, hi in bounds.items():
        v, status = Bound(key, key, hi=hi, absolute=True).judge(metrics)
        shown = "no value" if status == "no value" else f"{v:.3g}"
        out.append(f"{key} {shown} (<= {hi:g}) {'met' if status == 'pass' else 'missed'}")
    return "; ".join(out)


def _warnings(s):
    if not s or not s.get("warnings"):
        return ""
    out = []
    for w in s["warnings"]:  # each check's first finding ends with its tag, "(first found; stability.<check>: warn)"
        n = next((s.get(f"{c}_checks", 0) for c in ("wall_penetration", "particle_energy") if f"stability.{c}:" in w), 0)
        out.append(w + (f" ({n} step checks found one)" if n else ""))
    return "; ".join(out)


def write_tables(out, rows):
    cols = ["case", "scene", "overrides", "end", "status", "sim_time", "wall_s", "message", "warnings", "energy_ratio",
            "bounds"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow(r)
    atomic_write_text(Path(out) / "stress.csv", buf.getvalue())
    md = ["| case | overrides | target end [s] | status | reached [s] | wall [s] | message | warnings | "
          "largest particle energy / start's | bounds |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['case']} | {r['overrides'] or '-'} | {r['end']:g} | {r['status']} | {r['sim_time']:.4g} | "
                  f"{r['wall_s']:.0f} | {r['message'].replace('|', '/')} | {r['warnings'].replace('|', '/') or '-'} | "
                  f"{r.get('energy_ratio', float('nan')):.3g} | {r.get('bounds') or '-'} |")
    atomic_write_text(Path(out) / "stress.md", "\n".join(md) + "\n")
