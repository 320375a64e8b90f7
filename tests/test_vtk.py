"""output.vtk: the ParaView series of a coarse coupled run read back with meshio against the run's
particles (taichi_fsi/vtk_output.py)."""
import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from taichi_fsi.config import build_scene
from taichi_fsi.simulation import Simulation
from taichi_fsi.vtk_output import SERIES

DX = 0.01
EVERY = 0.01


def _scene(tmp_path):
    """Water against two clamped plates in a small open tank, coarse: three frames (t = 0, 0.01, 0.02)."""
    raw = {
        "name": "vtk_tank", "domain": {"min": [-0.05, -0.08], "max": [0.25, 0.2]},
        "resolution": {"dx": DX}, "time": {"end": 2 * EVERY}, "gravity": [0.0, -9.81],
        "fluids": {"water": {"shape": {"box": {"min": [0.0, 0.0], "max": [0.08, 0.08]}}}},
        "walls": {"tank": {"shape": {"box_outline": {"min": [0.0, 0.0], "max": [0.2, 0.12]}}, "open_top": True}},
        "solids": {name: {"shape": {"box": {"min": [x0, 0.0], "max": [x0 + 2 * DX, h]}},
                          "clamp": {"box": {"min": [x0, -0.03], "max": [x0 + 2 * DX, 0.0]}},
                          "material": {"density": 1000.0, "youngs_modulus": 2.0e6, "poisson": 0.3}}
                   for name, x0, h in (("gate", 0.08, 0.06), ("post", 0.15, 0.04))},
        "output": {"every": EVERY, "vtk": True, "states": True},
    }
    return Simulation(build_scene(raw), raw, out_dir=tmp_path, render=False)


def _series(run_dir):
    return json.loads((run_dir / "vtk" / SERIES).read_text())["files"]


def _blocks(vtm):
    """{block path: meshio mesh} of one .vtm, each piece read by meshio."""
    out = {}

    def walk(node, prefix):
        for child in node:
            name = prefix + (child.get("name"),)
            if child.tag == "Block":
                walk(child, name)
            else:
                assert child.tag == "DataSet"
                out[name] = meshio.read(vtm.parent / child.get("file"))
    walk(ET.parse(vtm).getroot().find("vtkMultiBlockDataSet"), ())
    return out


def _check_frame(blocks, parts, names):
    """Every block's points and point data against a Simulation.particles() snapshot, to the bit."""
    s = parts["solid"]
    expect = {("fluid",): parts["fluid"], ("wall",): parts["wall"]}
    for bi, name in enumerate(names):
        sel = s["block"] == bi
        expect[("solid", name)] = {k: v[sel] for k, v in s.items()}
    assert set(blocks) == set(expect)
    for path, d in expect.items():
        m = blocks[path]
        n = len(d["x"])
        assert m.points.shape == (n, 3) and len(m.cells) == 1 and m.cells[0].type == "vertex"
        np.testing.assert_array_equal(m.points[:, :2], d["x"])
        assert not m.points[:, 2].any()
        assert set(m.point_data) == set(d) - {"x"}, path
        for k, a in d.items():
            if k == "x":
                continue
            b = m.point_data[k]
            if a.ndim == 2:  # 2-vectors as 3-vectors, z = 0
                assert b.shape == (n, 3) and not b[:, 2].any(), k
                b = b[:, :2]
            elif a.ndim == 3:  # the 2x2 stress as a 9-component tensor
                assert b.shape == (n, 9), k
                b = b.reshape(n, 3, 3)
                assert not b[:, 2, :].any() and not b[:, :, 2].any()
                b = b[:, :2, :2]
            if np.issubdtype(a.dtype, np.integer) or a.dtype == bool:
                assert np.issubdtype(b.dtype, np.integer), (k, b.dtype)
            else:
                assert b.dtype == a.dtype, (k, b.dtype)
            np.testing.assert_array_equal(b, a, err_msg=f"{path} {k}")


def test_vtk_series_lists_every_frame_and_holds_the_particles(tmp_path):
    """Three frames, the run stopped after the second and resumed from its checkpoint: the series
    lists each frame once with its time, every block holds its phase's particles, and every field
    read back is the snapshot's (the frame's states npz; the last frame also sim.particles())."""
    sim = _scene(tmp_path)
    names = sim.solid.names
    assert names == ["gate", "post"]
    sim.run(until=EVERY, checkpoint_every=EVERY)
    # the series is current after each frame: a run that stops here leaves frames 0 and 1 readable
    files = _series(tmp_path)
    assert [f["name"] for f in files] == ["00000.vtm", "00001.vtm"]
    _check_frame(_blocks(tmp_path / "vtk" / "00001.vtm"), sim.particles(), names)

    sim = Simulation.resume(tmp_path, render=False)  # continues the series, keeping frames 0 and 1
    summary = sim.run()
    assert summary["status"] == "ok", summary["message"]
    files = _series(tmp_path)
    assert [f["name"] for f in files] == ["00000.vtm", "00001.vtm", "00002.vtm"]
    times = [f["time"] for f in files]  # a frame is the first step at or past its time
    assert times[0] == 0.0 and all(k * EVERY - 1e-12 <= t < (k + 1) * EVERY for k, t in enumerate(times))
    assert times[-1] == sim.t == pytest.approx(2 * EVERY, abs=1e-12)
    counts = summary["particles"]
    for k, f in enumerate(files):
        blocks = _blocks(tmp_path / "vtk" / f["name"])
        assert len(blocks[("fluid",)].points) == counts["fluid"] > 0
        assert len(blocks[("wall",)].points) == counts["wall"] > 0
        assert sum(len(blocks[("solid", b)].points) for b in names) == counts["solid"] > 0
        # each frame is the states/NNNNN.npz snapshot written with it
        st = np.load(tmp_path / "states" / f"{k:05d}.npz")
        assert float(st["t"]) == f["time"]
        parts = {}
        for key in st.files:
            if "/" in key:
                phase, field = key.split("/", 1)
                parts.setdefault(phase, {})[field] = st[key]
        _check_frame(blocks, parts, names)
    _check_frame(_blocks(tmp_path / "vtk" / files[-1]["name"]), sim.particles(), names)
    assert not list((tmp_path / "vtk").rglob(".*.tmp"))  # nothing half-written left


def test_output_vtk_is_a_bool_and_off_by_default():
    from taichi_fsi.config import SceneError
    raw = {"name": "x", "domain": {"min": [0, 0], "max": [1, 1]}, "resolution": {"dx": 0.1}, "time": {"end": 0.1}}
    assert build_scene(raw).output.vtk is False
    raw["output"] = {"vtk": "yes"}
    with pytest.raises(SceneError, match="output.vtk"):
        build_scene(raw)
