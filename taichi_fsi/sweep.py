"""Parameter sweeps on dask.distributed: every combination of the --param lists, one run each.

``taichi-fsi sweep SCENE --param k=v1,v2 [--param ...] [--set k=v]... [--jobs N] [--out DIR]
[--scheduler tcp://HOST:PORT]``

By default a LocalCluster of N worker processes with one thread each is started (each worker
initialises Taichi once, with one CPU thread, on its first task); with ``--scheduler`` the same
tasks go to an existing Dask cluster. Every point gets its own output folder; ``sweep.csv`` has
one row per point (swept values, status, message, wall time, every metric) and
``sweep_<metric>.png`` plots each metric against the first swept parameter (one curve per value
of the others). A failing point is a row with its status and message; the others still run.
"""
import csv
import io
import itertools
import re
from pathlib import Path

import yaml

from .config import SceneError, load_scene


def parse_param(spec: str):
    """'a.b=1,2,3' -> ('a.b', [1, 2, 3]) (each value parsed as YAML)."""
    if "=" not in spec:
        raise SceneError(f"--param {spec!r}: expected key.path=v1,v2,...")
    key, vals = spec.split("=", 1)
    values = []
    for v in _split_top(vals):
        try:
            values.append(yaml.safe_load(v))
        except yaml.YAMLError:
            raise SceneError(f"--param {spec!r}: value {v!r} is not valid YAML") from None
    if not values:
        raise SceneError(f"--param {spec!r}: no values")
    return key.strip(), values


def _split_top(s):
    """Split on commas outside brackets, so [0.1,0.2],[0.3,0.4] gives two lists."""
    out, depth, cur = [], 0, ""
    for ch in s:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    if cur.strip():
        out.append(cur)
    return [v.strip() for v in out]


def grid(params):
    keys = [k for k, _ in params]
    for combo in itertools.product(*[v for _, v in params]):
        yield dict(zip(keys, combo))


def point_name(point: dict) -> str:
    parts = []
    for k, v in point.items():
        leaf = k.split(".")[-1]
        parts.append(f"{leaf}={v}")
    return re.sub(r"[^A-Za-z0-9_.=+-]", "_", "__".join(parts))


def run_point(scene, overrides, point, out_dir, arch="cpu", precision=None, render=False):
    """Run one sweep point (in a worker process). Never raises: failures become the summary."""
    import time
    t0 = time.perf_counter()
    try:
        from .runtime import init
        init(arch, precision, cpu_max_num_threads=1)
        from .config import apply_overrides, build_scene, load_raw
        from .simulation import Simulation
        raw = apply_overrides(apply_overrides(load_raw(scene), overrides), point)
        cfg = build_scene(raw)
        sim = Simulation(cfg, raw, out_dir=out_dir, render=render, quiet=True)
        summary = sim.run()
    except SceneError as e:
        summary = {"status": "error", "message": f"scene error: {e}", "metrics": {}}
    except Exception as e:  # a crashing point is a row, not a crashed sweep
        summary = {"status": "error", "message": f"{type(e).__name__}: {e}", "metrics": {}}
    summary.setdefault("wall_time_s", time.perf_counter() - t0)
    return {"point": point, "out": str(out_dir), "summary": summary}


def run_sweep(scene, params, overrides=(), jobs=2, out=None, scheduler=None, arch="cpu", precision=None,
              render=False):
    """Run the grid; returns the rows written to sweep.csv."""
    cfg, _ = load_scene(scene, list(overrides))  # validate the base scene before starting anything
    points = list(grid(params))
    for p in points:  # and every point, so a typo fails fast instead of N times
        load_scene(scene, list(overrides) + [f"{k}={yaml.safe_dump(v, default_flow_style=True).strip()}"
                                             for k, v in p.items()])
    out = Path(out) if out else Path("renders") / f"sweep_{cfg.name}"
    out.mkdir(parents=True, exist_ok=True)
    from dask.distributed import Client, LocalCluster
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=":0")
        client = Client(cluster)
    try:
        futures = [client.submit(run_point, str(scene), list(overrides), p, str(out / point_name(p)), arch,
                                 precision, render, pure=False) for p in points]
        results = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows = write_table(out, params, results)
    plot_metrics(out, params, rows)
    return rows


def write_table(out, params, results):
    from .output import atomic_write_text
    keys = [k for k, _ in params]
    metric_names = []
    for r in results:
        for m, v in r["summary"].get("metrics", {}).items():
            if isinstance(v, (int, float)) and m not in metric_names:
                metric_names.append(m)
    cols = keys + ["status", "message", "wall_time_s", "steps", "pcg_mean_iters", "folder"] + metric_names
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    rows = []
    for r in results:
        s = r["summary"]
        row = {**{k: r["point"][k] for k in keys}, "status": s.get("status"), "message": s.get("message", ""),
               "wall_time_s": s.get("wall_time_s"), "steps": s.get("steps", ""),
               "pcg_mean_iters": s.get("pcg", {}).get("mean_iters", ""), "folder": Path(r["out"]).name}
        for m in metric_names:
            row[m] = s.get("metrics", {}).get(m, "")
        rows.append(row)
        w.writerow([row[c] for c in cols])
    atomic_write_text(Path(out) / "sweep.csv", buf.getvalue())
    return rows


def plot_metrics(out, params, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [k for k, _ in params]
    xkey = keys[0]
    metric_names = [c for c in (rows[0] if rows else {}) if c not in keys + ["status", "message", "folder", "steps"]]
    paths = []
    def _num(v):
        try:
            return float(v)
        except (TypeError, ValueError):
            return None
    xs = [r[xkey] for r in rows]
    categorical = any(_num(v) is None for v in xs)
    cats = list(dict.fromkeys(str(v) for v in xs))
    xval = (lambda v: float(cats.index(str(v)))) if categorical else _num
    for m in metric_names:
        fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
        groups = {}
        for r in rows:
            if r["status"] != "ok" or r[m] in ("", None):
                continue
            label = ", ".join(f"{k.split('.')[-1]}={r[k]}" for k in keys[1:]) or None
            if _num(r[m]) is None:
                continue
            groups.setdefault(label, []).append((xval(r[xkey]), float(r[m])))
        if not groups:
            plt.close(fig)
            continue
        for label, pts in groups.items():
            pts.sort()
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=label)
        ax.set_xlabel(xkey)
        if categorical:
            ax.set_xticks(range(len(cats)), cats)
        ax.set_ylabel(m)
        ax.grid(alpha=0.3)
        if any(k is not None for k in groups):
            ax.legend(fontsize=8)
        fig.tight_layout()
        p = Path(out) / f"sweep_{m}.png"
        from .render import save_figure
        save_figure(fig, p, dpi=fig.dpi)  # atomic: temporary name, then rename
        paths.append(p)
    return paths
