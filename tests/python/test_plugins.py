"""The Mitsuba plugins as any Python program uses them (ceng2mi_plugins)."""

import subprocess
import sys

import pytest


@pytest.fixture
def mi():
    from ceng2mi.render import set_variant

    return set_variant("llvm_ad_rgb")


def test_plugins_load_and_keep_their_parameters(mi):
    m = mi.load_dict({"type": "ceng2mi_material", "material_id": 7, "ambient": [0.1, 0.2, 0.3],
                      "diffuse": [0.4, 0.5, 0.6], "specular": [0.7, 0.8, 0.9], "phong": 12.5,
                      "mirror": [0.0, 0.25, 0.0]})
    assert (m.material_id, m.ambient, m.phong, m.mirror) == (7, (0.1, 0.2, 0.3), 12.5,
                                                               (0.0, 0.25, 0.0))
    cam = mi.load_dict({"type": "ceng2mi_camera", "position": [0.1, 0.2, 0.3],
                        "gaze": [0, 0, -1], "up": [0, 1, 0], "left": -1.0, "right": 2.0,
                        "bottom": -0.5, "top": 0.25, "near_distance": 1.5,
                        "film": {"type": "hdrfilm", "width": 30, "height": 10}})
    assert cam.position == (0.1, 0.2, 0.3)  # double precision kept
    e, q, du, dv = cam.pixel_geometry()
    assert q == pytest.approx((0.1 - 1.0, 0.2 + 0.25, 0.3 - 1.5))
    assert du == pytest.approx((0.1, 0, 0)) and dv == pytest.approx((0, 0.075, 0))
    integ = mi.load_dict({"type": "ceng2mi_whitted", "max_depth": 3, "lights": "1 2 3 4 5 6; "
                          "0.1 0.2 0.3 7 8 9"})
    assert integ.lights == [((1, 2, 3), (4, 5, 6)), ((0.1, 0.2, 0.3), (7, 8, 9))]


@pytest.mark.parametrize("bad", [
    {"type": "ceng2mi_whitted", "max_depth": -1},
    {"type": "ceng2mi_whitted", "shadow_epsilon": -1.0},
    {"type": "ceng2mi_whitted", "reflection_miss": "white"},
    {"type": "ceng2mi_whitted", "lights": "1 2 3"},
    {"type": "ceng2mi_material"},
    {"type": "ceng2mi_camera", "position": [0, 0, 0], "gaze": [0, 0, -1], "up": [0, 0, 1],
     "left": -1.0, "right": 1.0, "bottom": -1.0, "top": 1.0, "near_distance": 1.0},
    {"type": "ceng2mi_camera", "position": [0, 0, 0], "gaze": [0, 0, -1], "up": [0, 1, 0],
     "left": -1.0, "right": 1.0, "bottom": -1.0, "top": 1.0, "near_distance": 0.0},
], ids=["depth", "epsilon", "miss", "lights", "no-id", "up-parallel", "near-distance"])
def test_bad_parameters_refused_in_the_constructor(mi, bad):
    with pytest.raises(Exception):
        mi.load_dict(bad)


