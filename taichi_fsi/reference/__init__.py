"""Published reference data shipped with the package (experiments, analytic and numerical curves).

Each CSV's first line is ``# source: ...`` naming where it comes from; the second is the header.
``load(relpath)`` returns a :class:`RefData` with the source line and one numpy array per column.
"""
from dataclasses import dataclass
from pathlib import Path
from typing import Dict

import numpy as np

ROOT = Path(__file__).resolve().parent


@dataclass
class RefData:
    path: Path
    source: str
    columns: Dict[str, np.ndarray]

    def __getitem__(self, k):
        return self.columns[k]

    @property
    def names(self):
        return list(self.columns)

    def xy(self):
        """The first two columns, sorted by the first (digitised curves come in any order)."""
        a, b = (self.columns[n] for n in self.names[:2])
        o = np.argsort(a, kind="stable")
        return a[o], b[o]


def load(relpath: str) -> RefData:
    path = ROOT / relpath
    with open(path) as f:
        first = f.readline().strip()
    source = first[1:].strip() if first.startswith("#") else ""
    data = np.genfromtxt(path, delimiter=",", names=True, comments="#", skip_header=1 if source else 0)
    data = np.atleast_1d(data)
    return RefData(path, source, {n: np.asarray(data[n], float) for n in data.dtype.names})


def listing(folder: str):
    return sorted(p.name for p in (ROOT / folder).glob("*.csv"))
