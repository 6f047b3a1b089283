"""The parser's fastest path (``_regular_body``: the layout programs write) gives the same
numbers, bit for bit, and the same verdicts as the line-by-line reader and the native parser.

Values are checked against Python's ``float()``/``int()`` of each token (correctly rounded,
independent of the code under test); broken lines deep inside a regular body must get the
native tracer's exact message (run for real).
"""

import subprocess

import numpy as np
import pytest

import ceng2mi.scene.blocks as blocks
import ceng2mi.scene.parser as parser
from ceng2mi.scene.errors import SceneError
from render_helpers import PARSER_TEST_HEAD as HEAD
from ceng2mi.scene.list_bodies import regular_body as _regular_body
from ceng2mi.scene.parser import parse_file, parse_text

N = 3000


def _tokens(rng, decimals):
    """N x 3 number tokens with ``decimals`` digits after the dot (a list: per token)."""
    values = rng.normal(scale=10.0 ** rng.integers(-3, 5, size=(N, 3)))
    return [[f"{v:.{d}f}" for v, d in zip(row, drow)] for row, drow in zip(values, decimals)]


def regular_scene(decimals=6, vertex_line=None, face_line=None, k=2345, tail="\n"):
    rng = np.random.default_rng(7)
    dec = np.broadcast_to(decimals, (N, 3)) if np.isscalar(decimals) else decimals
    verts = [" ".join(row) for row in _tokens(rng, dec)]
    verts[10] = "-0.000000 0.000000 -0.5"  # a negative zero keeps its sign
    faces = [f"{a} {b} {c}" for a, b, c in rng.integers(1, N + 1, size=(N, 3)).tolist()]
    if vertex_line is not None:
        verts[k] = vertex_line
    if face_line is not None:
        faces[k] = face_line
    text = HEAD + "#VertexList\n" + "\n".join(verts) + "\n#Mesh\n1\n1\n" + "\n".join(faces)
    return text + tail


def _slow(text):
    """The same file read line by line (both bulk paths switched off)."""
    saved = blocks.regular_body, blocks.bulk_body
    blocks.regular_body = blocks.bulk_body = lambda *args: None
    try:
        return parse_text(text)
    finally:
        blocks.regular_body, blocks.bulk_body = saved


def _python_values(text):
    """Vertices and faces from Python's own float()/int() of every token."""
    lines = text.splitlines()
    v0 = lines.index("#VertexList") + 1
    m0 = lines.index("#Mesh")
    verts = [[float(t) for t in l.split()] for l in lines[v0:m0] if l.strip()]
    faces = [[int(t) for t in l.split()] for l in lines[m0 + 3:] if l.strip()]
    return np.array(verts), np.array(faces)


def _parse_counting_regular(text):
    """parse_text, and how many bodies _regular_body took."""
    taken = []
    saved = blocks.regular_body

    def counting(*args):
        values = saved(*args)
        taken.append(values is not None)
        return values

    blocks.regular_body = counting
    try:
        return parse_text(text), sum(taken)
    finally:
        blocks.regular_body = saved


@pytest.mark.parametrize("decimals", [6, 1, 10, "mixed"])
def test_regular_body_is_exact(decimals):
    if decimals == "mixed":
        decimals = np.random.default_rng(3).integers(1, 10, size=(N, 3))
    text = regular_scene(decimals)
    fast, taken = _parse_counting_regular(text)
    assert taken == 2  # both bodies went the regular way
    verts, faces = _python_values(text)
    # bit for bit, the sign of zero included
    assert fast.vertices.tobytes() == verts.tobytes()
    assert np.array_equal(fast.meshes[0].faces, faces)
    slow = _slow(text)
    assert fast.vertices.tobytes() == slow.vertices.tobytes()
    assert np.array_equal(fast.meshes[0].faces, slow.meshes[0].faces)
    assert np.signbit(fast.vertices[10, 0]) and not np.signbit(fast.vertices[10, 1])


