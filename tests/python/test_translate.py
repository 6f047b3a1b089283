"""The translator models no more than the scene needs (issue 3, Translator)."""

import numpy as np
import pytest

from ceng2mi.scene.parser import parse_text
from ceng2mi.render.translate import compact, faces_by_material, used_material_ids

SCENE = """#Camera
0 0 5
0 0 -1
0 1 0
-1 1 -1 1
1
20 20
#AmbientLight
10 10 10
#PointLight
1
0 5 5
100 100 100
{materials}
#VertexList
0 0 0
1 0 0
0 1 0
1 1 0
9 9 9
-1 -1 -1
2 2 -3
#Sphere
1
2
7
0.5
#Triangle
1
1
1 2 3
#Triangle
2
3
2 4 3
#Mesh
1
1
2 4 3
4 6 3
#Mesh
2
3
#Mesh
3
4
1 2 3
"""


def material(mid, mirror="0 0 0", diffuse="0.5 0.5 0.5"):
    return f"#Material\n{mid}\n0.1 0.1 0.1\n{diffuse}\n0.2 0.2 0.2\n10\n{mirror}\n"


@pytest.fixture
def model():
    # 5 is unused; 1 and 3 have identical parameters; vertex 5 is unused.
    mats = "".join(material(m) for m in (1, 2, 3, 5)) + material(4, diffuse="0.9 0.1 0.1")
    return parse_text(SCENE.format(materials=mats))


@pytest.fixture
def mi_scene(model):
    from ceng2mi.render import set_variant
    from ceng2mi.render.translate import scene_dict

    mi = set_variant("llvm_ad_rgb")
    return mi.load_dict(scene_dict(model)), mi


def test_faces_grouped_per_material_in_file_order(model):
    groups = faces_by_material(model)
    assert list(groups) == [1, 3, 4]  # order of first use; mesh 2 (no faces) adds nothing
    assert groups[1].tolist() == [[0, 1, 2], [1, 3, 2], [3, 5, 2]]  # triangle 1, then mesh 1
    assert groups[3].tolist() == [[1, 3, 2]]
    assert used_material_ids(model) == [1, 2, 3, 4]  # 5 unused; 2 is the sphere's


def test_compact_keeps_used_vertices_in_order():
    vertices = np.arange(21, dtype=np.float64).reshape(7, 3)
    used, faces = compact(vertices, np.array([[5, 1, 3], [3, 1, 6]]))
    assert used.tolist() == vertices[[1, 3, 5, 6]].tolist()
    assert faces.tolist() == [[2, 0, 1], [1, 0, 3]]
    assert (used[faces] == vertices[[[5, 1, 3], [3, 1, 6]]]).all()


def test_one_mesh_per_material_and_one_sphere(mi_scene):
    scene, mi = mi_scene
    meshes = [s for s in scene.shapes() if isinstance(s, mi.Mesh)]
    spheres = [s for s in scene.shapes() if not isinstance(s, mi.Mesh)]
    assert len(spheres) == 1
    by_material = {m.bsdf().material_id: m for m in meshes}
    assert sorted(by_material) == [1, 3, 4]
    assert by_material[1].face_count() == 3 and by_material[1].vertex_count() == 5
    assert by_material[3].face_count() == 1 and by_material[3].vertex_count() == 3
    assert by_material[4].face_count() == 1 and by_material[4].vertex_count() == 3
    # The camera is at z = 5: coordinates are relative to it (recentred, see translate.py).
    params = mi.traverse(by_material[3])
    positions = np.array(params["vertex_positions"]).reshape(-1, 3)
    assert positions.tolist() == [[1, 0, -5], [0, 1, -5], [1, 1, -5]]
    assert np.array(params["faces"]).tolist() == [0, 2, 1]  # file order 2 4 3 kept


def test_each_material_is_one_distinct_bsdf_with_its_id(mi_scene):
    scene, mi = mi_scene
    bsdfs = {}
    for shape in scene.shapes():
        b = shape.bsdf()
        bsdfs.setdefault(b.material_id, set()).add(id(b))
    assert sorted(bsdfs) == [1, 2, 3, 4]  # identical 1 and 3 not merged, 5 dropped
    ids = {mid: next(iter(v)) for mid, v in bsdfs.items()}
    assert all(len(v) == 1 for v in bsdfs.values())
    assert len(set(ids.values())) == 4
    red = [s.bsdf() for s in scene.shapes() if s.bsdf().material_id == 4][0]
    assert red.diffuse == (0.9, 0.1, 0.1) and red.phong == 10.0


def test_mesh_normal_follows_file_vertex_order(mi_scene):
    # RULES: n = normalize(cross(v2 - v1, v3 - v1)), file order, no flipping. Triangle 1 is
    # (0,0,0) (1,0,0) (0,1,0): n = +z; triangle 2 is (1,0,0) (1,1,0) (0,1,0): also +z.
    scene, mi = mi_scene
    import drjit as dr

    for x, y in ((0.3, 0.1), (0.8, 0.6)):  # (clear of the sloping face 4 6 3)
        for z, dz in ((5.0, -1.0), (-5.0, 1.0)):  # from the front and from behind
            ray = mi.Ray3f(mi.Point3f(x, y, z - 5), mi.Vector3f(0, 0, dz), dr.inf, 0.0,
                           mi.Color0f())
            si = scene.ray_intersect(ray)
            assert bool(si.is_valid()[0])
            assert np.allclose(np.array(si.n).ravel(), [0, 0, 1], atol=1e-6)


def test_sphere_normal_is_outward_radius_vector(mi_scene):
    scene, mi = mi_scene
    import drjit as dr

    # sphere 1: center (2, 2, -3), radius 0.5; hit from +z at the centre line
    o = mi.Point3f(2.1, 2.05, 0.0 - 5)
    ray = mi.Ray3f(o, mi.Vector3f(0, 0, -1), dr.inf, 0.0, mi.Color0f())
    si = scene.ray_intersect(ray)
    p = np.array(o).ravel() + float(si.t[0]) * np.array([0, 0, -1])
    expected = (p - np.array([2, 2, -8])) / 0.5
    assert np.allclose(np.array(si.n).ravel(), expected, atol=1e-5)
