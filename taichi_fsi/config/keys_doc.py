"""``docs/scene_keys.md``: every scene key with its type, default, unit and meaning, generated from the
declarations (``python -m taichi_fsi.config > docs/scene_keys.md``; a test checks it is up to date)."""
from __future__ import annotations

import dataclasses
import typing

from .loader import _hints, _is_dataclass_type, _optional_inner
from .schema import SceneConfig


def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union:
        return _type_name(_optional_inner(tp))
    if origin is tuple:
        return "[x, y]"
    if origin is list:
        return f"list of {_type_name(args[0])}"
    if origin is dict:
        return f"name -> {args[1].__name__}"
    if _is_dataclass_type(tp):
        return "section"
    return tp.__name__


def _default(f) -> str:
    if f.default is not dataclasses.MISSING:
        return "" if f.default is None else f"`{f.default}`"
    if f.default_factory is not dataclasses.MISSING:
        return f"`{f.default_factory()}`"
    return "**required**"


def _meaning(f, inner) -> str:
    doc = f.metadata.get("doc", "")
    if f.metadata.get("choices"):
        doc += " (one of: " + ", ".join(f.metadata["choices"]) + ")"
    if getattr(inner, "_one_of", False):
        doc += " — *one of*"
    return doc.replace("|", "\\|")  # a |r| in the text would end the table cell


def _rows(cls, prefix: str, lines: list):
    """One table row per key of cls, each section's keys after it (``a.b``, ``a.<name>.b``)."""
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        key = f"{prefix}{f.name}"
        inner = _optional_inner(tp) if typing.get_origin(tp) is typing.Union else tp
        lines.append(f"| `{key}` | {_type_name(tp)} | {_default(f)} | {f.metadata.get('unit', '')} | "
                     f"{_meaning(f, inner)} |")
        if typing.get_origin(inner) is dict:
            _rows(typing.get_args(inner)[1], f"{key}.<name>.", lines)
        elif _is_dataclass_type(inner):
            _rows(inner, f"{key}.", lines)


def scene_keys_markdown() -> str:
    lines = ["# Scene keys", "",
             "Generated from `taichi_fsi/config/` by `python -m taichi_fsi.config > docs/scene_keys.md`.",
             "Every key a scene YAML may hold, with its meaning, unit and default. Unknown keys are errors.",
             "Sections marked *one of* take exactly one of their keys.", "",
             "| key | type | default | unit | meaning |", "|---|---|---|---|---|"]
    _rows(SceneConfig, "", lines)
    return "\n".join(lines) + "\n"
