"""`ceng2mi export`: the exact round trip, the physical file in plain Mitsuba, broken input."""

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENES = sorted((REPO / "scenes").glob("*.txt"))

# Everything the exact flavour must carry: spheres, triangles, a mesh, two lights, mirrors
# at depth 2, an asymmetric near plane with non-square pixels, a shadow epsilon, a background.
FEATURES = """\
#BackgroundColor
10 20 30
#MaxRecursionDepth
2
#ShadowRayEpsilon
1e-3
#Camera
0.25 1 6
0 -0.1 -1
0 1 0
-0.9 0.6 -0.5 0.7
1.5
72 40
#Material
1
0.1 0.1 0.1
0.8 0.3 0.2
0.5 0.5 0.5
40
0 0 0
#Material
2
0.05 0.05 0.05
0.2 0.2 0.25
0.3 0.3 0.3
10
0.6 0.6 0.6
#AmbientLight
30 30 30
#PointLight
1
-3 5 4
4000 3500 3000
#PointLight
2
4 2 3
1500 2000 2500
#VertexList
-4 -1 -8
4 -1 -8
4 -1 4
-4 -1 4
0 0.2 -2
1.6 0.4 -3
-1.5 3 -6
1.5 3 -6
#Sphere
1
1
5
1
#Sphere
2
2
6
0.6
#Triangle
1
2
1 2 3
#Triangle
2
2
1 3 4
#Mesh
1
1
1 2 7
2 8 7
"""

# Diffuse only (no specular, no mirror, depth 0, black background): the physical flavour's
# best case, where only the pixel filter (antialiasing) and the sampling differ.
DIFFUSE = """\
#BackgroundColor
0 0 0
#MaxRecursionDepth
0
#ShadowRayEpsilon
1e-3
#Camera
0 1 6
0 -0.15 -1
0 1 0
-0.8 0.8 -0.6 0.6
1.4
80 60
#Material
1
0.2 0.2 0.2
0.7 0.5 0.3
0 0 0
1
0 0 0
#Material
2
0.1 0.1 0.1
0.3 0.6 0.4
0 0 0
1
0 0 0
#AmbientLight
40 40 40
#PointLight
1
-2 5 3
3000 3000 3000
#VertexList
-5 -1 -9
5 -1 -9
5 -1 5
-5 -1 5
0 0 -2
#Sphere
1
1
5
1
#Triangle
1
2
1 3 2
#Triangle
2
2
1 4 3
"""


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def run_cli(cmd, *args, cwd=None):
    proc = subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=600)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def mi():
    from ceng2mi.render import set_variant

    return set_variant()


def render_physical(mi, xml):
    """A physical export rendered as plain Mitsuba does: float (H, W, 3), the 0..255 scale."""
    import drjit as dr

    image = mi.render(mi.load_file(str(xml)))
    dr.sync_thread()
    return np.array(image, dtype=np.float64)


# -- exact flavour -------------------------------------------------------------------------------

def test_round_trip_cli_is_byte_identical_and_folder_movable(ceng2mi_cmd, tmp_path):
    scene = write(tmp_path, "features.txt", FEATURES)
    rc, out, err = run_cli(ceng2mi_cmd, "export", scene, "-o", tmp_path / "out" / "scene.xml")
    assert rc == 0, err
    assert "wrote" in out
    # The folder is self-contained: move it, then render the XML from another directory.
    moved = tmp_path / "moved"
    os.rename(tmp_path / "out", moved)
    xml = moved / "scene.xml"
    assert sorted(p.name for p in (moved / "meshes").iterdir()) == [
        "scene_geometry.ply", "scene_mesh_material_1.ply", "scene_mesh_material_2.ply"]
    text = xml.read_text()
    assert 'filename" value="meshes/scene_mesh_material_1.ply"' in text
    assert str(tmp_path) not in text  # no absolute paths
    rc, _, err = run_cli(ceng2mi_cmd, "render", scene, "-o", tmp_path / "txt.ppm", "-q")
    assert rc == 0, err
    rc, _, err = run_cli(ceng2mi_cmd, "render", xml, "-o", tmp_path / "xml.ppm", "-q",
                         cwd=tmp_path.parent)
    assert rc == 0, err
    txt_ppm, xml_ppm = (tmp_path / "txt.ppm").read_bytes(), (tmp_path / "xml.ppm").read_bytes()
    assert txt_ppm == xml_ppm
    # and the image is not trivially empty: the scene is seen
    assert len(set(txt_ppm[20:])) > 20


