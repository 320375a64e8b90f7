"""``python -m taichi_fsi.config > docs/scene_keys.md``: print the scene keys table."""
import sys

from .keys_doc import scene_keys_markdown

sys.stdout.write(scene_keys_markdown())
