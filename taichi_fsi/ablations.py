"""``taichi-fsi validate --ablations``: the method's choices that the code can still switch, each run against
the defaults on the benchmarks that show what the choice is for (``ablations.md`` / ``ablations.json``).

Each entry of ``ABLATIONS`` names one choice of docs/METHOD.md, the scene keys that undo or vary it
(``overrides``, passed to every run of the entry after the benchmark's own) and the benchmarks of
``bounds.BENCHMARKS`` it is measured on. The defaults' runs are made once for every benchmark an entry
names; the report gives each bounded metric of the default and of the variant side by side, with the bound,
and the command of each run. docs/METHOD.md points at an entry by its name (``ablations.md#<name>``).
"""
import dataclasses
import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Tuple


@dataclass(frozen=True)
class Ablation:
    name: str
    choice: str  # the default's choice the entry undoes or varies
    variant: str  # what the runs set instead
    overrides: Tuple[str, ...]
    benchmarks: Tuple[str, ...]


ABLATIONS = (
    Ablation("density_source_off", "the density-invariance source of the PPE (METHOD.md 7.2)",
             "no source: the velocity-divergence PPE alone", ("fluid_solver.density_invariance=0.0",),
             ("hydrostatic", "dam_break", "standing_wave", "wave_maker_flap_T1.0")),
    Ablation("cfl_0.1", "time.cfl 0.25 (METHOD.md 7.8): results that do not follow the step",
             "time.cfl 0.1", ("time.cfl=0.1",), ("standing_wave", "wave_maker_flap_T1.0", "dam_break")),
    Ablation("shift_none", "the paper's particle shifting (METHOD.md 3, 7.5)", "no shifting",
             ("shifting.scheme=none",), ("hydrostatic", "dam_break", "standing_wave")),
    Ablation("shift_fickian", "the paper's particle shifting (METHOD.md 3, 7.5)", "Lind et al.'s Fickian shifting",
             ("shifting.scheme=fickian",), ("hydrostatic", "dam_break", "standing_wave")),
    Ablation("gradient_difference_only", "the blended pressure gradient (METHOD.md 7.2)",
             "the corrected difference everywhere (no symmetric share)",
             ("fluid_solver.gradient.symmetric_below=0.1", "fluid_solver.gradient.difference_above=0.2"),
             ("hydrostatic", "dam_break", "standing_wave")),
    Ablation("gradient_symmetric_only", "the blended pressure gradient (METHOD.md 7.2)",
             "the symmetric form everywhere",
             ("fluid_solver.gradient.symmetric_below=1.5", "fluid_solver.gradient.difference_above=2.0"),
             ("hydrostatic", "dam_break", "standing_wave")),
    Ablation("gradient_difference_ds", "the blended pressure gradient (METHOD.md 7.2)",
             "the corrected difference with pairwise dynamic stabilisation (the temporary key's candidate)",
             ("fluid_solver.gradient.form=difference_ds",),
             ("hydrostatic", "standing_wave", "dam_break_lobovsky", "elastic_gate", "elastic_baffle")),
    Ablation("free_fall_floor_off", "the free-fall speed floor of the time step (METHOD.md 7.8)",
             "no floor (the force limit takes at least |g|)", ("time.free_fall_floor=false",),
             ("hydrostatic", "dam_break", "dam_break_lobovsky")),
    Ablation("contact_guard_off", "the no-penetration guard at walls (METHOD.md 7.1)", "no guard",
             ("fluid_solver.contact_distance=0.0",), ("hydrostatic", "dam_break_lobovsky")),
    Ablation("solid_gradient_order_1", "the solid's second-order corrected gradient (METHOD.md 7.6)",
             "first order (L0 grad0 W)", ("solid_solver.gradient_order=1",), ("oscillating_plate",)),
)


def _default_runs(chosen):
    """The benchmarks the chosen entries name, each once, in BENCHMARKS order."""
    from .bounds import BENCHMARKS
    names = {n for a in chosen for n in a.benchmarks}
    return [b for b in BENCHMARKS if b.name in names]