def test_regular_body_is_taken_and_left():
    assert _regular_body(b"1.5 -2.25 .5\n-0.0 7. 3.125\n", "number", 3).tolist() == \
        [[1.5, -2.25, 0.5], [-0.0, 7.0, 3.125]]
    assert _regular_body(b"1 -2 3\n", "integer", 3).tolist() == [[1, -2, 3]]
    # not the regular layout: the other paths decide (same numbers or the exact error)
    for body in [b"1.5 2.5 3\n", b"1.5  2.5 3.5\n", b" 1.5 2.5 3.5\n", b"1.5 2.5 3.5 \n",
                 b"1.5 2.5 3.5\n\n", b"1.5 2.5 3.5", b"1.5 2.5\n3.5 1.5 2.5\n", b"1e5 2.0 3.0\n",
                 b"+1.5 2.5 3.5\n", b"1.5\t2.5 3.5\n", b"1.5 2.5 3.5\r\n", b"- 2.5 3.5\n",
                 b"1.5 2.5 -.\n", b"1.2.3 4.5 6.7\n", b"1.5- 2.5 3.5\n", b"--1.5 2.5 3.5\n",
                 b"0.1234567890123456 1.0 2.0\n"]:
        assert _regular_body(body, "number", 3) is None, body
    for body in [b"1 2 2147483648\n", b"1 2 3.0\n", b"1 2 -\n", b"1 2 3-4\n",
                 b"1 2 99999999999999999999\n"]:
        assert _regular_body(body, "integer", 3) is None, body
    assert _regular_body(b"1 2 -2147483648\n", "integer", 3).tolist() == [[1, 2, -2147483648]]


def test_regular_body_without_final_newline():
    text = regular_scene(tail="")
    fast, slow = parse_text(text), _slow(text)
    assert fast.vertices.tobytes() == slow.vertices.tobytes()
    assert np.array_equal(fast.meshes[0].faces, slow.meshes[0].faces)


@pytest.mark.parametrize("tail", ["\n", "\n\n  \n\n", "\n#Sphere\n1\n1\n1\n0.5\n"],
                         ids=["newline", "blank-lines", "tag-after"])
def test_regular_body_line_numbers(tail):
    # A reference error after the bodies names the right line whichever path read them.
    text = regular_scene(tail=tail) + "#Triangle\n1\n9\n1 2 3\n"
    with pytest.raises(SceneError) as fast:
        parse_text(text)
    with pytest.raises(SceneError) as slow:
        _slow(text)
    assert str(fast.value) == str(slow.value)
    assert "material 9 is not defined" in str(fast.value)


BROKEN = {
    "vertex_two_dots": dict(vertex_line="1.5.3 0.0 0.0"),
    "vertex_lone_minus": dict(vertex_line="- 0.0 0.0"),
    "vertex_minus_dot": dict(vertex_line="-. 0.0 0.0"),
    "vertex_inner_minus": dict(vertex_line="1.0-2.0 0.0 0.0"),
    "vertex_double_minus": dict(vertex_line="--1.0 0.0 0.0"),
    "vertex_count": dict(vertex_line="1.0 2.0"),
    "vertex_four": dict(vertex_line="1.0 2.0 3.0 4.0"),
    "face_minus": dict(face_line="1 2-3 4"),
    "face_lone_minus": dict(face_line="1 - 3"),
    "face_big": dict(face_line="1 2 99999999999999999999"),
    "face_out_of_range": dict(face_line=f"1 {N + 1} 3"),
    "face_negative": dict(face_line="1 -2 3"),
    "face_count": dict(face_line="1 2 3 4"),
}


@pytest.mark.parametrize("case", sorted(BROKEN), ids=sorted(BROKEN))
def test_broken_regular_body_matches_native(case, raytracer, tmp_path):
    scene = tmp_path / f"{case}.txt"
    scene.write_text(regular_scene(**BROKEN[case]))
    with pytest.raises(SceneError) as err:
        parse_file(str(scene))
    proc = subprocess.run([str(raytracer), "-o", str(tmp_path / "o.ppm"), str(scene)],
                          capture_output=True, text=True, errors="replace")
    assert proc.returncode == 2
    assert proc.stderr.strip() == str(err.value)
    assert err.value.line is not None and err.value.line > 2000  # deep in the body


@pytest.mark.parametrize("variant", ["regular", "crlf", "broken-deep", "reference-error"])
def test_mapped_file_parses_as_read(variant, tmp_path, monkeypatch):
    # Big files are mmapped (parser.MAP_FROM_BYTES); every path must read them as it reads
    # bytes: the regular one, np.loadtxt (CRLF), line by line (an error deep in a body).
    text = {"regular": regular_scene(), "crlf": regular_scene().replace("\n", "\r\n"),
            "broken-deep": regular_scene(face_line="1 2.5 3"),
            "reference-error": regular_scene() + "#Triangle\n1\n9\n1 2 3\n"}[variant]
    path = tmp_path / "scene.txt"
    path.write_bytes(text.encode())
    results = []
    for map_from in (0, 1 << 62):  # mapped, then read
        monkeypatch.setattr(parser, "MAP_FROM_BYTES", map_from)
        try:
            scene = parse_file(str(path))
            results.append((scene.vertices.tobytes(), scene.meshes[0].faces.tobytes()))
        except SceneError as e:
            results.append(str(e))
    assert results[0] == results[1]
    assert isinstance(results[0], str) == (variant in ("broken-deep", "reference-error"))
