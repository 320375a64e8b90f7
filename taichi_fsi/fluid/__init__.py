"""The ISPH fluid (METHOD.md 1-3): one module per stage of the projection step; see :mod:`.solver`."""
from .particles import Kind, PClass
from .solver import FluidSolver

__all__ = ["FluidSolver", "Kind", "PClass"]
