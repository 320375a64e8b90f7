"""taichi_fsi: fully Lagrangian SPH fluid-structure interaction (ISPH fluid + TLSPH solid) on Taichi.

API::

    import taichi_fsi as tf
    tf.init(arch="cpu", precision="f64")          # once per process (the CLI does it for you)
    sim = tf.Simulation.from_scene("scenes/oscillating_plate.yaml",
                                   overrides={"resolution.dx": 0.004, "time.end": 0.3})
    sim.run()
    probes = sim.probe_arrays()                    # dict of numpy arrays, column "t" first
"""
__version__ = "0.1.0"

from .runtime import ensure_taichi, init  # noqa: F401  (the API: taichi_fsi.init)


def __getattr__(name):
    if name == "Simulation":
        from .simulation import Simulation
        return Simulation
    raise AttributeError(name)
