"""``taichi-fsi validate``: every benchmark scene against its references and the project's bounds.

Each benchmark runs its shipped scene as its own process (``python -m taichi_fsi run``, as ``bench`` does),
``--jobs N`` of them at a time. From each run's ``summary.json`` the report takes the benchmark's metrics,
checks each against the bound the project holds itself to (``BENCHMARKS`` in :mod:`taichi_fsi.bounds`), and
writes into the output folder (default ``renders/validation/``):

- ``validation.md``: one table per benchmark (metric, value, bound, pass / falls short) and a summary
  table with the wall time and the PCG iterations per step; the commit, the machine and the precision;
- ``validation.json``: the same as data, with each run's full metrics;
- ``figures/``: the runs' figure mirrors (the paper's figures), ``<benchmark>__<figure>.png``;
- ``runs/<benchmark>/``: the run folders themselves.

The coupled scenes also run four perturbed starts each (``Benchmark.perturbed``: the water jittered by
0.001 dx, seeds 1-4; their flow is chaotic enough that one run's metric is not the method's): the report
shows the perturbed runs' range of each metric and how many of them meet each bound; ``--no-perturbed``
leaves them out, and ``--quick`` runs none.

``--quick`` is a smoke run: coarse, shortened versions of the same scenes (a few minutes in all). Its
statuses show that the pipeline works and where a coarse run stands, not whether the method meets its
bounds; its last line and its report say so, and the report gives each row's full command (the scene, every
``--set`` and the shortened ``--end-time``) so that each row can be rerun. The full run (the scenes as
shipped) is the reference. ``--out docs`` writes the committed report that the README links, and refuses a
tree whose code or scenes have uncommitted changes (the report names its commit).

The benchmarks and their bounds are in :mod:`taichi_fsi.bounds` (``BENCHMARKS``); ``benchmark_of_scene`` and
``judge`` there give ``taichi-fsi run`` the same bounds for a shipped benchmark scene.
"""
import json
import math
import os
import platform
import shlex
import shutil
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from . import bench
from .bounds import (BENCHMARKS, JITTERED, Benchmark, Bound, benchmark_of_scene, judge,  # noqa: F401
                     value_text)  # validate.BENCHMARKS, validate.judge: the names the CLI and scripts use


OUTPUT_OFF = ("output.frames=false", "output.video=false")  # figure mirrors and snapshots stay
QUICK_WORDS = "a smoke run of shortened, coarse scenes (it checks the pipeline, not the bounds)"


def run_command(scene: str, overrides, end=None, precision="f64"):
    """The `taichi-fsi run` line of one validation run (the scene as shipped, then every override)."""
    cmd = f"taichi-fsi run scenes/{scene}.yaml --precision {precision}"
    if end is not None:
        cmd += f" --end-time {end:g}"
    return cmd + "".join(f" --set {shlex.quote(o)}" for o in overrides)


REPO_ROOT = Path(__file__).resolve().parents[1]  # the checkout (an editable install) the report comes from
REPORT_PATHS = ("taichi_fsi", "scenes", "pyproject.toml")  # what the report's numbers come from


