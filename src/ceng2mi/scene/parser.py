"""The homework scene format (docs/scene-format.md) into the scene model.

The contract is the native parser's: the same files accepted, the same first error reported with
the same ``FILE:LINE: message``. The pieces: ``lines`` splits the file into numbered lines of
tokens, ``blocks`` reads each tag's block (``list_bodies`` the long vertex and face lists, in
bulk), ``references`` checks what the primitives name; this module walks the tags and builds
the ``Scene``.
"""

import mmap
import os

import numpy as np

from .blocks import DEFAULTS, FIELDS, SINGLETONS, BlockReader
from .errors import SceneError
from .lines import Lines
from .model import Scene
from .references import check_references

# Files from this size are mapped instead of read: the parser reads the OS's cached pages of
# the file in place, where a read() would first copy them all into fresh memory (a 35 MB
# file: 20-25 ms less here). Nothing of the file outlives the parse.
MAP_FROM_BYTES = 1 << 20


def _parse(path, data):
    """The scene in ``data`` (bytes or an mmap), or the first SceneError."""
    lines = Lines(data)
    blocks = BlockReader(path, lines)
    singleton_lines = {}
    while (got := lines.next_nonblank()) is not None:
        lineno, tokens = got
        tag = tokens[0]
        if not tag.startswith("#"):
            blocks.error(lineno, f"expected a tag, found '{tag}'")
        if tag not in FIELDS:
            blocks.error(lineno, f"unknown tag '{tag}'")
        if len(tokens) > 1:
            blocks.error(lineno, f"unexpected '{tokens[1]}' after {tag}")
        if tag in SINGLETONS:
            if tag in singleton_lines:
                blocks.error(lineno, f"{tag} given twice (first at line "
                                     f"{singleton_lines[tag]})")
            singleton_lines[tag] = lineno
        blocks.read_tag(tag, lineno)
    check_references(blocks)
    if blocks.camera is None:
        blocks.error(None, "no #Camera in the scene")
    return _build(blocks)


def _build(blocks):
    scene = Scene(camera=blocks.camera)
    for tag, (attr, default, shown) in DEFAULTS.items():
        if attr in blocks.values:
            setattr(scene, attr, blocks.values[attr])
        else:
            setattr(scene, attr, default)
            scene.warnings.append(f"warning: no {tag}, using {shown}")
    scene.materials = blocks.materials
    scene.lights = blocks.lights
    if len(blocks.vertex_blocks) == 1:  # the usual one #VertexList: no 12 MB copy for 500k
        scene.vertices = blocks.vertex_blocks[0]
    else:
        scene.vertices = (np.concatenate(blocks.vertex_blocks) if blocks.vertex_blocks
                          else np.zeros((0, 3)))
    scene.spheres, scene.triangles, scene.meshes = blocks.spheres, blocks.triangles, blocks.meshes
    for m in scene.meshes:
        if m.face_lines is None:
            # The bulk path keeps no per-face lines; faces are consecutive non-blank lines.
            del m._first_face_line
    return scene


def parse_file(path):
    """Parse a scene file; raises SceneError with the first error, as the native parser does.

    Warnings for missing optional singletons are in ``scene.warnings`` (without the file name);
    print them as ``f"{path}: {w}"``.
    """
    try:
        with open(path, "rb") as f:
            if os.fstat(f.fileno()).st_size < MAP_FROM_BYTES:
                data = f.read()
            else:
                data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as e:
        raise SceneError(path, None, f"cannot read file: {e.strerror or e}") from None
    try:
        return _parse(path, data)
    finally:
        if isinstance(data, mmap.mmap):
            data.close()


def parse_text(text, path="<string>"):
    """Parse a scene given as a string (tests and tools)."""
    return _parse(path, text.encode() if isinstance(text, str) else text)
