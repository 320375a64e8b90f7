"""The Taichi runtime of a process: ``init`` once (the CLI or the API calls it), ``ensure_taichi`` where a
caller may come first."""

_initialised = None  # (arch, precision) of the ti.init this process made


def init(arch: str = "cpu", precision: str = None, **kwargs):
    """Call ti.init once with the requested arch (cpu|gpu) and precision (f32|f64; default f64 on
    CPU, f32 on GPU). A second call with other settings is an error: Taichi cannot re-initialise
    without discarding every field."""
    global _initialised
    import taichi as ti
    if precision is None:
        precision = "f64" if arch == "cpu" else "f32"
    if arch not in ("cpu", "gpu"):
        raise ValueError(f"arch = {arch!r}: must be cpu or gpu")
    if precision not in ("f32", "f64"):
        raise ValueError(f"precision = {precision!r}: must be f32 or f64")
    want = (arch, precision)
    if _initialised is not None:
        if _initialised != want:
            raise RuntimeError(f"taichi_fsi already initialised with {_initialised}, cannot switch to {want}")
        return
    fp = ti.f64 if precision == "f64" else ti.f32
    _lean_source_positions()
    ti.init(arch=ti.cpu if arch == "cpu" else ti.gpu, default_fp=fp, default_ip=ti.i32,
            log_level=kwargs.pop("log_level", ti.WARN), **kwargs)
    from .structs import remake
    remake()  # the kernels' struct types in this precision, whichever modules came in before ti.init
    _initialised = want


def _lean_source_positions():
    """Taichi's front end writes, for every node of every kernel it builds (also when the kernel then comes
    from its offline cache), the position a compile error would name: file, line, function and the source
    excerpt with a caret line under the node, word-wrapped. The caret lines cost ~2.4 s of the gate's 12 s
    start (cProfile, TextWrapper.wrap); this keeps file, line, function and the source line. Only error
    messages change; where Taichi's context class has no such method the front end is left as it is."""
    try:
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext as ctx
    except ImportError:
        return
    if not hasattr(ctx, "get_pos_info"):
        return

    def get_pos_info(self, node):
        return (f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'
                f"{self.src[node.lineno - 1]}\n")
    ctx.get_pos_info = get_pos_info


def ensure_taichi():
    if _initialised is None:
        init()

