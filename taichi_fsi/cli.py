"""Command line: taichi-fsi run | check | render | sweep | bench | validate | playground | stress.

Scene errors exit with status 2 before anything is simulated: one line on stderr for each error the
loader finds in the file (the key, the value and the rule), a YAML syntax error with its file, line and
column. An unstable run exits 3, an error 4. ``taichi-fsi`` alone prints the help on stderr and exits 2
(a usage error, as argparse's own); ``--help`` and ``--version`` exit 0.
"""
import argparse
import sys
import time
from pathlib import Path

from . import __version__
from .config import SceneError, error_lines, load_scene


def _add_scene_args(p, optional=False):
    p.add_argument("scene", nargs="?" if optional else None, help="scene YAML file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, value parsed as YAML (repeatable)")


def _add_ti_args(p):
    p.add_argument("--arch", choices=("cpu", "gpu"), default="cpu",
                   help="where Taichi runs the kernels: cpu (default) or gpu (CUDA / Vulkan / Metal, as Taichi finds)")
    p.add_argument("--precision", choices=("f32", "f64"), default=None,
                   help="floating point precision (default f64 on cpu, f32 on gpu)")


def _clock():
    return time.perf_counter()


class Progress:
    """tqdm bar over simulated time: dt, step, PCG iterations (last / mean since the last refresh), solid
    sub-steps per step, the share of wall time spent rendering, and the ETA from the simulated-time rate.
    The first steps compile the kernels (a minute or more of wall time for a few microseconds simulated),
    so the ETA is measured from the end of the ETA_AFTER-th step of this run and shown from ETA_SHOW steps
    after it ("eta --" till then). On stderr, at most 5 refreshes a second; --quiet silences it."""

    ETA_AFTER = 3  # steps of this run left out of the rate (the first compiles, the next few may too)
    ETA_SHOW = 5  # steps after those before the rate means something

    def __init__(self, sim, quiet):
        self.bar = None
        if quiet:
            return
        from tqdm import tqdm
        self.end = sim.cfg.time.end
        self.bar = tqdm(total=self.end, initial=sim.t, unit="s(sim)",
                        bar_format="{l_bar}{bar}| {n:.4f}/{total:.4f} s [{elapsed}] {postfix}",
                        file=sys.stderr, dynamic_ncols=True)
        self._last = sim.t
        self._shown = 0.0
        self._t0 = _clock()
        self._steps = sim.steps
        self._steps0 = sim.steps
        self._subs = sim.substeps_total
        self._npcg = len(sim.pcg_iters)
        self._ref = None  # (wall clock, simulated time, step) where the rate is measured from

    def eta(self, sim, now):
        """Seconds of wall time left at the rate since the reference step, or None while too few steps ran."""
        if self._ref is None:
            if sim.steps - self._steps0 >= self.ETA_AFTER:
                self._ref = (now, sim.t, sim.steps)
            return None
        w0, t0, n0 = self._ref
        if sim.steps - n0 < self.ETA_SHOW or sim.t <= t0 or now <= w0:
            return None
        return max(self.end - sim.t, 0.0) * (now - w0) / (sim.t - t0)

    def update(self, sim):
        if self.bar is None:
            return
        now = _clock()
        eta = self.eta(sim, now)
        if now - self._shown < 0.2 and sim.t < self.end - 1e-12:
            return
        self._shown = now
        post = {"dt": f"{sim.last_dt:.2e}" if sim.last_dt else "-", "step": sim.steps}
        recent = sim.pcg_iters[self._npcg:]
        if recent:
            post["pcg"] = f"{recent[-1]}/{sum(recent) / len(recent):.0f}"  # last / mean since last refresh
        self._npcg = len(sim.pcg_iters)
        if sim.solid is not None and sim.steps > self._steps:
            post["sub/step"] = round((sim.substeps_total - self._subs) / (sim.steps - self._steps))
        self._steps, self._subs = sim.steps, sim.substeps_total
        wall = now - self._t0
        if wall > 0 and sim.timers.get("render"):
            post["render"] = f"{100 * sim.timers['render'] / wall:.0f}%"
        post["eta"] = "--" if eta is None else self.bar.format_interval(eta)
        self.bar.set_postfix(post, refresh=False)
        self.bar.update(sim.t - self._last)  # redraws, with this postfix
        self._last = sim.t

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _scene_error(e):
    """A SceneError on stderr: each error on its own line (a YAML error's source line and caret after it)."""
    for err in error_lines(e):
        first, *rest = err.splitlines() or [""]
        print(f"taichi-fsi: scene error: {first}", file=sys.stderr)
        for line in rest:
            print(line, file=sys.stderr)