# Every scene both engines render: bundled, probes, torture (edges through pixel centres), the
# valid corpus (precise mode among them: zero-epsilon-and-depth), tests/python/data and
# generated ones below. `make check` runs a sample: all but the two largest torture scenes
# and, of tests/python/data, the exact ties (aligned scenes, tiles on a floor); `make test` all.
ROUND_TRIP = SCENES + sorted((REPO / "scenes" / "probes").glob("*.txt")) \
    + sorted((REPO / "scenes" / "torture").glob("*.txt")) \
    + sorted((REPO / "tests" / "python" / "data").glob("*.txt"))
SLOW_ROUND_TRIPS = {"mirror-corridor.txt", "mirror-grid.txt"}
EXACT_TIES = ("aligned-", "tile-on-a-floor")
# Where float32 meets two triangles at one t and no decision re-traces the pixel, Embree's pick
# can vary from run to run on a busy machine, and with it the shading point: floats 1e-5
# apart (seed 332's scene, 1 run in 14 under load; the cause inside Embree is not pinned
# down). The PPM's bytes stay identical; these scenes compare those alone.
FLOATS_VARY = EXACT_TIES + ("sliver-between-diagonal-neighbours",)


def _round_trip_is_slow(scene):
    in_data = scene.parent.name == "data" and scene.parent.parent.name == "python"
    return scene.name in SLOW_ROUND_TRIPS or (in_data and not scene.name.startswith(EXACT_TIES))


def assert_round_trip(scene, tmp_path, rendered, floats=True):
    """``render scene.xml`` (the exact export) gives the PPM ``render scene.txt`` gives
    (``rendered``: conftest's), byte for byte: the edge decisions and precise mode included;
    with ``floats``, the unclamped floats too."""
    from ceng2mi import imageio
    from ceng2mi.export import export_file
    from ceng2mi.render import render_file

    files = export_file(scene, tmp_path / "x" / "scene.xml", warn=lambda line: None)
    txt_image, txt_precise = rendered(scene)
    xml = render_file(files[-1])
    assert xml.precise == txt_precise
    imageio.write_ppm(tmp_path / "txt.ppm", imageio.to_8bit(txt_image))
    imageio.write_ppm(tmp_path / "xml.ppm", imageio.to_8bit(xml.image))
    assert (tmp_path / "txt.ppm").read_bytes() == (tmp_path / "xml.ppm").read_bytes()
    # (a NaN where native has one: a light at its hit point)
    assert not floats or np.array_equal(txt_image, xml.image, equal_nan=True)


@pytest.mark.parametrize("scene", [
    pytest.param(s, marks=[pytest.mark.slow] * _round_trip_is_slow(s)) for s in ROUND_TRIP],
    ids=lambda p: f"{p.parent.name}/{p.name}")
def test_round_trip_of_every_scene_is_byte_identical(mi, tmp_path, scene, rendered):
    assert_round_trip(scene, tmp_path, rendered, floats=not scene.name.startswith(FLOATS_VARY))


GENERATED = {
    "bunny-5k-512": (False, lambda p, proc: proc.write_bunny_scene(p)),
    "blob-100k-400": (True, lambda p, proc: proc.write_mesh_scene(p, 100_000, 400, 400, lights=2)),
}


@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.slow] if slow else [])
                                  for n, (slow, _) in sorted(GENERATED.items())])
def test_round_trip_of_generated_scenes(mi, tmp_path, name, rendered):
    from ceng2mi.scene import procedural

    scene = tmp_path / f"{name}.txt"
    GENERATED[name][1](scene, procedural)
    assert_round_trip(scene, tmp_path, rendered)


