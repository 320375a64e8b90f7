"""When a light loop runs on one thread (the one place that decides it).

Every parallel loop of a kernel is a dispatch to Taichi's thread pool, which costs about 30 us on the
2-core machine of the benchmarks (`taichi-fsi bench --profile`: the PCG's loop that only forms the new
direction over the dam break's 7,912 particles measures 33 us a call, nearly all of it the dispatch;
the same loop on the calling thread takes a few; zeroing the gate's 22,600 grid cells takes 73-87 us
in parallel). A *light* loop, a few loads and stores per particle or cell, therefore runs on one
thread while its length is at most ``LIGHT_SERIAL``, where even many cores would not win back much
more than the dispatch. Each owner of such loops evaluates ``light(n)`` once, in its constructor
(``self.light_serial``, ``self.light_serial_cells``), and writes ``ti.loop_config(serialize=self.light_serial)``
before the loop: a Python call inside a kernel would make Taichi warn at every call site. A loop of one
iteration (an ordered sum, a triangular solve) is always serial. The neighbour loops stay
parallel. A serial loop computes what the parallel one does, in the same arithmetic, so results do
not change.
"""
LIGHT_SERIAL = 50000


def light(n: int) -> bool:
    """A light loop over n entries runs serially (see the module docstring)."""
    return int(n) <= LIGHT_SERIAL