def _load(args):
    try:
        return load_scene(args.scene, args.overrides)
    except SceneError as e:
        _scene_error(e)
        sys.exit(2)


def cmd_run(args):
    if args.resume:
        return _resume(args)
    if not args.scene:
        print("taichi-fsi: run needs a SCENE (or --resume RUN_DIR)", file=sys.stderr)
        return 2
    cfg, raw = _load(args)
    if args.end_time is not None:
        from .config import apply_overrides, build_scene
        try:
            raw = apply_overrides(raw, {"time.end": args.end_time})
            cfg = build_scene(raw)
        except SceneError as e:
            _scene_error(e)
            sys.exit(2)
    from .runtime import init
    init(args.arch, args.precision, **({"kernel_profiler": True} if args.kernel_profile else {}))
    from .simulation import Simulation
    out = Path(args.out) if args.out else Path("renders") / cfg.name
    from .output import clear_run
    cleared = clear_run(out)  # a folder holds one run: the last run's frames, snapshots, ... go
    if cleared and not args.quiet:
        print(f"taichi-fsi: {out}: removed {len(cleared)} files and folders of an earlier run", file=sys.stderr)
    sim = Simulation(cfg, raw, out_dir=out, render=not args.no_render, quiet=args.quiet)
    bar = Progress(sim, args.quiet)
    summary = sim.run(progress=bar, checkpoint_every=args.checkpoint_every)
    if args.kernel_profile:
        _write_kernel_profile(out, cfg, summary)
    return _report(args, cfg, out, summary)


def _write_kernel_profile(out, cfg, summary):
    """kernel_profile.md and summary.json's kernel_profile (taichi-fsi run --kernel-profile)."""
    from . import output as io
    from .profile import kernel_table, markdown
    rows = kernel_table()
    summary["kernel_profile"] = rows
    io.atomic_write_text(out / "kernel_profile.md", markdown(rows, summary["steps"], f"{cfg.name}: time per kernel"))
    io.write_json(out / "summary.json", summary)


def _resume(args):
    from .runtime import init
    init(args.arch, args.precision)
    from .simulation import Simulation
    try:
        sim = Simulation.resume(args.resume, render=not args.no_render, quiet=args.quiet)
    except (FileNotFoundError, SceneError) as e:
        print(f"taichi-fsi: cannot resume: {e}", file=sys.stderr)
        return 2
    bar = Progress(sim, args.quiet)
    summary = sim.run(progress=bar, checkpoint_every=args.checkpoint_every)
    return _report(args, sim.cfg, Path(args.resume), summary)


def _bounds(cfg, summary):
    """The validation's checks of a shipped benchmark scene's metrics (bounds.BENCHMARKS), or None."""
    from .bounds import benchmark_of_scene, judge
    b = benchmark_of_scene(cfg.name)
    if b is None or summary["status"] != "ok" or not isinstance(summary.get("metrics"), dict):
        return None, []
    return b, judge(b, summary["metrics"])