def test_geometry_file_keeps_every_double(mi, tmp_path):
    """The exact export's geometry file reads back as the Geometry it was written from, bit
    for bit (coordinates that float32 and the camera shift would both round)."""
    from ceng2mi.render.translate import watertight_geometry
    from ceng2mi.scene.parser import parse_file
    from ceng2mi_plugins.geometry import precise_tables, read_file, write_file

    scene = write(tmp_path, "features.txt", FEATURES.replace("0.2 -2", "0.1234567890123456789 -2"))
    model = parse_file(scene)
    geometry = watertight_geometry(model)
    write_file(tmp_path / "g.ply", geometry)
    back = read_file(tmp_path / "g.ply")
    assert back.vertices.tobytes() == geometry.vertices.tobytes()
    assert back.lights.tobytes() == geometry.lights.tobytes()
    assert back.shift.tobytes() == geometry.shift.tobytes() and back.epsilon == geometry.epsilon
    every = np.arange(geometry.starts[-1])
    for a, b in zip(back.prims(every), geometry.prims(every)):
        assert a.tobytes() == b.tobytes()
    assert back.by_shape.keys() == geometry.by_shape.keys()
    for key in geometry.by_shape:
        for a, b in zip(back.by_shape[key], geometry.by_shape[key]):
            assert np.array_equal(a, b)
    for field in ("position", "gaze", "up", "near_plane", "near_distance", "width", "height"):
        assert tuple(np.ravel(getattr(back.camera, field))) == \
            tuple(np.ravel(getattr(model.camera, field)))
    # precise mode's tables: the translator's own, from the scene model
    from ceng2mi.render.translate import scene_dict

    expected = {}
    scene_dict(model, geometry64=expected)
    got = precise_tables(back)
    assert got.keys() == expected.keys()
    for key in expected:
        for a, b in zip(got[key][1:], expected[key][1:]):
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_exact_xml_loads_in_a_plain_program_that_imports_the_plugins(tmp_path, ceng2mi_cmd):
    """The snippet of docs/export.md, run as it is written there."""
    scene = write(tmp_path, "features.txt", FEATURES)
    rc, _, err = run_cli(ceng2mi_cmd, "export", scene, "-o", tmp_path / "out" / "scene.xml")
    assert rc == 0, err
    program = textwrap.dedent("""
        import sys
        import mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
        import ceng2mi_plugins                      # registers our sensor, BSDF, integrator
        scene = mi.load_file("out/scene.xml")
        image = mi.render(scene)                    # (H, W, 3), homework 0..255 scale
        print(image.shape, float(image.numpy().mean()))
    """)
    proc = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    shape, mean = proc.stdout.split(")")
    assert shape == "(40, 72, 3"
    from ceng2mi.render import render_file
    assert float(mean) == pytest.approx(float(render_file(scene).image.mean()), rel=1e-6)


def test_xml_reads_like_the_scene_file(mi, tmp_path):
    from ceng2mi.export import export_file

    scene = write(tmp_path, "features.txt", FEATURES)
    text = export_file(scene, tmp_path / "x" / "s.xml", warn=lambda line: None)[-1].read_text()
    # the file's decimals, not %.17g noise (0.80000000000000004) nor float32 digits
    assert '<vector name="diffuse" x="0.8" y="0.3" z="0.2"/>' in text
    assert '<float name="near_distance" value="1.5"/>' in text
    assert '<float name="shadow_epsilon" value="0.001"/>' in text
    assert "0000000" not in text.replace("0.0000", "")


# -- physical flavour ----------------------------------------------------------------------------

def test_physical_file_renders_in_a_fresh_process_with_mitsuba_only(ceng2mi_cmd, tmp_path):
    scene = write(tmp_path, "features.txt", FEATURES)
    rc, _, err = run_cli(ceng2mi_cmd, "export", scene, "--physical", "--spp", "4",
                         "-o", tmp_path / "phys" / "scene.xml")
    assert rc == 0, err
    # what cannot be expressed is said, one line each
    assert "non-square pixels" in err and "the film is 72 x 58 instead of 72 x 40" in err
    assert all(line.startswith(f"{scene}: warning: ") for line in err.splitlines())
    program = textwrap.dedent("""
        import sys
        import mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
        scene = mi.load_file("phys/scene.xml")
        image = mi.render(scene)
        ours = [m for m in sys.modules if m == "ceng2mi_plugins" or m.split(".")[0] == "ceng2mi"]
        print(ours, image.shape, float(mi.TensorXf(image).numpy().mean()))
    """)
    proc = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("[] (58, 72, 3)"), proc.stdout
    assert float(proc.stdout.split()[-1]) > 5  # lit, not black (0..255 scale)


