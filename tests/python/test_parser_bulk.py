"""The numpy fast path for big #VertexList / #Mesh bodies gives the line-by-line verdict.

Each case breaks one line deep inside a 3000-line body; the Python parser must report what the
native parser reports (run for real), and valid variants (CRLF, tabs, blank lines, signs,
exponents) must parse to the same numbers as the slow path.
"""

import subprocess

import numpy as np
import pytest

from ceng2mi.scene.errors import SceneError
from render_helpers import PARSER_TEST_HEAD as HEAD
from ceng2mi.scene.list_bodies import bulk_body as _bulk_body
from ceng2mi.scene.parser import parse_file, parse_text

N = 3000


def big_scene(vertex_line=None, face_line=None, k=2345, newline="\n"):
    rng = np.random.default_rng(1)
    verts = [f"{x!r} {y!r} {z!r}" for x, y, z in rng.normal(size=(N, 3)).tolist()]
    faces = [f"{a} {b} {c}" for a, b, c in rng.integers(1, N + 1, size=(N, 3)).tolist()]
    if vertex_line is not None:
        verts[k] = vertex_line
    if face_line is not None:
        faces[k] = face_line
    lines = HEAD.splitlines() + ["#VertexList", *verts, "", "#Mesh", "1", "1", *faces]
    return newline.join(lines) + newline


BROKEN = {
    "vertex_word": dict(vertex_line="1 two 3"),
    "vertex_count": dict(vertex_line="1 2"),
    "vertex_four": dict(vertex_line="1 2 3 4"),
    "vertex_inf": dict(vertex_line="1 1e999 3"),
    "vertex_nan": dict(vertex_line="nan 0 0"),
    "vertex_hex": dict(vertex_line="0x10 0 0"),
    "vertex_comma": dict(vertex_line="1,5 0 0"),
    "vertex_bare_exponent": dict(vertex_line="1e 0 0"),
    "vertex_dot": dict(vertex_line=". 0 0"),
    "face_float": dict(face_line="1 2.0 3"),
    "face_big": dict(face_line="1 2 4294967296"),
    "face_out_of_range": dict(face_line=f"1 {N + 1} 3"),
    "face_zero": dict(face_line="0 1 2"),
    "face_negative": dict(face_line="1 -2 3"),
    "face_plus_token": dict(face_line=f"1 +{N + 7} 3"),
    "face_count": dict(face_line="1 2"),
    "face_tag_like": dict(face_line="1 2 3#"),
    "face_vertical_tab": dict(face_line="1 2\x0b3 4"),
}


@pytest.mark.parametrize("case", sorted(BROKEN), ids=sorted(BROKEN))
def test_broken_body_line_matches_native(case, raytracer, tmp_path):
    scene = tmp_path / f"{case}.txt"
    scene.write_text(big_scene(**BROKEN[case]))
    with pytest.raises(SceneError) as err:
        parse_file(str(scene))
    proc = subprocess.run([str(raytracer), "-o", str(tmp_path / "o.ppm"), str(scene)],
                          capture_output=True, text=True, errors="replace")
    assert proc.returncode == 2
    assert proc.stderr.strip() == str(err.value)
    assert err.value.line is not None and err.value.line > 2000  # deep in the body


@pytest.mark.parametrize("newline", ["\n", "\r\n"], ids=["lf", "crlf"])
def test_valid_big_body_fast_equals_slow(newline):
    text = big_scene(newline=newline)
    text = text.replace("\n1 ", "\n\t+1 ", 5).replace(newline + newline, newline + "  \t" + newline)
    fast = parse_text(text)
    # The same file with the bulk paths switched off: every body read line by line.
    import ceng2mi.scene.blocks as blocks

    saved = blocks.bulk_body, blocks.regular_body
    blocks.bulk_body = blocks.regular_body = lambda *args: None
    try:
        slow = parse_text(text)
    finally:
        blocks.bulk_body, blocks.regular_body = saved
    assert fast.vertices.shape == (N, 3)
    assert np.array_equal(fast.vertices, slow.vertices)
    assert np.array_equal(fast.meshes[0].faces, slow.meshes[0].faces)


def test_bulk_body_rejects_what_it_cannot_judge():
    assert _bulk_body(b"1 2 3\n4 5 6\n", "number", 3).shape == (2, 3)
    assert _bulk_body(b"1 2 3\n4 5\n", "number", 3) is None
    assert _bulk_body(b"1 2 inf\n", "number", 3) is None
    assert _bulk_body(b"1 2 1e999\n", "number", 3) is None
    assert _bulk_body(b"1 2 2147483648\n", "integer", 3) is None
    assert _bulk_body(b"1 2 -2147483648\n", "integer", 3).tolist() == [[1, 2, -2147483648]]
    assert _bulk_body(b"1 2 3.0\n", "integer", 3) is None
    assert _bulk_body(b"\n \t\r\n", "integer", 3).shape == (0, 3)