def _metric_lines(summary, checks):
    """One line a metric: in its unit, rounded; a bounded one with its bound and whether it is met."""
    from .bounds import value_text
    by = {c["metric"]: c for c in checks}
    lines = []
    for k, v in summary["metrics"].items():
        c = by.get(k)
        if c is None:
            if isinstance(v, dict):  # e.g. the published curves' RMS, one value each
                text = "{" + ", ".join(f"{n}: {value_text(x, digits=4)}" for n, x in v.items()) + "}"
            else:
                text = value_text(v, digits=4) if isinstance(v, (int, float)) else str(v)[:120]
        else:
            text = value_text(v, c["scale"], c["unit"])
            if c["bounded"]:
                text += f" (bound {c['bound']}: {'met' if c['status'] == 'pass' else 'missed'})"
        lines.append(f"  {k}: {text}")
    return lines


def result_line(cfg, out, summary, checks):
    """The run's last line: its status, and for a benchmark scene how many of its bounds it misses and which.
    A run that finished while missing bounds reads 'ok (run finished) - N of M bounds missed: ...'."""
    from .bounds import value_text
    where = (f"{cfg.name} t = {summary['sim_time']:.4g} s in {summary['steps']} steps, "
             f"{summary['wall_time_s']:.1f} s wall -> {out}")
    bounded = [c for c in checks if c["bounded"]]
    missed = [c for c in bounded if c["status"] != "pass"]
    if not bounded:
        return f"{summary['status']}: {where}"
    if not missed:
        return f"ok: {where} - {len(bounded)} of {len(bounded)} bounds met"
    what = ", ".join(f"{c['metric']} {value_text(c['value'], c['scale'], c['unit'])} (bound {c['bound']})"
                     for c in missed)
    return f"ok (run finished): {where} - {len(missed)} of {len(bounded)} bounds missed: {what}"


def _report(args, cfg, out, summary):
    b, checks = _bounds(cfg, summary)
    if b is not None and (out / "summary.json").is_file():
        from . import output as io
        summary["bounds"] = {"benchmark": b.name, "checks": [
            {k: c[k] for k in ("metric", "value", "bound", "status")} for c in checks if c["bounded"]]}
        io.write_json(out / "summary.json", summary)
    if not args.quiet:
        for line in _metric_lines(summary, checks):
            print(line, file=sys.stderr)
    if summary["status"] != "ok":
        if not args.quiet:
            print(f"{summary['status']}: {cfg.name} t = {summary['sim_time']:.4g} s in {summary['steps']} steps, "
                  f"{summary['wall_time_s']:.1f} s wall -> {out}", file=sys.stderr)
        print(f"taichi-fsi: {summary['status']}: {summary['message']}", file=sys.stderr)
        return 3 if summary["status"] == "unstable" else 4
    print(result_line(cfg, out, summary, checks), file=sys.stderr)
    return 0


def cmd_check(args):
    cfg, raw = _load(args)
    from .geometry import fluid_layout, solid_layout, wall_layout
    from .simulation import estimated_limits, planned_stages
    print(f"scene {cfg.name}: dx = {cfg.dx:g} m, h = {cfg.h:g} m, support 2h = {2 * cfg.h:g} m")
    for label, lay in (("fluid", fluid_layout(cfg)), ("wall", wall_layout(cfg)), ("solid", solid_layout(cfg))):
        per = ", ".join(f"{n} {lay.count(n)}" for n in lay.names)
        print(f"  {label} particles: {lay.n}" + (f" ({per})" if per else ""))
    from .motion import moving_walls
    for name, (travel, peak) in moving_walls(cfg).items():
        print(f"  wall {name} moves ({cfg.walls[name].motion.kind}): travel {travel:.4g} m, peak speed {peak:.4g} m/s "
              f"over time.end = {cfg.time.end:g} s")
    lim = estimated_limits(cfg)
    for k, v in lim.items():
        if k in ("h", "support"):
            continue
        if isinstance(v, dict):
            v = ", ".join(f"{n} {x:.4g}" for n, x in v.items())
        elif isinstance(v, float):
            v = f"{v:.4g}"
        print(f"  {k}: {v}")
    print(f"  stages: {planned_stages(cfg)}")
    print(f"  probes: {', '.join(f'{n} ({p.kind})' for n, p in cfg.probes.items()) or 'none'}")
    return 0