def test_physical_radiometry_matches_the_homework_at_a_pixel_centre(mi, tmp_path):
    """Light at the camera, sphere straight ahead: at the image centre n.l = n.h = 1, d = 4, so
    the homework colour is ka*Ia + I/d^2 * (kd + ks). Checked per lobe, against that sum."""
    from ceng2mi.export import export_file
    from ceng2mi.scene.parser import parse_file
    from ceng2mi.export.physical import highlight_view_cos

    def centre_value(kd, ks, phong, ka):
        text = textwrap.dedent(f"""\
            #Camera
            0 0 5
            0 0 -1
            0 1 0
            -0.05 0.05 -0.05 0.05
            1
            21 21
            #Material
            1
            {ka} {ka} {ka}
            {kd} {kd} {kd}
            {ks} {ks} {ks}
            {phong}
            0 0 0
            #AmbientLight
            50 50 50
            #PointLight
            1
            0 0 5
            3200 3200 3200
            #VertexList
            0 0 0
            #Sphere
            1
            1
            1
            1
            """)
        scene = write(tmp_path, f"c{kd}{ks}{ka}.txt", text)
        xml = tmp_path / f"c{kd}{ks}{ka}" / "s.xml"
        export_file(scene, xml, physical=True, spp=16, warn=lambda line: None)
        return render_physical(mi, xml)[10, 10], parse_file(scene)

    # diffuse: kd * I/d^2 = 0.5 * 200 = 100, exactly: the point-light scale pi*K*I
    assert centre_value(0.5, 0, 1, 0)[0] == pytest.approx([100, 100, 100], abs=0.3)
    # ambient through the area emitter: ka*Ia = 0.4 * 50
    assert centre_value(0, 0, 1, 0.4)[0] == pytest.approx([20, 20, 20], abs=0.05)
    # Blinn-Phong peak through the Beckmann lobe: ks * I/d^2 = 0.3 * 200 = 60, times the view
    # compensation (the lobe is scaled for the mean cos_o where this sphere's highlight is)
    for phong in (10, 100):
        value, model = centre_value(0, 0.3, phong, 0)
        view_cos, lost = highlight_view_cos(model, 1)
        assert lost == 0
        assert 0.9 < view_cos < 1.0
        assert value == pytest.approx([60 * view_cos] * 3, rel=0.01)


def test_physical_close_to_exact_on_a_diffuse_only_scene(mi, tmp_path):
    from ceng2mi import imageio
    from ceng2mi.export import export_file
    from ceng2mi.render import render_file

    scene = write(tmp_path, "diffuse.txt", DIFFUSE)
    warnings = []
    xml = export_file(scene, tmp_path / "p" / "scene.xml", physical=True, spp=16,
                      warn=warnings.append)[-1]
    assert not [w for w in warnings if "warning:" in w]  # nothing lost in this scene
    exact = imageio.to_8bit(render_file(scene).image).astype(int)
    physical = imageio.to_8bit(render_physical(mi, xml)).astype(int)
    diff = np.abs(physical - exact)
    # Measured (16 spp, K = 1000, seeds 0-2): MAE 0.087-0.090, 0.33 % of pixels off by > 8
    # (silhouette pixels the box filter averages), bias -0.004..-0.008, median 0.
    assert diff.mean() < 0.25
    assert (diff.max(axis=2) > 8).mean() < 0.01
    assert abs((physical - exact).mean()) < 0.1
    assert np.median(diff) == 0


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_both_flavours_of_every_bundled_scene_load(mi, tmp_path, scene):
    from ceng2mi.export import export_file
    from ceng2mi.scene.parser import parse_file

    model = parse_file(scene)
    mesh_groups = len({t.material for t in model.triangles}
                      | {m.material for m in model.meshes if len(m.faces)})
    shapes = len(model.spheres) + mesh_groups
    for physical in (False, True):
        files = export_file(scene, tmp_path / str(physical) / "scene.xml", physical=physical,
                            spp=1, warn=lambda line: None)
        loaded = mi.load_file(str(files[-1]))
        # physical: a material's faces seen from behind are a second mesh (reversed winding)
        assert shapes <= len(loaded.shapes()) <= shapes + physical * mesh_groups
        assert len(loaded.sensors()) == 1
        types = {type(s.bsdf()).__name__ for s in loaded.shapes()}
        if physical:
            assert "HomeworkMaterial" not in types
            assert len([e for e in loaded.emitters() if "Point" in str(e)]) == len(model.lights)
        else:
            assert types <= {"HomeworkMaterial"}


