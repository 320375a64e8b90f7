"""ParaView output (scene key ``output.vtk``): the particles of every frame as VTK point clouds.

In ParaView, File > Open ``<run>/vtk/particles.vtm.series`` opens the whole run as one time-dependent
dataset (the time controls step through the frames; the Points or Point Gaussian representation
draws the particles). Per frame NNNNN (the frames' and states' numbering, at ``output.every``):

    vtk/NNNNN.vtm                 multiblock: blocks ``fluid``, ``wall`` and ``solid`` (one block per
                                  solid body, by its name); a phase without particles has no block
    vtk/NNNNN/fluid.vtu           one unstructured grid per block, a vertex cell per particle
    vtk/NNNNN/wall.vtu
    vtk/NNNNN/solid_<body>.vtu
    vtk/particles.vtm.series      ParaView's file series (JSON): each frame's .vtm and its time

The points are the particles' positions (z = 0). Every other per-particle field of
``Simulation.particles()`` is point data under its own name: 2-vectors as 3-component vectors with
z = 0 (v, u, X0), the 2x2 Cauchy stress ``sigma`` as a 9-component tensor (row-major 3x3, zero in
the z row and column), integers as integers (cls, block), booleans as UInt8; floats keep their
precision (Float64 under f64).

The .vtu files are written by meshio (binary, zlib-compressed). meshio writes one dataset per file
and has no writer for a multiblock (.vtm) or a time series, so those two small index files are
written here, the .vtm with ``xml.etree`` and the series with ``json``. Every file goes to a
temporary name and is renamed into place (``output.atomic_write_with``): a frame's pieces first, then
its .vtm, then the series naming it. The series is rewritten after each frame, so a run that stops at
any point leaves a series whose every listed frame is readable. A run resumed from a checkpoint keeps
the series' entries for the frames under its own first frame index and rewrites the others.
"""
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np

from . import output as io

SERIES = "particles.vtm.series"


def _point_data(d, n):
    """A phase's snapshot arrays (all but x) as VTK point data: vectors and tensors padded to 3D."""
    out = {}
    for k, a in d.items():
        if k == "x":
            continue
        a = np.asarray(a)
        if a.shape[:1] != (n,):
            raise ValueError(f"{k}: {a.shape} is not one value per particle ({n})")
        if a.dtype == bool:
            a = a.astype(np.uint8)
        if a.ndim == 2 and a.shape[1] == 2:
            a = np.concatenate([a, np.zeros((n, 1), a.dtype)], axis=1)
        elif a.ndim == 3 and a.shape[1:] == (2, 2):
            t = np.zeros((n, 3, 3), a.dtype)
            t[:, :2, :2] = a
            a = t.reshape(n, 9)
        elif a.ndim != 1:
            raise ValueError(f"{k}: no VTK layout for per-particle shape {a.shape[1:]}")
        out[k] = np.ascontiguousarray(a)
    return out


def _file_safe(name):
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def frame_blocks(parts, solid_names):
    """The blocks of one frame: [(block path, file stem, {phase arrays})], in the .vtm's order; a
    block path is ("fluid",), ("wall",) or ("solid", body)."""
    blocks = []
    for phase in ("fluid", "wall"):
        if phase in parts and len(parts[phase]["x"]):
            blocks.append(((phase,), phase, parts[phase]))
    if "solid" in parts:
        s = parts["solid"]
        for bi, name in enumerate(solid_names):
            sel = np.asarray(s["block"]) == bi
            if sel.any():
                blocks.append((("solid", name), f"solid_{_file_safe(name)}",
                               {k: np.asarray(v)[sel] for k, v in s.items()}))
    return blocks


def _write_vtu(path, d):
    x = np.asarray(d["x"])
    n = len(x)
    points = np.concatenate([x, np.zeros((n, 1), x.dtype)], axis=1)
    mesh = meshio.Mesh(points, [("vertex", np.arange(n, dtype=np.int64)[:, None])],
                       point_data=_point_data(d, n))
    io.atomic_write_with(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))


def _frame_number(name):
    return int(Path(name).name.split(".")[0])


class VtkSeries:
    """Writes the frames of one run under FOLDER (``<run>/vtk``) and keeps its series file current.

    ``first_frame``: the index of the first frame this writer writes (a resumed run's); the series'
    entries for lower frame indices are kept, the others dropped."""

    def __init__(self, folder, solid_names=(), first_frame=0):
        self.folder = Path(folder)
        self.solid_names = list(solid_names)
        self.files = [e for e in self._read_series() if _frame_number(e["name"]) < first_frame]

    def _read_series(self):
        try:
            return list(json.loads((self.folder / SERIES).read_text())["files"])
        except (FileNotFoundError, ValueError, KeyError, TypeError):
            return []

    def write(self, index, t, parts):
        """Frame INDEX at time T from a ``Simulation.particles()`` snapshot: its pieces, its .vtm,
        then the series with it listed."""
        stem = f"{index:05d}"
        root = ET.Element("VTKFile", type="vtkMultiBlockDataSet", version="1.0", byte_order="LittleEndian")
        top = ET.SubElement(root, "vtkMultiBlockDataSet")
        groups = {}
        for path, fname, d in frame_blocks(parts, self.solid_names):
            rel = f"{stem}/{fname}.vtu"
            _write_vtu(self.folder / rel, d)
            parent = top
            if len(path) > 1:
                if path[0] not in groups:
                    groups[path[0]] = ET.SubElement(top, "Block", index=str(len(top)), name=path[0])
                parent = groups[path[0]]
            ET.SubElement(parent, "DataSet", index=str(len(parent)), name=path[-1], file=rel)
        ET.indent(root)
        io.atomic_write_bytes(self.folder / f"{stem}.vtm", ET.tostring(root, encoding="utf-8", xml_declaration=True))
        self.files = [e for e in self.files if _frame_number(e["name"]) != index]
        self.files.append({"name": f"{stem}.vtm", "time": float(t)})
        self.files.sort(key=lambda e: _frame_number(e["name"]))
        io.atomic_write_text(self.folder / SERIES,
                             json.dumps({"file-series-version": "1.0", "files": self.files}, indent=1) + "\n")