def cmd_render(args):
    from .render import render_run_dir
    from .runtime import init
    init("cpu", None)
    render_run_dir(Path(args.run_dir), field=args.field, fps=args.fps)
    return 0


def cmd_sweep(args):
    from .sweep import parse_param, run_sweep
    try:
        params = [parse_param(p) for p in args.param]
        if not params:
            raise SceneError("sweep: give at least one --param key=v1,v2")
        rows = run_sweep(args.scene, params, args.overrides, jobs=args.jobs, out=args.out,
                         scheduler=args.scheduler, arch=args.arch, precision=args.precision,
                         render=args.render)
    except SceneError as e:
        _scene_error(e)
        return 2
    bad = [r for r in rows if r["status"] != "ok"]
    for r in rows:
        print(f"{r['folder']}: {r['status']} {r['message']}".rstrip(), file=sys.stderr)
    return 0 if not bad else 3


def cmd_bench(args):
    from .bench import run_bench, run_profiles
    if args.profile:
        try:
            run_profiles(out=args.out, scenes=args.scene or None, log=lambda m: print(m, file=sys.stderr))
        except (ValueError, FileNotFoundError, RuntimeError) as e:
            print(f"taichi-fsi: bench: {e}", file=sys.stderr)
            return 2
        return 0
    try:
        rows = run_bench(out=args.out, scenes=args.scene or None, quick=args.quick,
                         log=lambda m: print(m, file=sys.stderr), splishsplash=args.splishsplash, pairs=args.pairs)
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        print(f"taichi-fsi: bench: {e}", file=sys.stderr)
        return 2
    print(f"bench: {len(rows)} runs -> {args.out}/results.csv", file=sys.stderr)
    return 0 if rows and all(r.get("status") == "ok" for r in rows) else 3


def cmd_validate(args):
    from .validate import run_validation
    if args.ablations is not None:
        return _validate_ablations(args)
    try:
        rep = run_validation(out=args.out, quick=args.quick, jobs=args.jobs, names=args.benchmark or None,
                             precision=args.precision or "f64", overrides=args.overrides,
                             log=lambda m: print(m, file=sys.stderr), perturbed=not args.no_perturbed)
    except (ValueError, FileNotFoundError) as e:
        print(f"taichi-fsi: validate: {e}", file=sys.stderr)
        return 2
    from .validate import QUICK_WORDS
    checks = [c for r in rep["benchmarks"] for c in r["checks"] if c["bounded"]]
    npass = sum(c["status"] == "pass" for c in checks)
    print(f"validate{' --quick, ' + QUICK_WORDS + ':' if args.quick else ':'} {len(rep['benchmarks'])} benchmarks, "
          f"{npass} of {len(checks)} bounded checks pass -> {args.out}/validation.md", file=sys.stderr)
    # a benchmark that gave no summary at all is a failure; bounds that fall short are the report's result
    return 3 if any(r["status"] == "error" for r in rep["benchmarks"]) else 0


def _validate_ablations(args):
    from .ablations import run_ablations
    out = args.out if args.out != "renders/validation" else "renders/ablations"
    try:
        rep = run_ablations(out=out, jobs=args.jobs, names=args.ablations or None, precision=args.precision or "f64",
                            log=lambda m: print(m, file=sys.stderr))
    except (ValueError, FileNotFoundError) as e:
        print(f"taichi-fsi: validate: {e}", file=sys.stderr)
        return 2
    runs = [r for e in rep["ablations"] for x in e["runs"] for r in (x["default"], x["variant"])]
    print(f"validate --ablations: {len(rep['ablations'])} ablations, {len(runs)} runs compared -> {out}/ablations.md",
          file=sys.stderr)
    return 3 if any(r["status"] == "error" for r in runs) else 0


