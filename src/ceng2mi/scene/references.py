"""The cross-checks after the last block: the materials and vertices every primitive names
exist. Of all such errors the first in file order is reported, as the native parser does."""

import numpy as np


def check_references(blocks):
    """Raise the first reference error of the blocks read (a ``BlockReader``), if any."""
    n = sum(len(b) for b in blocks.vertex_blocks)
    errors = []  # (line, message): the first error of each object

    def material_error(tag, obj):
        toks = blocks.tokens[id(obj)]
        if obj.material not in blocks.materials:
            return (obj.material_line, f"{tag} {toks['id'][0]}: material "
                                       f"{toks['material'][0]} is not defined")
        return None

    def vertex_message(tag, obj, token):
        return (f"{tag} {blocks.tokens[id(obj)]['id'][0]}: vertex {token} does not exist "
                f"(the scene has {n} vertices)")

    for s in blocks.spheres:
        e = material_error("#Sphere", s)
        if e is None and not 1 <= s.center <= n:
            e = (s.center_line, vertex_message("#Sphere", s, blocks.tokens[id(s)]["center"][0]))
        if e:
            errors.append(e)
    for t in blocks.triangles:
        e = material_error("#Triangle", t)
        if e is None:
            for tok, k in zip(blocks.tokens[id(t)]["vertices"], t.vertices):
                if not 1 <= k <= n:
                    e = (t.vertices_line, vertex_message("#Triangle", t, tok))
                    break
        if e:
            errors.append(e)
    for m in blocks.meshes:
        e = material_error("#Mesh", m)
        # min/max first: two passes over the faces and no temporaries; the masks only on
        # the error path (a 1M-face mesh: ~3 ms instead of ~10).
        if e is None and len(m.faces) and (m.faces.min() < 1 or m.faces.max() > n):
            bad = (m.faces < 1) | (m.faces > n)
            if bad.any():
                k = int(np.flatnonzero(bad.any(axis=1))[0])
                line, tokens = face_line(blocks.lines, m, k)
                col = int(np.flatnonzero(bad[k])[0])
                e = (line, vertex_message("#Mesh", m, tokens[col]))
        if e:
            errors.append(e)
    if errors:
        line, message = min(errors)
        blocks.error(line, message)


def face_line(lines, mesh, k):
    """(line number, tokens) of the mesh's k-th face, read again from ``lines`` (error path
    only: the bulk readers keep no per-face line numbers)."""
    saved = lines.pos, lines.lineno
    lines.pos, lines.lineno = 0, 0
    try:
        if mesh.face_lines is not None:
            target = int(mesh.face_lines[k])
            while True:
                lineno, tokens = lines.next_nonblank()
                if lineno == target:
                    return lineno, tokens
        while lines.lineno + 1 < mesh._first_face_line:
            lines._raw_line()
        for _ in range(k + 1):
            lineno, tokens = lines.next_nonblank()
        return lineno, tokens
    finally:
        lines.pos, lines.lineno = saved
