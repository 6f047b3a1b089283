"""The procedural scene generator (src/ceng2mi/procedural.py): sound meshes, valid scenes,
and the native tracer agrees with the reference on a small generated one."""

import re
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "src"))

from ceng2mi.scene import procedural  # noqa: E402
from native_tools import read_ppm  # noqa: E402
from reference_tracer import render_reference, to_8bit  # noqa: E402


def check_closed_and_outward(verts, faces):
    # Every edge is used once in each direction (closed, consistently wound) ...
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    forward = {tuple(e) for e in edges.tolist()}
    assert len(forward) == len(edges), "an edge is used twice in the same direction"
    assert all((b, a) in forward for a, b in forward), "an edge has no opposite"
    # ... and counter-clockwise from outside: the normal points away from the centre.
    v0, v1, v2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    normals = np.cross(v1 - v0, v2 - v0)
    centroids = (v0 + v1 + v2) / 3
    assert np.all(np.einsum("ij,ij->i", normals, centroids - verts.mean(axis=0)) > 0)


@pytest.mark.parametrize("rows, cols", [(2, 3), (5, 8), (17, 32)])
def test_uv_sphere(rows, cols):
    verts, faces = procedural.uv_sphere(rows, cols)
    assert len(faces) == 2 * cols * (rows - 1)
    assert np.allclose(np.linalg.norm(verts, axis=1), 1)
    check_closed_and_outward(verts, faces)


def test_blob_has_about_the_asked_triangle_count():
    for n in (1000, 100_000):
        verts, faces = procedural.blob_mesh(n)
        assert abs(len(faces) - n) < 0.05 * n
        check_closed_and_outward(verts, faces)


def test_bunny_mesh_is_course_sized():
    verts, faces = procedural.bunny_mesh()
    assert 4500 <= len(faces) <= 5500
    assert faces.min() == 0 and faces.max() == len(verts) - 1


def test_generated_scene_renders_like_the_reference(release, tmp_path):
    scene = tmp_path / "blob.txt"
    count = procedural.write_mesh_scene(scene, triangles=250, width=40, height=30, lights=2)
    result = release.run("-o", tmp_path / "blob.ppm", scene)
    assert result.returncode == 0, result.stderr
    assert f", {count} triangles, 0 spheres, 2 lights," in result.stderr
    image = release.render(scene, tmp_path)
    assert np.array_equal(image, to_8bit(render_reference(scene)))
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 20


def test_bunny_scene(release, tmp_path):
    scene = tmp_path / "bunny.txt"
    count = procedural.write_bunny_scene(scene)
    result = release.run("-o", tmp_path / "bunny.ppm", scene)
    assert result.returncode == 0, result.stderr
    assert re.search(rf"^Raytracer: 512x512, {count} triangles, 0 spheres, 1 lights,", result.stderr)


def test_run_native_reports_the_summary(release, tmp_path):
    scene = tmp_path / "blob.txt"
    procedural.write_mesh_scene(scene, triangles=2000, width=64, height=48, lights=1)
    run = procedural.run_native(release.exe, scene)
    assert (run["width"], run["height"], run["lights"]) == (64, 48, 1)
    assert run["rays"] >= 64 * 48 and run["wall_s"] > 0 and run["peak_rss_bytes"] > 0


def test_parallel_tree_build_is_clean_and_deterministic(release, asan, tmp_path):
    # Over 50k primitives the top levels of the tree are built on two threads: the sanitizer
    # build must stay silent there, and the image must not depend on the thread count.
    scene = tmp_path / "big.txt"
    procedural.write_mesh_scene(scene, triangles=80_000, width=48, height=36, lights=2)
    image = release.render(scene, tmp_path)
    assert np.array_equal(asan.render(scene, tmp_path), image)
    out = tmp_path / "j1.ppm"
    assert release.run("-q", "-j", "1", "-o", out, scene).returncode == 0
    assert np.array_equal(read_ppm(out), image)