def check_registry():
    """Every entry names known benchmarks and unique names (a ValueError naming the first that does not)."""
    from .bounds import BENCHMARKS
    known = {b.name for b in BENCHMARKS}
    seen = set()
    for a in ABLATIONS:
        if a.name in seen:
            raise ValueError(f"ablation {a.name}: named twice")
        seen.add(a.name)
        bad = [n for n in a.benchmarks if n not in known]
        if bad:
            raise ValueError(f"ablation {a.name}: unknown benchmark {bad}")


def run_ablations(out=None, jobs=1, names=None, precision="f64", log=print):
    """Run the defaults and every chosen entry (``names``: a subset) and write ablations.md / ablations.json."""
    from . import bench
    from . import validate
    check_registry()
    out = Path(out or "renders/ablations")
    chosen = validate.select(ABLATIONS, names, "ablation")
    validate.refuse_dirty_docs(out)
    defaults = _default_runs(chosen)
    for b in defaults:
        bench.scene_file(b.scene)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    by_name = {b.name: b for b in defaults}
    tasks = [(None, b) for b in defaults] + [(a, by_name[n]) for a in chosen for n in a.benchmarks]

    def one(task):
        a, b = task
        run = b if a is None else dataclasses.replace(b, name=f"{a.name}__{b.name}")
        r = validate.run_one(run, out, False, precision, () if a is None else a.overrides, figures=False)
        log(f"  {run.name}: {r['status']} in {r['process_s']:.0f} s")
        return r

    with ThreadPoolExecutor(max_workers=max(1, int(jobs))) as ex:
        done = list(ex.map(one, tasks))
    base = {b.name: r for b, r in zip(defaults, done)}
    entries = []
    for a in chosen:
        rows = [(n, base[n], next(r for (aa, b), r in zip(tasks, done) if aa is a and b.name == n))
                for n in a.benchmarks]
        entries.append({"name": a.name, "choice": a.choice, "variant": a.variant, "overrides": list(a.overrides),
                        "runs": [{"benchmark": n, "default": d, "variant": v} for n, d, v in rows]})
    report = {"commit": validate._commit(), "machine": validate.machine(precision), "jobs": int(jobs), "date": time.strftime("%Y-%m-%d"),
              "total_s": time.perf_counter() - t0, "ablations": entries}
    from .output import atomic_write_text
    atomic_write_text(out / "ablations.json", json.dumps(report, indent=1, default=str))
    atomic_write_text(out / "ablations.md", markdown(report))
    return report


def _cell(run, check):
    from .bounds import value_text
    if run["status"] != "ok":
        return f"{run['status']}: {run.get('message', '')[:60]}"
    mark = {"pass": "", "falls short": " (misses)", "no value": " (no value)"}.get(check["status"], "")
    return value_text(check["value"], check["scale"], check["unit"]) + mark


def markdown(report):
    m = report["machine"]
    lines = ["# Ablations", "",
             f"`taichi-fsi validate --ablations`: each choice of the method that the code can still switch, run "
             f"against the defaults on the benchmarks that show what it is for. Commit {report['commit']}, "
             f"{report['date']}; {m['cores']} cores {m['arch']}, {m['precision']}, {report['jobs']} run(s) at a time, "
             f"{report['total_s']:.0f} s in all.", "",
             "| ablation | the default's choice | the variant |", "|---|---|---|"]
    for e in report["ablations"]:
        lines.append(f"| [{e['name']}](#{e['name'].replace('.', '')}) | {e['choice']} | {e['variant']} |")
    for e in report["ablations"]:
        lines += ["", f"## {e['name']}", "", f"{e['choice']}; the variant: {e['variant']} "
                  f"(`{' '.join('--set ' + o for o in e['overrides'])}`).", "",
                  "| benchmark | metric | default | variant | bound |", "|---|---|---|---|---|"]
        for run in e["runs"]:
            d, v = run["default"], run["variant"]
            for cd, cv in zip(d["checks"], v["checks"]):
                if cd["bounded"]:
                    lines.append(f"| {run['benchmark']} | {cd['what']} | {_cell(d, cd)} | {_cell(v, cv)} | "
                                 f"{cd['bound']} |")
            lines.append(f"| {run['benchmark']} | steps | {d.get('steps', 'n/a')} | {v.get('steps', 'n/a')} | |")
        lines += ["", "The variant's runs: " + "; ".join(f"`{r['variant']['command']}`" for r in e["runs"]) + "."]
    return "\n".join(lines) + "\n"