def test_register_again_after_a_variant_change(tmp_path):
    code = """
import mitsuba as mi
mi.set_variant('llvm_ad_rgb')
import ceng2mi_plugins
a = mi.load_dict({'type': 'ceng2mi_material', 'material_id': 1})
mi.set_variant('scalar_rgb')
ceng2mi_plugins.register()
b = mi.load_dict({'type': 'ceng2mi_material', 'material_id': 2})
print(type(a).__module__, type(b).__module__, isinstance(b, mi.BSDF), b.material_id)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[-2:] == ["True", "2"]


def test_import_without_a_variant_says_so(tmp_path):
    proc = subprocess.run([sys.executable, "-c", "import ceng2mi_plugins"], capture_output=True,
                          text=True, cwd=tmp_path)
    assert proc.returncode != 0 and "set a Mitsuba variant" in proc.stderr


def test_a_stock_path_tracer_renders_while_a_ceng2mi_scene_is_alive(mi):
    # Dr.Jit's BSDF calls reach every BSDF instance alive, ours included (diagnose keeps its
    # scenes loaded): ours must answer with initialised values. Black, since ours is unused.
    from ceng2mi.render import load_scene
    from render_helpers import REPO

    held = load_scene(str(REPO / "scenes" / "one-sphere.txt"))
    cornell = mi.load_dict(mi.cornell_box())
    image = mi.render(cornell, spp=1).numpy()
    assert held is not None and image.shape == (256, 256, 3) and image.max() > 0


def test_shared_formulas_agree_on_both_sides(mi):
    """formulas' one home for the sphere root, the shear frame's edge functions, the ray
    offset and ``beside``, run on Dr.Jit Float64 arrays (the kernels) and on numpy (the
    host): the same doubles, bit for bit, except where Dr.Jit's dot product fuses its
    multiply-adds (the sphere's coefficients: within a few roundings; the kernels' margins
    cover that, and the host decides with numpy's)."""
    import drjit as dr
    import numpy as np

    from ceng2mi_plugins import formulas
    from ceng2mi_plugins.geometry import _dot

    rng = np.random.default_rng(17)
    n = 2000
    o, d, centre = (rng.normal(size=(n, 3)) * s for s in (3.0, 1.0, 2.0))
    d /= np.sqrt(_dot(d, d))[:, None]
    radius = rng.uniform(0.1, 3.0, n)
    host = formulas.sphere_roots(_dot, np.sqrt, np.maximum, o, d, centre, radius)
    V = lambda x: mi.Vector3d(x.T)  # noqa: E731
    kernel = formulas.sphere_roots(dr.dot, dr.sqrt, dr.maximum, V(o), V(d), V(centre),
                                   mi.Float64(radius))
    for h, k in zip(host, kernel):
        assert np.allclose(h, np.asarray(k), rtol=1e-12, atol=1e-12, equal_nan=True)
    assert (host[2] > 0).any() and (host[2] < 0).any()  # hits and misses both tried

    az, ax, ay, sx, sy = rng.normal(size=(5, n))
    p = formulas.sheared(az, ax, ay, sx, sy, np.abs)
    q = formulas.sheared(ay, az, ax, sy, sx, np.abs)
    F = mi.Float64
    pk = formulas.sheared(F(az), F(ax), F(ay), F(sx), F(sy), dr.abs)
    qk = formulas.sheared(F(ay), F(az), F(ax), F(sy), F(sx), dr.abs)
    for h, k in zip(formulas.edge_function(p, q), formulas.edge_function(pk, qk)):
        assert np.array_equal(h, np.asarray(k))

    eps, largest, scale, cosine = 1e-9, rng.uniform(0, 1e4, n) ** 3 / 1e12, rng.uniform(0, 1, n), \
        rng.uniform(0, 1, n)
    host = formulas.ray_offset(np.maximum, eps, largest, scale, cosine)
    kernel = formulas.ray_offset(dr.maximum, F(eps), F(largest), F(scale), F(cosine))
    assert np.array_equal(host, np.asarray(kernel))
    assert (host > eps).any() and (host == eps).any()

    # beside: by hand, a triangle of reach 2 about the origin (the centroid), then random
    a, b, c = (np.array([v]) for v in ([2.0, 0, 0], [-1.0, 3 ** 0.5, 0], [-1.0, -3 ** 0.5, 0]))
    points = np.array([[3.9, 0, 0], [0, -4.1, 0], [0, 0, 0]])
    assert formulas.beside(_dot, np.maximum, points, a, b, c).tolist() == [True, False, True]
    a, b, c, points = (rng.normal(size=(n, 3)) for _ in range(4))
    host = formulas.beside(_dot, np.maximum, points, a, b, c)
    kernel = formulas.beside(dr.dot, dr.maximum, V(points), V(a), V(b), V(c))
    assert np.array_equal(host, np.asarray(kernel)) and host.any() and not host.all()


def test_index_sets_are_numpys_set_routines(mi):
    """ceng2mi_plugins.index_sets (sorting, where numpy 2.3+ hashes) gives numpy's answers:
    distinct sorted values, union, membership and difference, on empty, repeated, 2-D and
    wide-range int arrays."""
    import numpy as np

    from ceng2mi_plugins import index_sets

    rng = np.random.default_rng(17)
    cases = [np.zeros(0, dtype=np.int64), np.array([5]), np.array([3, 3, 3]),
             rng.integers(0, 50, (40, 9)), rng.integers(0, 2**40, 3000),
             rng.integers(-5, 5, 100)]
    for a in cases:
        assert np.array_equal(index_sets.unique(a), np.unique(a))
        for b in cases:
            assert np.array_equal(index_sets.union(a, b), np.union1d(a, b))
            assert np.array_equal(index_sets.member(a, b), np.isin(a, b))
            assert np.array_equal(index_sets.difference(a, b), np.setdiff1d(a, b))


def test_exact_edge_signs_are_the_signs_of_the_rational_values(mi):
    """host_tests.exact_edge_signs against Fractions: rays through an edge within rounding,
    exact zeros (a zero direction, an edge of no length), a zero coordinate, and rows whose values span 1e-200 to
    1e4 (the integers are scaled per row)."""
    from fractions import Fraction

    import numpy as np

    from ceng2mi_plugins.host_tests import exact_edge_signs

    rng = np.random.default_rng(11)
    n = 400
    p, q, o = (rng.normal(size=(n, 3)) * rng.choice([1e-200, 1e-3, 1.0, 1e4], size=(n, 1))
               for _ in range(3))
    d = (p + q) / 2 - o + rng.normal(size=(n, 3)) * 1e-15
    d[::9], p[::5, 1], q[::7] = 0.0, 0.0, p[::7]  # (an edge of no length: exactly 0)

    def exact(p, q, o, d):
        p, q, o, d = ([Fraction(c) for c in v] for v in (p, q, o, d))
        a = [p[k] - o[k] for k in range(3)]
        b = [q[k] - o[k] for k in range(3)]
        value = sum(d[k] * (a[(k + 1) % 3] * b[(k + 2) % 3] - a[(k + 2) % 3] * b[(k + 1) % 3])
                    for k in range(3))
        return (value > 0) - (value < 0)

    expected = [exact(*(v[r] for v in (p, q, o, d))) for r in range(n)]
    assert exact_edge_signs(p, q, o, d).tolist() == expected
    assert {-1, 0, 1} <= set(expected)


FAN_AND_A_TRIANGLE = """#BackgroundColor
0 0 0
#MaxRecursionDepth
0
#ShadowRayEpsilon
0.001
#Camera
0 0 5
0 0 -1
0 1 0
-1 1 -1 1
1
8 8
#Material
1
0 0 0
1 1 1
0 0 0
1
0 0 0
#AmbientLight
0 0 0
#VertexList
0 0 0
1 0 0
1 1 0
0 1 0
-1 1 0
2 1 0

#Mesh
1
1
1 2 3
1 3 4
1 4 5

#Triangle
2
1
2 3 6

#Sphere
3
1
1
0.5
"""


def test_triangles_across_edges_share_two_vertices(mi, tmp_path):
    """Geometry.across, against a fan of three triangles and a #Triangle sharing the fan's
    edge 2-3, drawn by hand; and Geometry._by_vertex (a packed np.sort) against a stable
    argsort of the corners."""
    import numpy as np

    from ceng2mi.render.translate import watertight_geometry
    from ceng2mi.scene.parser import parse_file

    path = tmp_path / "fan.txt"
    path.write_text(FAN_AND_A_TRIANGLE)
    geometry = watertight_geometry(parse_file(path))
    across = geometry.across(np.arange(5))
    expected = [{3, 1}, {0, 2}, {1}, {0}, set()]  # (file order: the fan, the #Triangle, the sphere)
    assert [set(row[row >= 0].tolist()) for row in across] == expected
    faces, start = geometry._by_vertex()
    corners = geometry.corners(np.arange(4))[1].ravel()
    order = np.argsort(corners, kind="stable")
    assert faces.tolist() == (order // 3).tolist()
    assert start.tolist() == np.searchsorted(corners[order], np.arange(7)).tolist()


def test_points_are_paired_with_every_box_that_holds_them(mi):
    """boxes.points_in_boxes (a sweep along one axis, by groups of like length) and
    boxes.BoxGrid (a grid of cells) find the pairs that testing every point against every box
    finds: small boxes of a floor grid, one box as wide as the floor, boxes of no width, and
    points on their faces, in several chunks; and with the boxes grown by a reach of each
    point's own."""
    import numpy as np

    from ceng2mi_plugins import boxes

    rng = np.random.default_rng(5)
    lo = rng.uniform(-10, 10, (300, 3)) * [1, 0, 1]
    hi = lo + rng.uniform(0, 0.5, (300, 3)) * [1, 0, 1]
    lo[0], hi[0] = [-10, 0, -10], [10.5, 0, 10.5]  # (the widest)
    hi[1:20] = lo[1:20]
    points = np.concatenate([rng.uniform(-11, 11, (2000, 3)) * [1, 0, 1], lo[:50], hi[:50]])
    every = boxes.in_box(points[:, None], lo, hi)
    pairs = [np.stack(p) for p in boxes.points_in_boxes(points, lo, hi)]
    assert len(pairs) > 1
    found = np.concatenate(pairs, axis=1)
    assert sorted(map(tuple, found.T)) == sorted(map(tuple, np.argwhere(every)))
    # the same from boxes.BoxGrid (cells as large as the median box; the widest swept), and
    # none for a point of NaN
    grid = boxes.BoxGrid(lo, hi)
    assert grid.big.tolist() == [0]
    with_nan = np.concatenate([points, [[np.nan, 0.0, 0.0]]])
    found = np.concatenate([np.stack(p) for p in grid.pairs(with_nan)], axis=1)
    assert sorted(map(tuple, found.T)) == sorted(map(tuple, np.argwhere(every)))
    # boxes grown by a reach of each point's own (a piece of ray around it)
    reach = rng.uniform(0, 0.3, points.shape) * (rng.uniform(size=(len(points), 1)) < 0.5)
    every = boxes.in_box(points[:, None], lo - reach[:, None], hi + reach[:, None])
    found = np.concatenate([np.stack(p) for p in boxes.points_in_boxes(points, lo, hi, reach)],
                           axis=1)
    assert sorted(map(tuple, found.T)) == sorted(map(tuple, np.argwhere(every)))
    assert every.sum() > boxes.in_box(points[:, None], lo, hi).sum()


def test_boundaries_in_two_kernels_are_each_pixels_own_neighbour_tests(mi):
    """near_edges._boundaries (each pair of neighbours compared once, then read back) gives
    what _differs gives, pixel by pixel: random shadow words (only their blocked bits count)
    and primitives against 8 neighbours, reflected hits against 4, on images of 1, 5 and 13
    rows and columns."""
    import drjit as dr
    import numpy as np

    from ceng2mi_plugins import near_edges
    from ceng2mi_plugins.formulas import BLOCKED_BITS

    rng = np.random.default_rng(23)
    seen = [set(), set(), set()]  # (each mask true somewhere and false somewhere)
    for width, height in ((13, 11), (5, 1), (1, 5), (7, 5)):
        n = width * height

        def field(values):
            return mi.UInt32(rng.choice(np.array(values, dtype=np.uint32), n))

        words = [field([0, 1, 1 << 16, 3]), field([0, 2 << 16])]  # (bit 16 up: no say)
        reflected, prims = field([7, 8, 0xFFFFFFFF]), field([1, 2, 3])
        every = dr.arange(mi.UInt32, n)
        w, h = dr.opaque(mi.UInt32, width), dr.opaque(mi.UInt32, height)
        got = near_edges._boundaries(words, reflected, prims, every, w, h)
        shadow = mi.Bool(False)
        for x in words:
            shadow |= near_edges._differs(x & BLOCKED_BITS, every, w, h, near_edges.AROUND8)
        expected = [shadow, near_edges._differs(reflected, every, w, h),
                    near_edges._differs(prims, every, w, h, near_edges.AROUND8)]
        for k, (a, b) in enumerate(zip(got, expected)):
            assert np.array_equal(np.asarray(a), np.asarray(b)), (width, height)
            seen[k] |= set(np.asarray(b).tolist())
    assert seen == [{False, True}] * 3


def test_coplanar_triangles_meet_only_where_their_insides_do(mi):
    """coplanar._insides_meet, against pairs drawn by hand in the plane y = 0: two triangles
    of a grid's square (sharing its diagonal) and two touching at a vertex do not meet; a
    tile over the square, a copy of one triangle and a triangle inside another do. And
    coplanar._contains: which points a triangle holds."""
    import numpy as np
    from ceng2mi_plugins.coplanar import _contains, _insides_meet

    def tri(*xz):
        return [np.array([[x, 0.0, z]]) for x, z in xz]

    lower, upper = tri((0, 0), (1, 0), (1, 1)), tri((0, 0), (1, 1), (0, 1))
    pairs = [(lower, upper, False), (lower, tri((1, 1), (2, 1), (2, 2)), False),
             (lower, tri((0.2, 0.1), (0.9, 0.1), (0.9, 0.8)), True), (lower, lower, True),
             (upper, tri((-1, -1), (3, -1), (-1, 3)), True), (lower, tri((0.5, 0.6), (2, 2), (0, 2)), False)]
    for first, second, meet in pairs:
        found = _insides_meet([np.asarray(v) for v in first], [np.asarray(v) for v in second])
        assert found.tolist() == [meet], (first, second)
    # a triangle holds the points inside it and on its edges, either winding, and no other
    points = np.array([[0.6, 0.0, 0.3], [1.0, 0.0, 1.0], [0.5, 0.0, 0.5], [0.3, 0.0, 0.6]])
    for triangle in (lower, lower[::-1]):
        corners = [np.repeat(v, len(points), axis=0) for v in triangle]
        assert _contains(corners, points).tolist() == [True, True, True, False]
