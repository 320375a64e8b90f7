"""The peer codes beside `taichi-fsi bench` (taichi_fsi/peers.py): the scene they run, their log, the table."""
from pathlib import Path

import numpy as np
import pytest

from taichi_fsi import bench, peers
from taichi_fsi.config import load_scene
from taichi_fsi.geometry import fluid_layout


def test_splishsplashs_fluid_block_is_the_scenes_own_lattice():
    """SPlisHSPlasH fills a block (denseMode 0) at start + d (j + 1), j < round((end - start) / d) - 1, d the
    particle diameter: the block written for the DFSPH case must give the scene's own particles, 74 x 74."""
    cfg, _ = load_scene(bench.scene_file("dam_break_dfsph"), [])
    sc = peers.splishsplash_scene(cfg, "box.obj")
    d = 2.0 * sc["Configuration"]["particleRadius"]
    blk, = sc["FluidBlocks"]
    axes = []
    for a in range(2):
        n = int(round((blk["end"][a] - blk["start"][a]) / d)) - 1
        axes.append(blk["start"][a] + d * (np.arange(n) + 1))
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
    lat = fluid_layout(cfg).x
    assert len(pts) == len(lat) == 74 * 74
    key = lambda x: set(map(tuple, np.round(np.asarray(x) / cfg.dx * 2).astype(int).tolist()))  # noqa: E731
    assert key(pts) == key(lat)
    # the tank: the unit box scaled and moved onto the scene's [0, 4] x [0, 4]
    rb, = sc["RigidBodies"]
    assert rb["translation"][:2] == [2.0, 2.0] and rb["scale"][:2] == [4.0, 4.0] and rb["isWall"]
    assert sc["Configuration"]["simulationMethod"] == 4 and sc["Configuration"]["sim2D"]


def test_the_peers_log_gives_its_step_time_particles_and_steps():
    log = ("[10:00:00] Number of fluid particles: 5476\n...\n"
           "[10:00:03] Average time: SimStep: 11.0528 ms\n[10:00:03] Time sum: SimStep: 2464.78 ms\n")
    r = peers.parse_log(log)
    assert r == {"step_s": pytest.approx(2.46478), "fluid": 5476, "steps": 223}
    with pytest.raises(RuntimeError, match="Time sum: SimStep"):
        peers.parse_log("Number of fluid particles: 10\n")


def test_a_missing_peer_binary_is_an_error_naming_the_flag(tmp_path):
    with pytest.raises(FileNotFoundError, match="--splishsplash"):
        bench.run_bench(out=tmp_path, scenes=["dam_break_dfsph"], splishsplash=tmp_path / "nope", log=lambda m: None)
    exe = tmp_path / "SPHSimulator"
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    with pytest.raises(ValueError, match="dam_break_dfsph"):
        bench.run_bench(out=tmp_path, scenes=["hydrostatic"], splishsplash=exe, log=lambda m: None)


def test_the_bench_table_gives_each_dfsph_run_as_a_multiple_of_the_peers_step_time(tmp_path):
    ours = {"scene": "dam_break_dfsph", "option_set": "two_level", "dx": 0.02, "status": "ok", "particles": 7912,
            "steps": 506, "particle_steps_per_s": 1e6, "compile_s": 7.0, "step_s": 9.0,
            "step_us_per_particle_sim_s": 3000.0, "pcg_mean_iters": 7.6}
    peer = {"scene": "dam_break_dfsph", "option_set": "splishsplash_dfsph", "dx": 0.02, "status": "ok",
            "particles": 5476, "steps": 223, "particle_steps_per_s": 5e5, "compile_s": 0.0, "step_s": 2.4,
            "step_us_per_particle_sim_s": 1000.0}
    other = dict(ours, scene="hydrostatic", step_us_per_particle_sim_s=50.0)
    bench.write_table(tmp_path, [ours, peer, other])
    lines = (tmp_path / "bench.md").read_text().splitlines()
    row = {ln.split("|")[1].strip() + "/" + ln.split("|")[2].strip(): ln for ln in lines[2:]}
    assert row["dam_break_dfsph/two_level"].rstrip(" |").endswith("3.00")
    assert row["dam_break_dfsph/SPlisHSPlasH DFSPH"].rstrip(" |").endswith("1.00")
    assert row["hydrostatic/two_level"].endswith("|  |")  # no peer for the still tank


def test_the_peer_is_given_absolute_paths_from_a_relative_bench_folder(tmp_path, monkeypatch):
    """SPHSimulator opens a relative scene path from its own folder: run from the repository root with the
    bench's default relative --out, the scene must reach it as an absolute path. The stand-in binary reads
    its scene from another working directory and prints a log like SPlisHSPlasH's."""
    exe = tmp_path / "bin" / "SPHSimulator"
    exe.parent.mkdir()
    exe.write_text('#!/bin/sh\nfor a; do last=$a; done\ncd / && test -f "$last" || exit 11\n'
                   'echo "Number of fluid particles: 10"\necho "Average time: SimStep: 1.0 ms"\n'
                   'echo "Time sum: SimStep: 5.0 ms"\n')
    exe.chmod(0o755)
    cfg, _ = load_scene(bench.scene_file("dam_break_dfsph"), [])
    work = tmp_path / "repo"
    work.mkdir()
    monkeypatch.chdir(work)
    row = peers.run_splishsplash(exe, cfg, Path("renders") / "peer")
    assert row["fluid"] == 10 and row["steps"] == 5 and row["step_s"] == pytest.approx(0.005)


def test_the_pairs_table_gives_each_ratio_its_median_and_range_and_skips_a_failed_run(tmp_path):
    def ours(us, status="ok"):
        return {"status": status, "step_s": us / 1000.0, "steps": 465, "step_us_per_particle_sim_s": us}

    def peer(us):
        return {"status": "ok", "step_s": us / 2000.0, "steps": 217, "step_us_per_particle_sim_s": us}
    pairs = [(ours(2000.0), peer(1000.0)), (ours(2400.0), peer(1000.0)), (ours(1800.0), peer(1200.0)),
             (ours(9999.0, "unstable"), peer(1000.0))]
    ratios = bench.write_pairs(tmp_path, pairs)
    assert ratios == pytest.approx([2.0, 2.4, 1.5])
    md = (tmp_path / "pairs.md").read_text()
    assert "Median 2.00, range 1.50-2.40 over 3 pair(s)" in md
    csv_rows = (tmp_path / "pairs.csv").read_text().splitlines()
    assert csv_rows[4].startswith("4,unstable,") and csv_rows[4].endswith(",")  # no ratio for the failed pair
    with pytest.raises(ValueError, match="--pairs 0"):
        bench.run_bench(out=tmp_path, scenes=["dam_break_dfsph"], pairs=0, log=lambda m: None)
