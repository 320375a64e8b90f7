"""`taichi-fsi validate`: the report against a real run's summary.json."""
import json

import pytest

from taichi_fsi import bench, validate


@pytest.fixture(scope="module")
def plate_summary(tmp_path_factory):
    """summary.json of a coarse, short plate run through the stepper (the run `validate --quick` makes)."""
    from taichi_fsi.simulation import Simulation
    folder = tmp_path_factory.mktemp("plate_run")
    sim = Simulation.from_scene(bench.scene_file("oscillating_plate"), out_dir=folder, render=False, overrides={
        "resolution.dx": 0.004, "solids.plate.clamp.box.min": [-0.012, -0.01], "time.end": 0.3})
    sim.run()
    return json.loads((folder / "summary.json").read_text())


def _fake_runner(summary, seen):
    def run(scene, overrides, folder, end=None, precision="f64", render=True, timeout=None):
        seen.append((scene, list(overrides), end, precision))
        return (json.loads(json.dumps(summary)) if summary is not None else None), "boom"
    return run


def test_the_report_carries_each_runs_metrics_and_judges_them_by_the_bounds(plate_summary, tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(bench, "run_scene_process", _fake_runner(plate_summary, seen))
    rep = validate.run_validation(out=tmp_path, quick=True, names=["oscillating_plate"], log=lambda m: None)
    (scene, over, end, prec), = seen
    b = next(x for x in validate.BENCHMARKS if x.name == "oscillating_plate")
    assert scene == "oscillating_plate" and end == b.quick_end and prec == "f64"
    assert set(b.quick) <= set(over) and "output.frames=false" in over
    row, = rep["benchmarks"]
    m = plate_summary["metrics"]
    assert row["status"] == "ok" and row["metrics"] == m and row["steps"] == plate_summary["steps"]
    for c, bd in zip(row["checks"], b.bounds):
        assert c["metric"] == bd.metric and c["value"] == m[bd.metric]
        want = "pass" if abs(m[bd.metric]) <= bd.hi else "falls short"
        assert c["status"] == want, (c, m[bd.metric])
    on_disk = json.loads((tmp_path / "validation.json").read_text())
    assert on_disk["benchmarks"][0]["checks"] == json.loads(json.dumps(row["checks"]))
    md = (tmp_path / "validation.md").read_text()
    assert f"{100 * m['period_error']:.4g} %" in md and "--quick" in md and on_disk["commit"] in md


def test_a_bound_that_falls_short_and_a_run_without_summary_are_reported(plate_summary, tmp_path, monkeypatch):
    bad = json.loads(json.dumps(plate_summary))
    bad["metrics"]["period_error"] = -0.031  # outside +-2.5 %
    bad["metrics"]["energy_drift"] = float("nan")
    monkeypatch.setattr(bench, "run_scene_process", _fake_runner(bad, []))
    row, = validate.run_validation(out=tmp_path, names=["oscillating_plate"], log=lambda m: None)["benchmarks"]
    st = {c["metric"]: c["status"] for c in row["checks"]}
    assert st["period_error"] == "falls short" and st["energy_drift"] == "no value"
    monkeypatch.setattr(bench, "run_scene_process", _fake_runner(None, []))
    row, = validate.run_validation(out=tmp_path, names=["oscillating_plate"], log=lambda m: None)["benchmarks"]
    assert row["status"] == "error" and row["message"] == "boom"
    from taichi_fsi.cli import main
    assert main(["validate", "--benchmark", "oscillating_plate", "--out", str(tmp_path)]) == 3
    with pytest.raises(ValueError, match="unknown benchmark"):
        validate.run_validation(out=tmp_path, names=["nope"])


def test_every_benchmark_scene_is_validated_and_every_bound_names_a_metric_its_benchmark_writes():
    """Each scene with a `benchmark:` has a validation entry, and each bound reads a metric that the scene's
    benchmark module can write (its name appears in the module's source)."""
    import inspect
    from taichi_fsi.benchmarks import module
    from taichi_fsi.config import load_scene
    scenes = {b.scene for b in validate.BENCHMARKS}
    for path in sorted(bench.PACKAGE_SCENES.glob("*.yaml")):
        cfg, _ = load_scene(path)
        if cfg.benchmark != "none":
            assert path.stem in scenes, path.stem
    for b in validate.BENCHMARKS:
        cfg, _ = load_scene(bench.scene_file(b.scene))
        src = inspect.getsource(module(cfg.benchmark)) + inspect.getsource(module("_surface_metrics"))
        for bd in b.bounds:
            stem = bd.metric.rsplit("_p", 1)[0] if bd.metric[-1].isdigit() else bd.metric
            assert stem.split("_koshizuka")[0] in src, (b.name, bd.metric)