# -- broken input ------------------------------------------------------------------------------

BROKEN = FEATURES.replace("#Sphere\n2\n2\n6\n0.6", "#Sphere\n2\n9\n6\n0.6")


@pytest.mark.parametrize("physical", [False, True])
def test_broken_scene_fails_like_render_and_writes_nothing(ceng2mi_cmd, tmp_path, physical):
    scene = write(tmp_path, "broken.txt", BROKEN)
    rc_r, out_r, err_r = run_cli(ceng2mi_cmd, "render", scene, "-o", tmp_path / "r.ppm")
    flag = ["--physical"] if physical else []
    rc, out, err = run_cli(ceng2mi_cmd, "export", scene, *flag, "-o", tmp_path / "new" / "s.xml")
    assert (rc, out) == (rc_r, out_r) == (2, "")
    assert err == err_r
    assert err.startswith(f"{scene}:") and "material 9 is not defined" in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "new").exists()

    # An existing folder with an older export keeps every byte, and gets no temp leftovers.
    old = tmp_path / "old"
    (old / "meshes").mkdir(parents=True)
    (old / "s.xml").write_text("previous export")
    (old / "meshes" / "s_mesh_material_1.ply").write_bytes(b"previous mesh")
    before = {p: p.read_bytes() for p in old.rglob("*") if p.is_file()}
    rc, _, err2 = run_cli(ceng2mi_cmd, "export", scene, *flag, "-o", old / "s.xml")
    assert rc == 2 and err2 == err_r
    assert {p: p.read_bytes() for p in old.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in old.iterdir()) == ["meshes", "s.xml"]


def test_export_into_an_existing_folder_replaces_only_its_own_files(mi, tmp_path):
    from ceng2mi.export import export_file

    scene = write(tmp_path, "features.txt", FEATURES)
    out = tmp_path / "out"
    (out / "meshes").mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    (out / "meshes" / "other_mesh.ply").write_text("someone else's")
    export_file(scene, out / "a.xml", warn=lambda line: None)
    export_file(scene, out / "b.xml", physical=True, spp=1, warn=lambda line: None)
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert names == ["a.xml", "b.xml", "meshes/a_geometry.ply", "meshes/a_mesh_material_1.ply",
                     # the physical flavour: FEATURES' floor is seen from behind
                     "meshes/a_mesh_material_2.ply", "meshes/b_mesh_material_1.ply",
                     "meshes/b_mesh_material_2_reversed.ply",
                     "meshes/other_mesh.ply", "notes.txt"]
    assert (out / "notes.txt").read_text() == "mine"
    assert mi.load_file(str(out / "a.xml")) and mi.load_file(str(out / "b.xml"))


def test_export_usage_errors(ceng2mi_cmd, tmp_path):
    scene = write(tmp_path, "diffuse.txt", DIFFUSE)
    rc, _, err = run_cli(ceng2mi_cmd, "export", scene, "--spp", "4", "-o", tmp_path / "x.xml")
    assert rc == 2 and "--physical only" in err
    (tmp_path / "taken").write_text("a file")
    rc, _, err = run_cli(ceng2mi_cmd, "export", scene, "-o", tmp_path / "taken" / "x.xml")
    assert rc == 2 and "is not a folder" in err and len(err.splitlines()) == 1
    assert (tmp_path / "taken").read_text() == "a file"


# -- the shared corpus -------------------------------------------------------------------------

CORPUS = REPO / "tests" / "corpus"
INVALID = sorted((CORPUS / "invalid").glob("*.txt"))
VALID = sorted((CORPUS / "valid").glob("*.txt"))


