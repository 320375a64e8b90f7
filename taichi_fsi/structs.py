"""Struct types for the kernels' per-particle accumulators, with float members in the run's precision.

``ti.types.struct`` turns a scalar ``float`` member into the default float type of the moment the type is
made, while vector and matrix members stay generic. A module imported before ``ti.init`` would carry f32
scalars (a PPE row's divergence and diagonal, a kernel sum) into an f64 run. ``struct`` records each type's
members, and ``taichi_fsi.init`` makes every recorded type again once ``ti.init`` has set the precision, so
the import order does not matter."""
import taichi as ti
from taichi.lang.struct import StructType

_made = []


def struct(**members) -> StructType:
    """ti.types.struct(**members), remade in the run's precision by ``taichi_fsi.init`` (``remake``)."""
    t = ti.types.struct(**members)
    _made.append((t, members))
    return t


def remake():
    """Make every recorded struct type again with the precision ti.init chose (in place: the kernels that
    name a type see the new members when they compile)."""
    for t, members in _made:
        StructType.__init__(t, **members)