def cmd_playground(args):
    cfg, raw = _load(args)
    from .runtime import init
    init(args.arch, args.precision)
    from .playground import run_playground
    try:  # a malformed --at is a scene error, before anything runs
        run_playground(args.scene, args.overrides, frames=args.frames, screenshot=args.screenshot,
                       steps_per_frame=args.steps_per_frame, headless=args.headless, until=args.until,
                       at=args.at, probes=args.probes, save=args.save, field=args.field,
                       log=lambda m: print(m, file=sys.stderr))
    except SceneError as e:
        print(f"taichi-fsi: {e}", file=sys.stderr)
        return 2
    return 0


def cmd_stress(args):
    from .stress import run_stress
    try:
        rows = run_stress(out=args.out, only=args.case, quick=args.quick, log=lambda m: print(m, file=sys.stderr))
    except (ValueError, FileNotFoundError) as e:
        print(f"taichi-fsi: stress: {e}", file=sys.stderr)
        return 2
    print(f"stress: {len(rows)} cases -> {args.out}/stress.md", file=sys.stderr)
    # a case that went unstable is a result of the table; one that gave no summary at all is a failure
    return 3 if not rows or any(r["status"] == "error" for r in rows) else 0


def build_parser():
    ap = argparse.ArgumentParser(prog="taichi-fsi", description="2D SPH fluid-structure interaction (ISPH fluid, "
                                 "TLSPH elastic solid) on Taichi. Exit status: 0 done, 2 a scene or usage error, "
                                 "3 an unstable run (or failed checks), 4 an error.")
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                    help="print the package version and exit")
    sub = ap.add_subparsers(dest="cmd", metavar="COMMAND", title="commands",
                            description="taichi-fsi COMMAND --help for each one's flags")
    p = sub.add_parser("run", help="simulate a scene")
    _add_scene_args(p, optional=True)
    p.add_argument("--checkpoint-every", type=float, default=None, metavar="T",
                   help="refresh RUN_DIR/checkpoint.npz every T simulated seconds")
    p.add_argument("--resume", default=None, metavar="RUN_DIR",
                   help="continue the run in RUN_DIR from its checkpoint (no SCENE needed)")
    _add_ti_args(p)
    p.add_argument("--out", help="output folder (default renders/<scene name>/); an earlier run's files there are "
                                 "removed first, other files stay")
    p.add_argument("--end-time", type=float, default=None, help="override time.end")
    p.add_argument("--no-render", action="store_true", help="write no frames, video or figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no metrics: only the result line")
    p.add_argument("--kernel-profile", action="store_true",
                   help="time every kernel (Taichi's kernel profiler): kernel_profile.md, summary.json kernel_profile")
    p.set_defaults(fn=cmd_run)
    p = sub.add_parser("check", help="validate a scene and print what it implies, without simulating")
    _add_scene_args(p)
    p.set_defaults(fn=cmd_check)
    p = sub.add_parser("render", help="remake frames and video from a run's saved states")
    p.add_argument("run_dir", help="a run folder with states/NNNNN.npz (a run with output.states: true)")
    p.add_argument("--field", default=None, help="the colour field (default the scene's output.field)")
    p.add_argument("--fps", type=int, default=None, help="frames per second of video.mp4 (default output.fps)")
    p.set_defaults(fn=cmd_render)
    p = sub.add_parser("sweep", help="run a parameter grid in parallel (dask.distributed)")
    _add_scene_args(p)
    _add_ti_args(p)
    p.add_argument("--param", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a swept key and its values (repeatable: the grid is every combination)")
    p.add_argument("--jobs", type=int, default=2, help="LocalCluster workers (one thread each)")
    p.add_argument("--out", help="sweep folder (default renders/sweep_<scene name>/)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--render", action="store_true", help="also write frames/video/figures per point")
    p.set_defaults(fn=cmd_sweep)
    p = sub.add_parser("bench", help="run time against error over resolution ladders (results.csv, pareto_*.png)")
    p.add_argument("--out", default="renders/bench", help="bench folder (default renders/bench)")
    p.add_argument("--scene", action="append", help="only this benchmark scene (repeatable)")
    p.add_argument("--quick", action="store_true", help="a subset that runs in a few minutes")
    p.add_argument("--profile", action="store_true",
                   help="time per kernel of a short run of the DFSPH case and the gate: profile_<scene>.md")
    p.add_argument("--splishsplash", default=None, metavar="PATH",
                   help="SPlisHSPlasH's SPHSimulator: run its DFSPH on the DFSPH case beside ours")
    p.add_argument("--pairs", type=int, default=1, metavar="N",
                   help="with --splishsplash: N pairs of DFSPH-case runs, ours then SPlisHSPlasH's, one after the "
                        "other (pairs.md: each ratio, the median and the range)")
    p.set_defaults(fn=cmd_bench)
    p = sub.add_parser("validate", help="every benchmark scene against its references and bounds "
                                         "(validation.md, validation.json, figures)")
    p.add_argument("--out", default="renders/validation",
                   help="report folder (default renders/validation; docs: the committed report, from a committed tree)")
    p.add_argument("--quick", action="store_true",
                   help="a smoke run: coarse, shortened versions of the scenes (a few minutes), not the bounds' verdict")
    p.add_argument("--jobs", type=int, default=1, help="runs at a time, each its own process")
    p.add_argument("--benchmark", action="append", help="only this benchmark (repeatable)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="a scene override for every benchmark's run (repeatable)")
    p.add_argument("--precision", choices=("f32", "f64"), default=None, help="precision of the runs (default f64)")
    p.add_argument("--no-perturbed", action="store_true",
                   help="leave out the coupled scenes' four perturbed starts (jittered water) and their spread")
    p.add_argument("--ablations", nargs="*", metavar="NAME", default=None,
                   help="instead of the benchmarks: run the method's switchable choices (taichi_fsi/ablations.py; "
                        "the names given, or all) against the defaults -> ablations.md (default folder "
                        "renders/ablations; --out docs: the committed docs/ablations.md)")
    p.set_defaults(fn=cmd_validate)
    p = sub.add_parser("playground", help="interactive window: live sliders, field menu, live plot, the mouse "
                                          "pulls the fluid (needs a display, or --headless)")
    _add_scene_args(p)
    _add_ti_args(p)
    p.add_argument("--frames", type=int, default=None, help="stop after N frames (tests)")
    p.add_argument("--screenshot", default=None, help="save the last frame to this PNG")
    p.add_argument("--steps-per-frame", type=int, default=2, help="fluid steps between two drawn frames (default 2)")
    p.add_argument("--headless", action="store_true", help="no window: the same drawing off-screen")
    p.add_argument("--until", type=float, default=None, metavar="T", help="stop at simulated time T [s]")
    p.add_argument("--at", nargs=2, action="append", default=[], metavar=("T", "KEY=VALUE"),
                   help="change a live scene key (or pull=[x, y] | [x, y, ux, uy] | off, pull_grip=K, field=NAME) when the "
                        "simulated time reaches T (repeatable)")
    p.add_argument("--probes", default=None, metavar="CSV", help="write the probes (as probes.csv) at the end")
    p.add_argument("--save", default=None, metavar="YAML", help="write the scene as it is at the end")
    p.add_argument("--field", default=None, choices=("pressure", "velocity", "particle_class", "von_mises",
                                                     "displacement"), help="the colour field to start with")
    p.set_defaults(fn=cmd_playground)
    p = sub.add_parser("stress", help="stress runs (long, stiff, unshifted) and a table of what held")
    p.add_argument("--out", default="renders/stress", help="stress folder (default renders/stress)")
    p.add_argument("--case", action="append", help="only cases whose name contains this (repeatable)")
    p.add_argument("--quick", action="store_true", help="cap every case at 0.1 s simulated")
    p.set_defaults(fn=cmd_stress)
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.cmd is None:  # bare taichi-fsi: the help, as a usage error (nothing was asked for)
        ap.print_help(sys.stderr)
        return 2
    return args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