def dirty_files(root=None):
    """The files of the code and the scenes with uncommitted changes (git status of REPORT_PATHS; the report's
    own figures under docs/ change while it runs, so docs/ is not among them); [] outside a git checkout."""
    try:
        out = subprocess.run(["git", "-C", str(root or REPO_ROOT), "status", "--porcelain", "--untracked-files=no",
                              "--", *REPORT_PATHS], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return []
    return [line[3:] for line in out.stdout.splitlines() if line.strip()] if out.returncode == 0 else []


def _commit():
    try:
        out = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (out.stdout.strip() or "unknown") + (" (uncommitted changes)" if dirty_files() else "")


def refuse_dirty_docs(out: Path):
    """--out docs (the committed report, REPO_ROOT/docs) from a tree whose code or scenes have uncommitted
    changes is an error naming them: the report would name a commit its numbers do not come from."""
    if Path(out).resolve() != (REPO_ROOT / "docs").resolve():
        return
    dirty = dirty_files()
    if dirty:
        shown = ", ".join(dirty[:8]) + (f" and {len(dirty) - 8} more" if len(dirty) > 8 else "")
        raise ValueError(f"--out {out}: the committed report must come from a committed tree, and {shown} "
                         f"{'has' if len(dirty) == 1 else 'have'} uncommitted changes; commit them (or write the "
                         "report elsewhere, e.g. the default renders/validation)")


def machine(precision):
    return {"cores": os.cpu_count(), "arch": platform.machine(), "system": platform.system(),
            "python": platform.python_version(), "precision": precision}


def run_one(b: Benchmark, out: Path, quick: bool, precision: str, extra=(), perturbed=None, figures=True):
    """One run of the benchmark's scene and its checks; ``perturbed``: the index of one of its perturbed
    runs (its overrides after all others; its folder ``runs/<name>__p<k>``, no figures copied); ``figures``:
    copy the run's figures to ``out/figures``."""
    pert = () if perturbed is None else b.perturbed[perturbed]
    folder = out / "runs" / (b.name if perturbed is None else f"{b.name}__p{perturbed + 1}")
    if folder.exists():
        shutil.rmtree(folder)
    over = list(b.overrides) + list(OUTPUT_OFF) + (list(b.quick) if quick else []) + list(extra) + list(pert)
    t0 = time.perf_counter()
    s, err = bench.run_scene_process(b.scene, over, folder, end=b.quick_end if quick else None, precision=precision)
    wall = time.perf_counter() - t0
    end = b.quick_end if quick else None
    row = {"name": b.name, "scene": b.scene, "reference": b.reference, "overrides": over, "note": b.note,
           "end_time": end, "command": run_command(b.scene, over, end, precision),
           "process_s": wall, "status": "error", "message": err or "no summary", "checks": []}
    if s is None:
        return row
    m = s.get("metrics", {})
    row.update({"status": s.get("status"), "message": s.get("message", ""), "sim_time": s.get("sim_time"),
                "wall_time_s": s.get("wall_time_s"), "compile_s": s.get("compile_s"),
                "steps": s.get("steps"), "pcg_mean_iters": s.get("pcg", {}).get("mean_iters"),
                "particles": s.get("particles"), "dx": s.get("dx"), "metrics": m})
    row["checks"] = judge(b, m, ran_through=s.get("status") == "ok")
    row["figures"] = []
    if perturbed is not None or not figures:
        return row
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    for rel in s.get("figures", []):
        src = folder / rel
        if src.is_file():
            dst = figs / f"{b.name}__{src.name}"
            shutil.copyfile(src, dst)
            row["figures"].append(str(dst.relative_to(out)))
    return row


def select(items, names, what):
    """The items (each with a ``name``) named in ``names`` (None: all), in their order; a ValueError naming the
    unknown ones."""
    unknown = set(names or ()) - {x.name for x in items}
    if unknown:
        raise ValueError(f"unknown {what} {sorted(unknown)} (known: {', '.join(x.name for x in items)})")
    return [x for x in items if names is None or x.name in names]


def run_validation(out=None, quick=False, jobs=1, names=None, precision="f64", overrides=(), log=print,
                   perturbed=True):
    """Run the benchmarks (``names``: a subset) and write the report; ``overrides`` ("key=value") go to every
    run after the benchmark's own, e.g. to see a candidate default on every benchmark at once; ``perturbed``
    (full runs only): also each benchmark's perturbed runs."""
    out = Path(out or "renders/validation")
    chosen = select(BENCHMARKS, names, "benchmark")
    refuse_dirty_docs(out)
    for b in chosen:
        bench.scene_file(b.scene)  # every scene found before the first run starts
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def one(task):
        b, k = task
        r = run_one(b, out, quick, precision, overrides, perturbed=k)
        label = b.name if k is None else f"{b.name} (perturbed {k + 1}: {' '.join(b.perturbed[k])})"
        log(f"  {label}: {r['status']} in {r['process_s']:.0f} s; "
            + ", ".join(f"{c['metric']} {c['status']}" for c in r["checks"] if k is None or c["bounded"]))
        return r

    with_perturbed = perturbed and not quick
    tasks = [(b, None) for b in chosen] + [(b, k) for b in chosen if with_perturbed for k in range(len(b.perturbed))]
    with ThreadPoolExecutor(max_workers=max(1, int(jobs))) as ex:
        done = list(ex.map(one, tasks))
    rows = done[:len(chosen)]
    for r, b in zip(rows, chosen):
        runs = [x for (bb, k), x in zip(tasks, done) if bb is b and k is not None]
        if runs:
            r["perturbed"] = [{"overrides": list(b.perturbed[i]), "command": x["command"], "status": x["status"],
                               "message": x["message"], "checks": x["checks"], "steps": x.get("steps")}
                              for i, x in enumerate(runs)]
    report = {"quick": bool(quick), "kind": QUICK_WORDS if quick else "full: the scenes as shipped",
              "overrides": list(overrides), "commit": _commit(), "machine": machine(precision), "jobs": int(jobs),
              "date": time.strftime("%Y-%m-%d"), "total_s": time.perf_counter() - t0, "benchmarks": rows}
    from .output import atomic_write_text
    atomic_write_text(out / "validation.json", json.dumps(report, indent=1, default=str))
    atomic_write_text(out / "validation.md", markdown(report))
    if Path(out).resolve() == (REPO_ROOT / "docs").resolve() and names is None and not quick and not overrides:
        update_readme(REPO_ROOT / "README.md", report)
    return report


README_BEGIN, README_END = "<!-- validation table: taichi-fsi validate --out docs writes it -->", "<!-- end of table -->"


def summary_table(report):
    """The README's table: each benchmark's bounded checks, value against bound, from the report."""
    lines = [f"`taichi-fsi validate --jobs {report['jobs']} --out docs` at {report['commit']}, {report['date']} "
             f"({report['machine']['cores']} cores, {report['machine']['precision']}):", "",
             "| benchmark | checks met | each bounded check: value (bound) |", "|---|---|---|"]
    for r in report["benchmarks"]:
        bounded = [c for c in r["checks"] if c["bounded"]]
        npass = sum(c["status"] == "pass" for c in bounded)
        each = "; ".join(f"{c['metric']} {value_text(c['value'], c['scale'], c['unit'])} ({c['bound']})"
                         + ("" if c["status"] == "pass" else " **misses**") for c in bounded)
        lines.append(f"| [{r['name']}](docs/validation.md#{r['name'].replace('.', '').lower()}) | {npass} / {len(bounded)} | "
                     f"{each} |")
    return "\n".join(lines)


def update_readme(path, report):
    """Replace the README's block between README_BEGIN and README_END with summary_table (no block: no change)."""
    path = Path(path)
    if not path.is_file():
        return False
    text = path.read_text()
    i, j = text.find(README_BEGIN), text.find(README_END)
    if i < 0 or j < i:
        return False
    from .output import atomic_write_text
    atomic_write_text(path, text[:i + len(README_BEGIN)] + "\n" + summary_table(report) + "\n" + text[j:])
    return True


def _fmt(v, scale=1.0, unit=""):
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return f"{v * scale:.5g}{unit}"
    return "n/a" if v is None else str(v)


def _perturbed_table(r):
    """The perturbed runs' range of each bounded metric and how many of them meet its bound."""
    pr = r["perturbed"]
    sets = "; ".join(f"`{' '.join(p['overrides'])}`" for p in pr)
    lines = ["", f"The same scene from {len(pr)} perturbed starts ({sets}): "
             + ", ".join(f"{p['status']}" for p in pr) + ".", "",
             "| metric | this run | perturbed runs | bound | perturbed runs within it |", "|---|---|---|---|---|"]
    for i, c in enumerate(r["checks"]):
        if not c["bounded"]:
            continue
        vals = [p["checks"][i]["value"] for p in pr if p["status"] == "ok"]
        vals = [v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]
        span = (f"{_fmt(min(vals), c['scale'], c['unit'])} to {_fmt(max(vals), c['scale'], c['unit'])}"
                if vals else "n/a")
        npass = sum(p["checks"][i]["status"] == "pass" for p in pr)
        lines.append(f"| `{c['metric']}` | {_fmt(c['value'], c['scale'], c['unit'])} | {span} | {c['bound']} | "
                     f"{npass} / {len(pr)} |")
    return lines


def markdown(report):
    m = report["machine"]
    kind = QUICK_WORDS if report["quick"] else "full"
    lines = ["# Validation", "",
             f"`taichi-fsi validate{' --quick' if report['quick'] else ''}`: {kind}. Commit {report['commit']}, "
             f"{report['date']}; {m['cores']} cores {m['arch']}, {m['precision']}, {report['jobs']} run(s) at a time, "
             f"{report['total_s']:.0f} s in all."
             + (f" Every run with `--set {' --set '.join(report['overrides'])}`." if report.get("overrides") else ""), "",
             "| benchmark | status | checks passed | wall time | compile | steps | PCG it/step |",
             "|---|---|---|---|---|---|---|"]
    for r in report["benchmarks"]:
        bounded = [c for c in r["checks"] if c["bounded"]]
        npass = sum(c["status"] == "pass" for c in bounded)
        spread = ""
        if r.get("perturbed"):
            ok = sum(p["checks"][i]["status"] == "pass" for p in r["perturbed"] for i, c in enumerate(r["checks"])
                     if c["bounded"])
            spread = f" (perturbed runs: {ok} / {len(bounded) * len(r['perturbed'])})"
        lines.append(f"| [{r['name']}](#{r['name'].replace('.', '')}) | {r['status']} | {npass} / {len(bounded)}{spread} | "
                     f"{_fmt(r.get('wall_time_s'), unit=' s')} | {_fmt(r.get('compile_s'), unit=' s')} | "
                     f"{r.get('steps', 'n/a')} | {_fmt(r.get('pcg_mean_iters')) if r.get('pcg_mean_iters') else '-'} |")
    if report["quick"]:
        lines += ["", f"A smoke run: every row ran a shortened, coarse version of its scene (the `--end-time` and "
                      "the `--set` of its command below), so its statuses say that the pipeline works, not whether "
                      "the method meets its bounds; `taichi-fsi validate` without `--quick` runs the scenes as shipped."]
    for r in report["benchmarks"]:
        cmd = r.get("command") or run_command(r["scene"], r["overrides"], r.get("end_time"),
                                              report["machine"].get("precision", "f64"))
        lines += ["", f"## {r['name']}", "",
                  f"`scenes/{r['scene']}.yaml`; reference: {r['reference']}. The run: `{cmd}`.", ""]
        if r["status"] != "ok":
            lines += [f"Run status **{r['status']}**: {r.get('message', '')}", ""]
        lines += ["| metric | value | bound | status |", "|---|---|---|---|"]
        for c in r["checks"]:
            st = c["status"] if c["bounded"] else "-"
            lines.append(f"| {c['what']} (`{c['metric']}`) | {_fmt(c['value'], c['scale'], c['unit'])} | {c['bound']} | {st} |")
        if r.get("perturbed"):
            lines += _perturbed_table(r)
        if r.get("note"):
            lines += ["", r["note"]]
        for f in r.get("figures", []):
            lines += ["", f"![{Path(f).stem}]({f})"]
    return "\n".join(lines) + "\n"
