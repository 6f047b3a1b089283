"""ceng2mi on the watertightness torture scenes (scenes/torture/), against the native tracer and
the exact oracle (tests/edge_oracle.py).

ceng2mi decides, as native does (custom_plugins/watertight.py), the primary rays of the pixels
at shape boundaries, the shadow rays at shadow edges and every mirror bounce where the
reflected hits differ (deep_bounces), so on every torture scene no pixel is more than 1 level
off. The
shadow and mirror scenes are also held to "no crack" against the oracle (a mirror showing the
background, a lit dot in a shadow).
"""

import sys

import numpy as np
import pytest

from render_helpers import REPO, bad_pixels, native_image, ours

TORTURE = REPO / "scenes" / "torture"
TORTURE_SCENES = ["floor-grid", "ground-quad", "fan", "closed-box", "knife-edge",
                  "shadow-occluder", "mirror-grid", "mirror-corridor", "mirror-backface-knife",
                  "mirrored-shadow-occluder", "twice-mirrored-shadow-occluder"]


@pytest.mark.parametrize("name", TORTURE_SCENES)
def test_edges_agree_exactly(name, raytracer, tmp_path, rendered):
    from ceng2mi.imageio import to_8bit

    scene = TORTURE / f"{name}.txt"
    bad = bad_pixels(to_8bit(rendered(scene)[0]), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{name}: {int(bad.sum())} pixels more than 1 level off"


@pytest.mark.slow  # about 8 s: 40,000 triangles, every mirror pixel's chain on the host
def test_the_mirror_corridor_agrees_at_zero_epsilon(raytracer, tmp_path, rendered):
    """At epsilon 0 every reflected ray leaves its mirror by rounding, and here native's points
    lie on the grid's edges: a ray may leave its triangle a rounding outside it and hit the
    one across the edge at t ~ 2e-15 (pixel (70, 0)), so the triangles sharing a vertex with
    the surface a ray leaves are candidates too where it leaves near an edge
    (host_tests._decide_rays), and a hit that near is re-traced from further back
    (deep_bounces.nudged). 982 pixels off at 4a3e738, 97 with the own surface alone, 0 now."""
    text = (TORTURE / "mirror-corridor.txt").read_text().splitlines()
    text[text.index("#ShadowRayEpsilon") + 1] = "0"
    scene = tmp_path / "mirror-corridor-eps0.txt"
    scene.write_text("\n".join(text) + "\n")
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


def test_without_the_refinement_the_edges_disagree(raytracer, tmp_path):
    """What the refinement fixes: Embree alone decides the floor grid's edges by rounding."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render.engine import load_scene, render_loaded

    scene = TORTURE / "floor-grid.txt"
    mi_scene = load_scene(scene)[0]
    mi_scene.integrator().watertight = None
    plain = to_8bit(render_loaded(mi_scene)[0])
    assert bad_pixels(plain, native_image(raytracer, scene, tmp_path)).sum() > 1000


def test_mesh_inner_edges_agree_exactly(raytracer, tmp_path, rendered):
    """Inside one shape (the bunny's mesh: one material) the triangles' flat normals show their
    shared edges too: pixel (287, 322) passes 4e-8 * t from the edge of triangles 1691 and 635
    (0-based, file order); native takes 635, Embree 1691 (7 levels brighter). Decided again as
    a seam (near_edges.Tables.near_own_edge), no pixel of the bunny is more than 1 level off."""
    from ceng2mi.scene.procedural import write_bunny_scene

    scene = tmp_path / "bunny-5k.txt"
    write_bunny_scene(scene)
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


def test_an_unseen_aligned_scene_agrees(raytracer, tmp_path, rendered):
    """tests/python/data/aligned-tile-and-knife.txt, a random scene (random_scenes, seed 308):
    a floor grid, a tile and a knife edge whose edges run through pixel-centre rays, one shape
    per material. Pixel (49, 3)'s ray passes 5e-17 inside the tile's border, float32's through
    it to the floor: a neighbour on another object of the file (the tile) makes it a boundary
    pixel, not a seam of the floor's, and as only a diagonal neighbour hits that triangle, the
    candidates are all 8 neighbours' hits. Pixel (24, 22)'s ray meets the knife's ridge,
    an exact tie that native gives to the face hidden behind the other, which no start float32
    can reach: there native's hit is forced (forced_inputs.forced_hits). 2 pixels off before
    (up to 169 levels), 0 now."""
    scene = REPO / "tests" / "python" / "data" / "aligned-tile-and-knife.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("name", ["edge-along-the-border", "aligned-border-row"])
def test_edges_along_the_image_border_agree(name, raytracer, tmp_path, rendered):
    """Edges that run along the border's row (column) of pixel-centre rays, where the
    triangle across the edge is first in the file and hit by no pixel's ray.
    edge-along-the-border.txt (9x9, straight down): a floor inside the image and strips
    beyond it, separate objects of another material listed first; the border's rays meet
    both at the same t, native takes the strip. The host casts float32 rays through the
    centres just outside the image for candidates (host_tests._beyond_border), and tries the
    triangles sharing a vertex with every candidate (a strip's two triangles). 7 pixels off
    before (column 0, up to 24 levels), 0 now. aligned-border-row.txt, a random scene
    (random_scenes, seed 108), one grid: pixel (54, 0) and its neighbours all hit the same
    triangle in float32, so it was no boundary pixel; the border's pixels whose ray passes
    near an edge of their own are looked at now (near_edges.select). 1 pixel off before (148
    levels), 0 now."""
    scene = REPO / "tests" / "python" / "data" / f"{name}.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("name", ["light-on-a-fan-vertex", "light-in-a-floor-plane",
                                  "light-in-a-floor-plane-at-a-shadow",
                                  # (2.5-3 s each: `make test` only)
                                  pytest.param("light-in-a-fans-plane", marks=pytest.mark.slow),
                                  pytest.param("aligned-light-in-a-knifes-plane",
                                               marks=pytest.mark.slow)])
def test_a_light_on_a_surface_agrees(name, raytracer, tmp_path, rendered):
    """Random scenes (random_scenes) with a light on a surface. light-on-a-fan-vertex.txt
    (seed 120): light 2 is a vertex of a fan. Every shadow ray to it meets the fan at the
    light, and which side of the fan's edges it passes there (blocked or not) is rounding, in
    float32 and in native alike: its shadow rays are decided on the host at every lit pixel,
    with the fan's triangles at the light as candidates (LightSurfaces.at_lights), and
    float32's hits at the light name no occluder (shadows._before_the_light). 636 pixels off
    before (up to 255 levels), 0 now. light-in-a-floor-plane.txt (seed 258 at depth 0): light
    2 lies in the floor's plane, so the floor's shadow rays to it run along that plane, and
    meet a leaning grid exactly where its lowest edges stand on the floor; those triangles
    are candidates too. 266 pixels off with the light's own surfaces alone as candidates, 0
    now. light-in-a-floor-plane-at-a-shadow.txt (seed 257, epsilon 0.5): light 2 lies in the
    floor's plane; at the edge of a triangle's shadow on the floor, native's rays pass the
    triangle and reach the light, while every neighbour's float32 ray names the triangle or
    the floor at the light. The floor's plane holds the whole ray (no plane t to tell), and
    a ray stays blocked only where every neighbour's float32 ray named an occluder before
    the light (shadows._before_the_light). 34 pixels off before (the light's highlight missing,
    up to 8 levels), 0 now. light-in-a-fans-plane.txt (seed 585): light 1 lies in a fan's
    plane, off the fan, so the fan's shadow rays to it run along that plane and float32's
    meet the fan by rounding; those rays are decided too, at the pixels on the triangles whose
    plane holds the light (LightSurfaces.in_light_planes). 5 pixels off before (the light's
    highlight missing, up to 3 levels), 0 now. aligned-light-in-a-knifes-plane.txt (seed 511):
    the light lies in the plane of floor triangles and of a knife's ridge; those triangles'
    shadow rays run along the ridge, which native's test meets where float32's rays slip
    through it. The triangles touching a plane that holds the light, between its triangles
    and the light, are candidates of the rays along it (LightSurfaces.plane_candidates). 28
    pixels off before (lit where native is in shadow, up to 254 levels), 0 now."""
    scene = REPO / "tests" / "python" / "data" / f"{name}.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("name", ["zero-epsilon-grid-standing-on-a-floor",
                                  "zero-epsilon-flat-piece-above-a-huge-sphere"])
def test_a_ray_at_epsilon_0_meets_what_lies_by_its_origin(name, raytracer, tmp_path, rendered):
    """Random scenes (random_scenes) at epsilon 0. zero-epsilon-grid-standing-on-a-floor.txt
    (seed 258, depth 6): a leaning grid whose lowest edge stands on the floor. A ray leaving a
    point of that edge starts on the grid and on the floor at once, and native's test meets
    the grid at t ~ 1e-15, though the grid shares no vertex with the floor triangle the ray
    leaves: the primitives whose box holds a ray's origin are its candidates too
    (host_tests._touching). 1 pixel off before (46 levels at (15, 38)), 0 now; seeds 32 and 239
    went to 0 with it. zero-epsilon-flat-piece-above-a-huge-sphere.txt (seed 276): a flat
    triangle 1 mm above a sphere of radius 5000. float32's shadow rays start 3.5 mm off the
    sphere (its roundings), beyond the triangle, and no re-cast names it; native's, at
    epsilon 0, meet it at t = 0.003. What lies in a box around the piece of ray a re-cast
    skips is a candidate too. 2 pixels off before (2 levels), 0 now."""
    scene = REPO / "tests" / "python" / "data" / f"{name}.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


def test_a_light_on_a_surface_is_shaded_in_double(raytracer, tmp_path):
    """tests/python/data/light-on-a-floor-beside-its-hits.txt, a random scene (random_scenes,
    seed 132): the light lies on the floor, 0.009 from the hit point of pixel (20, 22). There
    native's n.l is 1e-14 and the pixel black; float32's hit point lies a rounding off the
    floor, and that rounding over 0.009, times the light's I/d^2 of 2e7, gave 59 levels. Such
    a scene renders in precise mode (render.exactness.lights_on_surfaces): 4 pixels off in
    float32, 0 in precise mode."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render import render_file

    scene = REPO / "tests" / "python" / "data" / "light-on-a-floor-beside-its-hits.txt"
    reference = native_image(raytracer, scene, tmp_path)
    result = render_file(scene)
    assert result.precise
    bad = bad_pixels(to_8bit(result.image), reference)
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"
    assert bad_pixels(ours(scene, precise="off"), reference)[22, 20]  # (the cause, in float32)


@pytest.mark.parametrize("precise", ["auto", "off"])
def test_shadows_seen_in_a_mirror_agree_where_a_pixel_is_traced_again(precise, raytracer,
                                                                     tmp_path):
    """tests/python/data/shadows-in-a-mirror-retraced.txt, a random scene (random_scenes,
    seed 207, depth 2): pixel (24, 36) is traced again because native's shadow at its primary
    hit is not float32's. Its mirror bounce is native's ray from native's hit, and that ray's
    own shadow rays, cast again in the re-trace from a point a rounding away from the first
    render's, met an occluder that the first render's missed: light 4's share of the mirror
    image went. A pixel re-traced for its primary shadows has its bounces' shadows decided
    too (shadows.bounce_answers). 14 pixels off before in precise mode (which --precise
    auto picks: a light lies on a surface), 18 in float32, up to 99 levels; 0 now."""
    scene = REPO / "tests" / "python" / "data" / "shadows-in-a-mirror-retraced.txt"
    bad = bad_pixels(ours(scene, precise=precise), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("precise", ["auto", "off"])
def test_a_retraced_pixel_is_shaded_at_natives_hit_point(precise, raytracer, tmp_path):
    """tests/python/data/highlight-at-a-retraced-hit.txt, a random scene (random_scenes, seed
    299): pixel (49, 42) is traced again because native's shadow of light 2 at its primary hit
    is not float32's. The re-traced ray starts moved into the sphere by 1e-5 of the distance
    (deep_bounces.nudged), so that float32 meets it, and its hit point was that ray's own:
    light 3's highlight (phong 1000) lost 1.5 levels of blue there, 2 levels off in all.
    Now the re-traced hits are shaded at native's point with native's normal
    (forced_inputs._native_surface). Over seeds 0..599: 579 -> 590 scenes agree, 37 -> 16
    pixels off."""
    scene = REPO / "tests" / "python" / "data" / "highlight-at-a-retraced-hit.txt"
    bad = bad_pixels(ours(scene, precise=precise), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


def test_a_knife_standing_on_a_box_agrees(raytracer, tmp_path, rendered):
    """tests/python/data/knife-on-a-box-top.txt, a random scene (random_scenes, seed 453): a
    knife's lower edge lies on a box's top, and pixels (14..16, 9) see that edge. There
    native's rays meet the knife and the top at one t and take the knife, first in the file;
    float32's meet the top, and no neighbour's met the knife: the primitives of other
    objects whose box holds the hit point near an edge of the answer are candidates too
    (host_tests._decide_rays). Pixel (16, 10)'s native ray passes just outside the top and
    meets the knife under it; the host took a triangle further back until what lies just
    behind the plane of a triangle whose edge the ray passed was cast for, found or not
    before. 4 pixels off before (up to 228 levels), 0 now."""
    scene = REPO / "tests" / "python" / "data" / "knife-on-a-box-top.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("name", ["sliver-in-a-fan", "sliver-between-diagonal-neighbours"])
def test_a_sliver_that_no_neighbours_ray_hits_agrees(name, raytracer, tmp_path, rendered):
    """Random scenes (random_scenes, seeds 113 and 332): a fan's thin triangle in front of
    the floor, which native's ray at a pixel meets and float32's slips past; the neighbours'
    rays hit the fan's triangles on either side of it, or one diagonal neighbour's does, and
    none hits the sliver. The triangles across the edges of another object's candidates are
    candidates too (edge_passes.NearestRays, host_tests._decide_rays), and a primitive other
    than a diagonal neighbour's makes a boundary (near_edges._boundaries). 2 and 1 pixels off
    before (up to 150 levels), 0 now."""
    scene = REPO / "tests" / "python" / "data" / f"{name}.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("name", ["tile-on-a-floor", "tile-on-a-floor-in-a-mirror"])
def test_a_tile_lying_on_a_floor_agrees(name, raytracer, tmp_path, rendered):
    """A tile of two triangles lying on a floor of two, in its plane (z-fighting): native's
    ray meets both at one t, nearer by a rounding or first in the file, pixel by pixel, with
    no boundary to find. The rays whose native hit lies where another object's triangle
    overlaps its own in one plane are decided (coplanar.on_overlaps), those overlapping
    triangles among the candidates, and where float32 still takes the other, native's hit is
    forced at that bounce (retrace). tile-on-a-floor.txt: 17 pixels off before (up to 158
    levels); tile-on-a-floor-in-a-mirror.txt, the same seen in a mirror: 30 off before (up to
    124), still 24 with those rays decided but no bounce's hit forced; 0 now."""
    scene = REPO / "tests" / "python" / "data" / f"{name}.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


def test_a_flat_object_on_another_agrees(raytracer, tmp_path, rendered):
    """tests/python/data/aligned-fan-on-a-grid.txt, a random scene (random_scenes, seed 200):
    flat objects in one plane, overlapping. At pixel (48, 48) native's ray meets triangle 210
    (0-based, file order) and float32's, the neighbours' too, triangle 68 of another object
    at the same t: the triangles of other objects in the answer's plane whose box holds the
    hit point are candidates too (coplanar.Coplanar.overlapping). 1 pixel off before (53
    levels), 0 now."""
    scene = REPO / "tests" / "python" / "data" / "aligned-fan-on-a-grid.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


# 9x9 pixels looking straight down, epsilon 0: the centre pixel's ray meets the floor at the
# first light, (0, 0, 0); a second light over the floor, a sphere above it.
LIGHT_AT_A_HIT = """#BackgroundColor
10 10 10

#MaxRecursionDepth
1

#ShadowRayEpsilon
0

#Camera
0 4 0
0 -1 0
0 0 -1
-1.125 1.125 -1.125 1.125
1
9 9

#AmbientLight
20 20 20

#Material
1
0.5 0.5 0.5
0.5 0.5 0.5
0.5 0.5 0.5
10
0 0 0

#PointLight
1
0 0 0
500 500 500

#PointLight
2
1 3 1
8000 8000 8000

#VertexList
-3 0 -3
-3 0 3
3 0 3
3 0 -3
0.5 0.5 0.5

#Mesh
1
1
1 2 3
1 3 4

#Sphere
1
1
5
0.25
"""


def test_a_light_at_a_hit_point_renders(raytracer, tmp_path):
    """A light at (0, 0, 0) on the floor, which the centre pixel's ray (straight down) hits
    exactly: native's shadow ray there is 0/0, NaN, and misses every box of its BVH. At
    epsilon 0 the host decides every lit pixel's shadow rays and stopped on that NaN with a
    traceback; now it takes it as native does (host_tests.triangle_t). That pixel was still
    off (native's NaN, 0 in the image, against float32's hit point 1e-8 from the light,
    white) until the re-traced pixels were shaded at native's own hit point
    (forced_inputs._native_surface): there the light lies exactly, and the NaN is native's."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render import render_file

    scene = tmp_path / "light-at-a-hit.txt"
    scene.write_text(LIGHT_AT_A_HIT)
    bad = bad_pixels(to_8bit(render_file(scene).image), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


def test_a_light_exactly_at_a_hit_point_that_its_term_misses_renders_as_native(raytracer,
                                                                              tmp_path, rendered):
    """tests/python/data/light-on-the-floor-at-a-hit.txt, a random scene (random_scenes, seed
    485): light 2 lies on the floor, exactly at native's hit point of pixel (20, 58). There
    native's term is 0/0 and the pixel black; float32's point is a rounding away, in the
    floor's plane as the light, so its term was 0.3 levels and the pixel went undecided
    (white). A ray whose point lies within AT_LIGHT of a light is decided and, native's point
    on the light, re-traced (formulas.light_matters, shadows.at_a_light). 1 pixel off
    before, 0 now."""
    scene = REPO / "tests" / "python" / "data" / "light-on-the-floor-at-a-hit.txt"
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


def test_a_ray_of_nan_misses_as_natives_does():
    """native/bvh.cpp tests no primitive against a NaN ray (every box test is false)."""
    from ceng2mi_plugins.host_tests import triangle_t

    a, b, c = (np.array([[x, 0.0, z]]) for x, z in ((-1, -1), (1, -1), (0, 1)))
    o, d = np.zeros((1, 3)), np.array([[np.nan, np.nan, np.nan]])
    assert triangle_t(o, d, a, b, c).tolist() == [-1.0]
    assert triangle_t(o + [[0.0, 1.0, 0.0]], np.array([[0.0, -1.0, 0.0]]), a, b, c).tolist() == [1.0]


@pytest.mark.slow  # the bench's 1M-triangle mesh at 1024x1024: about 6 s
def test_the_million_triangle_mesh_agrees(raytracer, tmp_path, rendered):
    """Its triangles are about a pixel. Pixel (890, 381)'s first reflected ray hits, in
    float32, a triangle that native's ray passes just outside: beyond native's own rounding
    band, within float32's. Native hits the one across that edge, which no neighbour's
    reflected ray hit, so the host also tries the triangles sharing a vertex with float32's
    (host_tests._decide_rays): 1 pixel 7 levels off before, none now."""
    from ceng2mi.scene.procedural import BENCH_SCENES

    writer, kwargs, _ = BENCH_SCENES["mesh-1m"]
    scene = tmp_path / "mesh-1m.txt"
    writer(scene, **kwargs)
    bad = bad_pixels(ours(scene, rendered), native_image(raytracer, scene, tmp_path))
    assert bad.sum() == 0, f"{int(bad.sum())} pixels more than 1 level off, first (row, column) {np.argwhere(bad)[0]}"


@pytest.mark.parametrize("name", TORTURE_SCENES + ["../demo", "../mirror-many"])
def test_prefilter_keeps_every_decision(name):
    """The in-kernel pre-filter (near_edges) only drops rays the host decision would leave as
    float32 decided them: with it and without it (every boundary ray decided on the host) the
    images are the same."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render.engine import load_scene, render_loaded

    mi_scene = load_scene(TORTURE / f"{name}.txt")[0]
    filtered = to_8bit(render_loaded(mi_scene)[0])
    mi_scene.integrator().edge_prefilter = False
    assert np.array_equal(to_8bit(render_loaded(mi_scene)[0]), filtered)


def test_prefilter_hands_few_rays_to_the_host():
    """On a course scene almost every boundary ray passes far from any edge: the pre-filter
    hands a handful of the demo's ~15,000 to the host decision. The torture scenes, whose
    edges run through pixel centres, keep thousands."""
    from ceng2mi.render.engine import load_scene, render_loaded

    counts = {}
    for name in ("scenes/demo.txt", "scenes/torture/floor-grid.txt"):
        for prefilter in (True, False):
            mi_scene = load_scene(REPO / name)[0]
            mi_scene.integrator().edge_prefilter = prefilter
            render_loaded(mi_scene)
            counts[name, prefilter] = sum(mi_scene.integrator().edge_counts.values())
    assert counts["scenes/demo.txt", False] > 10000
    assert counts["scenes/demo.txt", True] <= 10
    assert counts["scenes/torture/floor-grid.txt", True] >= 1000


@pytest.mark.slow  # 200x200 probes, decided exactly (12-18 s cold)
def test_mirror_shows_no_crack(exact_colours, rendered):
    """Every mirror pixel whose reflected ray the oracle sends into the grid shows the grid,
    never the background (robust Embree: no ray slips through the grid's shared edges)."""
    allowed = exact_colours("mirror-grid")
    image = ours(TORTURE / "mirror-grid.txt", rendered).reshape(-1, 3)
    grid_colours = {c for a in allowed for c in a if c != (0, 0, 0)}
    through = [k for k, a in enumerate(allowed) if a and a <= grid_colours
               and tuple(int(x) for x in image[k]) == (0, 0, 0)]
    assert not through, f"{len(through)} mirror pixels show the background, first {divmod(through[0], 200)}"


@pytest.mark.slow  # 200x200 probes, decided exactly (12-18 s cold)
def test_shadow_shows_no_crack(exact_colours, rendered):
    """Every floor pixel that the oracle puts in shadow, with all its 8 neighbours in shadow
    too (away from the occluder's silhouette), is in shadow in ceng2mi: no light through the
    occluder's shared edges."""
    sys.path.insert(0, str(REPO / "tests"))
    try:
        from edge_oracle import LIT
    finally:
        sys.path.pop(0)
    allowed = exact_colours("shadow-occluder")
    dark = np.array([LIT not in a and len(a) == 1 for a in allowed]).reshape(200, 200)
    inner = dark.copy()
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            inner[1:-1, 1:-1] &= dark[1 + dj:199 + dj, 1 + di:199 + di]
    inner[0, :] = inner[-1, :] = inner[:, 0] = inner[:, -1] = False
    assert inner.sum() > 10000
    image = ours(TORTURE / "shadow-occluder.txt", rendered)
    shadow = tuple(next(iter(allowed[int(np.flatnonzero(inner.ravel())[0])])))
    lit = [(j, i) for j, i in zip(*np.nonzero(inner)) if tuple(int(x) for x in image[j, i]) != shadow]
    assert not lit, f"{len(lit)} pixels lit through the occluder, first (row, column) {lit[0]}"


def test_without_the_refinement_shadow_and_mirror_edges_disagree(raytracer, tmp_path):
    """What the shadow and mirror decisions fix: with the primary rays' alone (the kernel's
    own shadow and reflected rays) their knife edges are float32's."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render.engine import load_scene, render_loaded

    for name, at_least in (("shadow-occluder", 100), ("mirror-grid", 1000)):
        scene = TORTURE / f"{name}.txt"
        mi_scene = load_scene(scene)[0]
        mi_scene.integrator().edge_decisions = {"primary"}
        plain = to_8bit(render_loaded(mi_scene)[0])
        bad = bad_pixels(plain, native_image(raytracer, scene, tmp_path)).sum()
        assert bad >= at_least, f"{name}: {int(bad)}"


def test_shadow_rays_of_later_bounces_are_decided():
    """twice-mirrored-shadow-occluder shades only bounce 2's hits, whose shadow rays graze the
    occluder's edges: refine decides hundreds of those rays (left to float32 they were 372
    pixels off), while on the demo (depth 4) the pre-filter calls every such ray surely
    decided."""
    from ceng2mi.render.engine import load_scene, render_loaded

    counts = {}
    for name in ("torture/twice-mirrored-shadow-occluder.txt", "demo.txt"):
        mi_scene = load_scene(REPO / "scenes" / name)[0]
        render_loaded(mi_scene)
        counts[name] = mi_scene.integrator().edge_counts
    assert counts["torture/twice-mirrored-shadow-occluder.txt"]["deep shadow"] >= 300
    assert counts["torture/twice-mirrored-shadow-occluder.txt"]["reflected shadow"] == 0
    assert counts["demo.txt"]["deep shadow"] == 0


def test_epsilon_below_rounding_with_mirrors_renders(tmp_path):
    """A shadow epsilon far below rounding (1e-8) with a mirror sphere, float32 only: every lit
    pixel's shadow rays are decided at each bounce's hit, and a bounce with none left to cast
    again casts nothing (an empty cast aborted Dr.Jit: the stability bench found it)."""
    from ceng2mi.bench import scenes
    from ceng2mi.render import render_file

    scene = tmp_path / "base-eps1e-8.txt"
    scene.write_text(scenes.set_epsilon(scenes.base_scene(24).text(), 1e-8))
    image = render_file(scene, precise="off").image
    assert image.shape == (24, 24, 3) and np.isfinite(image).all()


def _reference():
    sys.path.insert(0, str(REPO / "tests"))
    try:
        import reference_tracer
    finally:
        sys.path.pop(0)
    return reference_tracer


@pytest.mark.parametrize("name", ["scenes/demo.txt", "scenes/asymmetric-near-plane.txt",
                                  "scenes/non-square-pixels.txt", "scenes/up-not-perpendicular.txt",
                                  "scenes/torture/floor-grid.txt"])
def test_native_rays_are_the_native_tracers(name):
    """The refinement's primary rays are native's bit for bit (the reference repeats native's)."""
    from ceng2mi.render.engine import set_variant
    from ceng2mi.scene.parser import parse_file

    set_variant()
    from ceng2mi_plugins.geometry import native_rays

    ref = _reference()
    scene = ref.parse(REPO / name)
    o, d = ref.primary_rays(scene)
    camera = parse_file(REPO / name).camera
    o2, d2 = native_rays(camera, np.arange(camera.width * camera.height))
    assert np.array_equal(o, o2) and np.array_equal(d, d2)


def test_refinement_triangle_test_is_the_references():
    """custom_plugins/watertight.triangle_t against the float64 reference's watertight test
    (itself bit-identical to native), on rays through edges and vertices of a triangle fan."""
    from ceng2mi.render.engine import set_variant

    set_variant()
    from ceng2mi_plugins.host_tests import triangle_t

    ref = _reference()
    rng = np.random.default_rng(3)
    centre = np.array([0.05, 0.05, 0.0])
    rim = [centre + [np.cos(a) * 3, np.sin(a) * 3, 0.0] for a in np.linspace(0, 2 * np.pi, 13)[:-1]]
    tris = [(centre, rim[k], rim[(k + 1) % 12]) for k in range(12)]
    # targets on the spokes, at the centre and at random, seen from a few origins
    targets = [centre + (r - centre) * s for r in rim for s in (0.0, 0.25, 0.5, 1.0)]
    targets += list(centre + rng.normal(size=(40, 3)) * [2, 2, 0])
    origins = [np.array([0.0, 0.0, 10.0]), np.array([1.3, -0.7, 4.0]), np.array([-2.0, 3.0, -6.0])]
    o = np.array([e for e in origins for _ in targets])
    d = ref.normalize(np.array([t - e for e in origins for t in targets]))
    shear = ref._Shear(o, d)
    rows = np.arange(len(o))
    for a, b, c in tris:
        geo_t = triangle_t(o, d, np.tile(a, (len(o), 1)), np.tile(b, (len(o), 1)), np.tile(c, (len(o), 1)))
        inside = shear.inside((a, b, c), rows)
        e1, e2 = b - a, c - a
        det = ref.dot(np.tile(e1, (len(o), 1)), ref.cross(d, np.tile(e2, (len(o), 1))))
        t = ref.dot(np.tile(e2, (len(o), 1)), ref.cross(o - a, np.tile(e1, (len(o), 1)))) / det
        expected = np.where(inside & (det != 0) & (t > 0), t, -1.0)
        assert np.array_equal(geo_t, expected)


def test_deep_bounces_are_native_s(raytracer, tmp_path):
    """The mirror corridor (depth 5, edges through where pixel-centre rays meet each bounce):
    float32 Embree decides the bounces after the first by rounding; deep_bounces decides them
    as native does (measured: 1,908 pixels off with the first bounce decided alone)."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render.engine import load_scene, render_loaded

    scene = TORTURE / "mirror-corridor.txt"
    native = native_image(raytracer, scene, tmp_path)
    mi_scene = load_scene(scene)[0]
    image = to_8bit(render_loaded(mi_scene)[0])
    assert bad_pixels(image, native).sum() == 0
    assert mi_scene.integrator().edge_counts["deep"] > 1000  # chains native bent
    mi_scene.integrator().watertight = None
    assert bad_pixels(to_8bit(render_loaded(mi_scene)[0]), native).sum() > 1000