def test_every_broken_corpus_file_is_refused_before_anything_is_written(mi, tmp_path):
    from ceng2mi.scene.errors import SceneError
    from ceng2mi.export import export_file

    assert len(INVALID) > 50
    for path in INVALID:
        line, message = path.with_suffix(".err").read_text().strip().split(": ", 1)
        expected = f"{path}: {message}" if line == "-" else f"{path}:{line}: {message}"
        for physical in (False, True):
            out = tmp_path / f"{path.stem}-{physical}"
            with pytest.raises(SceneError) as err:
                export_file(path, out / "scene.xml", physical=physical, warn=lambda line: None)
            assert str(err.value) == expected
            assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("scene", VALID, ids=lambda p: p.name)
def test_valid_corpus_round_trips_and_its_physical_file_loads(mi, tmp_path, scene):
    from ceng2mi import imageio
    from ceng2mi.export import export_file
    from ceng2mi.render import render_file

    exact = export_file(scene, tmp_path / "e" / "scene.xml", warn=lambda line: None)[-1]
    assert np.array_equal(imageio.to_8bit(render_file(scene).image),
                          imageio.to_8bit(render_file(exact).image))
    physical = export_file(scene, tmp_path / "p" / "scene.xml", physical=True, spp=1,
                           warn=lambda line: None)[-1]
    assert render_physical(mi, physical).shape[2] == 3


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_perspective_rays_are_the_homework_rays(mi, scene):
    """The physical camera against RULES.md's pixel-centre rays computed here in float64."""
    from ceng2mi.scene.parser import parse_file
    from ceng2mi.export.physical import sensor_dict

    model = parse_file(scene)
    cam = model.camera
    warnings = []
    sensor = mi.load_dict(sensor_dict(model, 1, warnings))
    width, height = sensor.film().size()  # the fitted height where pixels are not square
    e, g, up = (np.asarray(x, dtype=np.float64) for x in (cam.position, cam.gaze, cam.up))
    w = -g / np.linalg.norm(g)
    u = np.cross(up, w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    left, right, bottom, top = cam.near_plane
    square = math.isclose((right - left) / cam.width, (top - bottom) / cam.height, rel_tol=1e-9)
    assert bool(warnings) == (not square)
    if not square:
        # what the export can express: square pixels, the same centre and horizontal extent
        assert "non-square pixels" in warnings[0]
        middle, half = (top + bottom) / 2, (right - left) / width * height / 2
        bottom, top = middle - half, middle + half
    q = e - w * cam.near_distance + left * u + top * v
    j, i = np.mgrid[0:height, 0:width]
    s = (q + ((i + 0.5) * (right - left) / width)[..., None] * u
         - ((j + 0.5) * (top - bottom) / height)[..., None] * v)
    expected = (s - e) / np.linalg.norm(s - e, axis=2)[..., None]
    position = mi.Point2f(((i + 0.5) / width).ravel(), ((j + 0.5) / height).ravel())
    ray, _ = sensor.sample_ray(0.0, 0.5, position, mi.Point2f(0.5, 0.5))
    got = np.array(ray.d, dtype=np.float64).reshape(3, -1).T.reshape(height, width, 3)
    angle = np.arctan2(np.linalg.norm(np.cross(got, expected), axis=2),
                       np.einsum("ijk,ijk->ij", got, expected))
    assert angle.max() < 5e-7  # float32 directions (measured 1.1e-7 .. 1.3e-7)
    # rays start at the near clip plane, a hair in front of the eye (the homework: at the eye)
    start = np.array(ray.o, dtype=np.float64).reshape(3, -1).T - e
    near_clip = sensor_dict(model, 1, [])["near_clip"]
    assert np.linalg.norm(start, axis=1).max() < 2 * near_clip + 1e-6 * (1 + np.abs(e).max())


def test_export_does_not_depend_on_the_variant(tmp_path):
    """Export renders nothing: scalar_rgb (its fallback without libLLVM) writes the same bytes."""
    scene = write(tmp_path, "features.txt", FEATURES)
    program = textwrap.dedent("""
        import sys
        from ceng2mi.export import export_file
        for physical in (False, True):
            export_file(sys.argv[1], f"{sys.argv[3]}/{physical}/s.xml", physical=physical,
                        variant=sys.argv[2], warn=lambda line: None)
    """)
    for variant in ("llvm_ad_rgb", "scalar_rgb"):
        subprocess.run([sys.executable, "-c", program, str(scene), variant,
                        str(tmp_path / variant)], check=True, timeout=600)
    files = sorted(p.relative_to(tmp_path / "llvm_ad_rgb")
                   for p in (tmp_path / "llvm_ad_rgb").rglob("*") if p.is_file())
    assert len(files) == 2 + 3 + 2  # 2 XML, 2 exact meshes + the geometry, 2 physical meshes
    for rel in files:
        assert (tmp_path / "llvm_ad_rgb" / rel).read_bytes() == \
            (tmp_path / "scalar_rgb" / rel).read_bytes(), rel


def test_blend_weights_add_the_lobes_exactly(mi):
    """blendbsdf mixes; with each lobe scaled by 1/weight the mix is the plain sum of the lobes
    (checked against the lobes evaluated one by one, for the front and the back side)."""
    from ceng2mi.export.physical import _blinn_phong_alpha, back_side_bsdf, material_bsdf, two_sided
    from ceng2mi.scene.model import Material

    m = Material(1, (0.1, 0.1, 0.1), (0.7, 0.4, 0.2), (0.5, 0.5, 0.3), 20, (0.3, 0.3, 0.3))
    k, glossy = 1.3, [0.2, 0.2, 0.12]
    bsdf, clipped = material_bsdf(m, k, glossy, m.mirror)
    assert not clipped
    mixed = mi.load_dict(two_sided(bsdf, back_side_bsdf(m.mirror)))
    diffuse = mi.load_dict({"type": "diffuse", "reflectance": {
        "type": "rgb", "value": [c / k for c in m.diffuse]}})
    rough = mi.load_dict({"type": "roughconductor", "material": "none",
                          "distribution": "beckmann", "alpha": _blinn_phong_alpha(m.phong),
                          "specular_reflectance": {"type": "rgb",
                                                   "value": [c / k for c in glossy]}})
    si = mi.SurfaceInteraction3f()
    si.p = mi.Point3f(0, 0, 0)
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(si.n)
    def unit(*xyz):
        return mi.Vector3f(*[float(c) for c in np.array(xyz) / np.linalg.norm(xyz)])

    si.wi = unit(0.3, 0.1, 0.95)
    ctx = mi.BSDFContext()
    for wo in ([0.1, -0.4, 0.9], [-0.3, -0.1, 0.95], [0.6, 0.2, 0.3]):
        wo = unit(*wo)
        got = np.array(mixed.eval(ctx, si, wo)).ravel()
        want = (np.array(diffuse.eval(ctx, si, wo)).ravel()
                + np.array(rough.eval(ctx, si, wo)).ravel())
        assert got == pytest.approx(want, rel=1e-5)
    # the back side: no light from that side, only the (delta) mirror
    back = mi.SurfaceInteraction3f(si)
    back.wi = unit(0.3, 0.1, -0.95)
    assert np.array(mixed.eval(ctx, back, mi.Vector3f(0.1, 0.1, -0.99))).max() == 0
    sample, weight = mixed.sample(ctx, back, 0.99, mi.Point2f(0.5, 0.5))
    assert np.array(weight).ravel() == pytest.approx([0.3, 0.3, 0.3], rel=1e-6)


def test_ceng2mi_render_renders_the_physical_file_too(ceng2mi_cmd, tmp_path):
    """The physical file is in the homework's 0..255 scale, so `ceng2mi render` gives a PPM
    that compares directly with the exact one."""
    from ceng2mi import imageio

    scene = write(tmp_path, "diffuse.txt", DIFFUSE)
    rc, _, err = run_cli(ceng2mi_cmd, "export", scene, "--physical", "--spp", "16",
                         "-o", tmp_path / "p" / "scene.xml")
    assert rc == 0, err
    for source, out in ((scene, "exact.ppm"), (tmp_path / "p" / "scene.xml", "physical.ppm")):
        rc, _, err = run_cli(ceng2mi_cmd, "render", source, "-o", tmp_path / out, "-q")
        assert rc == 0, err
    diff = np.abs(imageio.read_ppm(tmp_path / "physical.ppm").astype(int)
                  - imageio.read_ppm(tmp_path / "exact.ppm").astype(int))
    assert diff.mean() < 0.25 and np.median(diff) == 0
