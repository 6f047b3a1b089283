"""ceng2mi bench end to end at tiny sizes, and the pieces its findings rest on.

Nothing here asserts on a time: the machine is shared and noisy. What is checked is that every
method ran and was compared with the native reference, and that the numbers are consistent.
"""

import csv
import json
import math
import subprocess

import pytest

from ceng2mi.bench import scenes as gen
from ceng2mi.bench.charts import pareto_front
from ceng2mi.bench.scaling import fit_log
from ceng2mi.bench.stability import first_failure, safe_limit
from ceng2mi.render.exactness import check_float32_range, lights_on_surfaces, scene_radius
from ceng2mi.scene.parser import parse_file

PNG = b"\x89PNG\r\n\x1a\n"


def run_bench(ceng2mi_cmd, *args, timeout=900):
    return subprocess.run([*ceng2mi_cmd, "bench", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def small_scene(tmp_path):
    path = tmp_path / "small.txt"
    path.write_text(gen.base_scene(48).text())
    return path


@pytest.mark.slow  # whole bench runs (13-41 s cold)
def test_bench_csv_holds_every_method(tmp_path, small_scene, ceng2mi_cmd, raytracer):
    out = tmp_path / "out"
    r = run_bench(ceng2mi_cmd, small_scene, "-o", out, "--repeat", "1", "--spp", "1",
                  "--raytracer", raytracer)
    assert r.returncode == 0, r.stderr
    rows = read_rows(out / "results.csv")
    methods = {(row["method"], row["setting"]) for row in rows}
    assert {m for m, _ in methods} == {"native", "ceng2mi", "mitsuba"}
    settings = {s for _, s in methods}
    for wanted in ("1 thread", "llvm_ad_rgb, cold cache", "llvm_ad_rgb, warm cache",
                   "llvm_ad_rgb, precise, warm cache", "scalar_rgb", "physical, 1 spp"):
        assert wanted in settings, settings
    assert len(rows) == 7
    for row in rows:
        assert row["note"] == "", row  # nothing skipped or failed
        assert float(row["wall_s"]) > 0 and float(row["peak_mem_mb"]) > 0
        assert int(row["pixels"]) == 48 * 48
    by = {(row["method"], row["setting"]): row for row in rows}
    # The reference against itself, and the one-thread native run: identical.
    for key in methods:
        if key[0] == "native":
            assert by[key]["psnr_db"] == "inf" and by[key]["pixels_off_gt1"] == "0"
    # ceng2mi is the exact engine: within the project's 0.01 % criterion.
    for key in methods:
        if key[0] == "ceng2mi":
            assert float(by[key]["pct_off_gt1"]) <= 0.01, by[key]
            assert by[key]["kernel_s"] != ""
    # The JIT variant reports its compilation; the physical render is an approximation.
    assert by[("ceng2mi", "llvm_ad_rgb, cold cache")]["compile_s"] != ""
    physical = by[("mitsuba", "physical, 1 spp")]
    assert math.isfinite(float(physical["psnr_db"])) and int(physical["max_diff"]) > 1
    chart = out / "time-vs-error-small.png"
    assert chart.read_bytes()[:8] == PNG
    assert "| small.txt | ceng2mi | llvm_ad_rgb, warm cache |" in r.stdout
    assert "bench: " in r.stderr  # progress lines


@pytest.mark.slow  # whole bench runs (13-41 s cold)
def test_stability_runs_every_sweep(tmp_path, ceng2mi_cmd, raytracer):
    out = tmp_path / "stab"
    r = run_bench(ceng2mi_cmd, "--stability", "--quick", "--size", "24", "-o", out,
                  "--raytracer", raytracer)
    assert r.returncode == 0, r.stderr
    rows = read_rows(out / "stability.csv")
    sweeps = ["scale", "distance", "epsilon", "depth", "grazing", "tiny-triangles",
              "huge-triangles"]
    assert sorted({row["sweep"] for row in rows}) == sorted(sweeps)
    assert {row["setting"] for row in rows} == {
        "llvm_ad_rgb, warm cache", "llvm_ad_rgb, float32 only, warm cache", "scalar_rgb"}
    for row in rows:
        assert row["note"] == "" and row["passes"] in ("True", "False"), row
    summary = json.loads((out / "stability-summary.json").read_text())
    assert sorted(summary) == sorted(sweeps)
    for name in sweeps:
        assert (out / f"stability-{name}.png").read_bytes()[:8] == PNG
    # The tiniest epsilon (1e-8 in a scene ~10 across) breaks float32; 0.1 does not.
    eps = [row for row in rows if row["sweep"] == "epsilon" and "D=1" in row["label"]
           and row["setting"] == "scalar_rgb" and not row["label"].endswith("D=10000")]
    by_value = {float(row["value"]): row for row in eps}
    assert by_value[min(by_value)]["passes"] == "False"
    assert by_value[max(by_value)]["passes"] == "True"


@pytest.mark.slow  # whole bench runs (13-41 s cold)
def test_scaling_runs_both_engines(tmp_path, ceng2mi_cmd, raytracer):
    out = tmp_path / "scal"
    r = run_bench(ceng2mi_cmd, "--scaling", "--quick", "--repeat", "1", "-o", out,
                  "--raytracer", raytracer)
    assert r.returncode == 0, r.stderr
    rows = read_rows(out / "scaling.csv")
    assert {row["method"] for row in rows} == {"native", "ceng2mi"}
    assert {row["sweep"] for row in rows} == {"triangles", "pixels"}
    for row in rows:
        assert row["note"] == "" and float(row["ns_per_ray"]) > 0, row
    tri = sorted(int(row["triangles"]) for row in rows if row["sweep"] == "triangles")
    assert tri[0] < tri[-1]
    fits = json.loads((out / "scaling-fit.json").read_text())
    assert set(fits) == {"triangles", "pixels"} and len(fits["triangles"]) == 2
    for name in ("scaling-triangles.png", "scaling-pixels.png"):
        assert (out / name).read_bytes()[:8] == PNG


def test_unseen_tabulates_both_engines_on_random_scenes(tmp_path, ceng2mi_cmd, raytracer):
    # a relative output folder, as `make bench` gives (the native tracer runs elsewhere)
    r = subprocess.run([*ceng2mi_cmd, "bench", "--unseen", "2", "--first-seed", "5", "-o",
                        "unseen", "--raytracer", str(raytracer)], capture_output=True, text=True,
                       timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "unseen"
    rows = read_rows(out / "unseen.csv")
    assert [row["seed"] for row in rows] == ["5", "6"]
    for row in rows:
        assert row["status"] in ("agrees", "differs") and float(row["native_s"]) > 0, row
        # a scene is kept, with its report images, only where the engines disagree
        kept = (out / "unseen" / f"seed-{row['seed']}.txt").exists()
        assert kept == (row["status"] == "differs") == (int(row["off_by_more"]) > 0)
    assert "random scenes (seeds 5..6)" in (out / "unseen.md").read_text()
    assert (out / "unseen.png").read_bytes()[:8] == PNG
    assert "unseen 2/2: seed 6" in r.stderr


@pytest.mark.parametrize("seed", [0, 13, 22, 31, 55])
def test_random_scenes_agree_with_native(seed, tmp_path, raytracer):
    """A sample of the random scenes ``bench --unseen`` sweeps (docs/bench.md has the sweep):
    eps 0 with mirrors at depth 4 (0); a box, a knife and two intersecting spheres at eps 0
    (13); a huge floor sphere inside an enclosing one (22); two of the aligned scenes, whose
    edges run through pixel-centre rays (31, and 55: 8 pixels off before the decisions took
    the file's objects and all 8 neighbours)."""
    from ceng2mi.bench.methods import Native
    from ceng2mi.bench.unseen import render_seed

    row = render_seed(Native(raytracer), seed, tmp_path)
    assert row["status"] == "agrees", row


def test_random_scenes_are_seeded_and_valid(tmp_path):
    """The same seed, the same file; every scene of 60 parses without a warning, and both
    kinds (aligned and general) and every epsilon come up."""
    from ceng2mi.bench.random_scenes import EPSILONS, generate

    assert generate(7) == generate(7) and generate(7)[0] != generate(8)[0]
    seen = set()
    for seed in range(60):
        text, features = generate(seed)
        (tmp_path / "s.txt").write_text(text)
        scene = parse_file(str(tmp_path / "s.txt"))
        assert scene.warnings == [] and scene.shadow_epsilon == features["eps"], seed
        seen |= {("aligned", features["aligned"]), ("eps", features["eps"])}
    assert seen == {("aligned", 0), ("aligned", 1)} | {("eps", e) for e in EPSILONS}


def test_bench_usage_errors(tmp_path, ceng2mi_cmd):
    r = run_bench(ceng2mi_cmd, "-o", tmp_path / "x")
    assert r.returncode == 2 and "give SCENE files" in r.stderr and "--unseen N" in r.stderr
    assert "Traceback" not in r.stderr
    r = run_bench(ceng2mi_cmd, tmp_path / "missing.txt", "-o", tmp_path / "x")
    assert r.returncode == 2 and "missing.txt" in r.stderr and "Traceback" not in r.stderr
    r = run_bench(ceng2mi_cmd, "--stability", "--sweeps", "nope", "-o", tmp_path / "x")
    assert r.returncode == 2 and "unknown sweep 'nope'" in r.stderr


# ---- the pieces -------------------------------------------------------------------------------

def test_pareto_front_keeps_only_undominated_points():
    points = [(1.0, 5.0), (2.0, 3.0), (3.0, 4.0), (4.0, 0.0), (5.0, 0.0), (0.5, 9.0)]
    assert pareto_front(points) == [(0.5, 9.0), (1.0, 5.0), (2.0, 3.0), (4.0, 0.0)]


def test_startup_reads_each_command_against_the_floor_of_its_own_round(tmp_path):
    """A slow round moves every command alike; the per-round difference cancels it, where a
    difference of medians would not (hand numbers)."""
    from ceng2mi.bench.startup import chart, summary

    walls = {"floor": [0.50, 0.90, 0.52], "ceng2mi render": [0.70, 1.15, 0.73]}
    rows = summary(walls)
    assert rows["floor"]["above_floor_s"] == 0.0
    assert math.isclose(rows["ceng2mi render"]["above_floor_s"], 0.21)  # 0.20, 0.25, 0.21
    assert math.isclose(rows["ceng2mi render"]["median_s"], 0.73)
    chart(tmp_path / "startup.png", rows, "bunny.txt")
    assert (tmp_path / "startup.png").read_bytes().startswith(PNG)


def test_safe_limit_walks_from_the_safe_end():
    pts = [{"value": v, "passes": ok} for v, ok in
           [(1e-8, False), (1e-6, False), (1e-5, True), (1e-3, True), (1e-2, False),
            (1e-1, True)]]
    # 'low': breaks toward small values; from 0.1 down, 1e-2 already fails.
    assert safe_limit(pts, "low") == 1e-1 and first_failure(pts, "low") == 1e-2
    assert safe_limit(pts, "high") is None and first_failure(pts, "high") == 1e-8


def test_fit_log_recovers_a_line():
    xs = [1e3, 1e4, 1e5, 1e6]
    fit = fit_log(xs, [20.0 + 7.0 * math.log10(x) for x in xs])
    assert fit["a"] == pytest.approx(20.0) and fit["b"] == pytest.approx(7.0)
    assert fit["r2"] == pytest.approx(1.0)


def test_sweep_scenes_parse_and_keep_their_values(tmp_path):
    text = gen.set_epsilon(gen.base_scene(16).text(), 3.5e-7)
    (tmp_path / "e.txt").write_text(text)
    scene = parse_file(str(tmp_path / "e.txt"))
    assert scene.shadow_epsilon == 3.5e-7 and scene.warnings == []
    assert len(scene.spheres) == 2 and len(scene.lights) == 2 and scene.face_count == 3
    # Moving the scene moves the camera with it: its reach from the camera stays the same.
    moved = gen.base_scene(16).transform(offset=(1e5, 1e5, 1e5))
    (tmp_path / "m.txt").write_text(moved.text())
    assert scene_radius(parse_file(str(tmp_path / "m.txt"))) == pytest.approx(
        scene_radius(scene), rel=1e-9)


def _scene(tmp_path, text, name="s.txt"):
    (tmp_path / name).write_text(text)
    return parse_file(str(tmp_path / name))


def test_exactness_check_flags_a_too_small_epsilon(tmp_path):
    base = gen.base_scene(16)
    assert check_float32_range(_scene(tmp_path, base.text())) == []
    warnings = check_float32_range(_scene(tmp_path, gen.set_epsilon(base.text(), 1e-6)))
    assert len(warnings) == 1
    assert warnings[0].startswith("warning: #ShadowRayEpsilon 1e-06")
    assert "./Raytracer" in warnings[0]
    # Scaled up 1e4 times with its epsilon kept at 1e-3: out of range.
    big = base.transform(scale=1e4, scale_epsilon=False)
    assert len(check_float32_range(_scene(tmp_path, big.text()))) == 1
    # Precise mode: 1e-6 is fine for this compact scene, but not with a floor reaching 1e5.
    assert check_float32_range(_scene(tmp_path, gen.set_epsilon(base.text(), 1e-6)),
                               precise=True) == []
    huge = gen.sweep_huge_triangles([1e5], 16)[0][1]
    (warning,) = check_float32_range(_scene(tmp_path, huge), precise=True)
    assert "even precise mode" in warning and "./Raytracer" in warning
    # A telephoto view of a tiny scene: pixels under 100 float32 steps wide.
    (_, far), = gen.sweep_tiny_from_afar([1e-5], 128)
    warnings = check_float32_range(_scene(tmp_path, far))
    assert any(w.startswith("warning: a pixel spans") for w in warnings), warnings
    (_, near), = gen.sweep_tiny_from_afar([1e-2], 128)
    assert not any("pixel" in w for w in check_float32_range(_scene(tmp_path, near)))
    # No light and no mirror: no ray starts at p + epsilon, nothing to warn about.
    dark = gen.base_scene(16)
    dark.lights, dark.depth = [], 0
    assert check_float32_range(_scene(tmp_path, gen.set_epsilon(dark.text(), 0.0))) == []


def _lit_floor(light, faces="#Triangle\n1\n1\n1 2 3\n\n#Triangle\n2\n1\n1 3 4\n"):
    """A 2 x 2 floor at y = 0 (two triangles), a sphere of radius 0.25 at (0, 0.5, 0), one
    light at ``light``."""
    return (f"#Camera\n0 2 3\n0 -0.5 -1\n0 1 0\n-1 1 -1 1\n1\n8 8\n\n"
            f"#Material\n1\n0.1 0.1 0.1\n0.5 0.5 0.5\n0.2 0.2 0.2\n10\n0 0 0\n\n"
            f"#PointLight\n1\n{light}\n1000 1000 1000\n\n"
            f"#VertexList\n-1 0 -1\n1 0 -1\n1 0 1\n-1 0 1\n0 0.5 0\n\n"
            f"{faces}\n#Sphere\n1\n1\n5\n0.25\n")


def test_exactness_check_flags_a_light_on_a_surface(tmp_path):
    """A point light on a surface: float32's hit points beside it lie a rounding off that
    surface, and n.l there is that rounding over a tiny distance (render.exactness)."""
    mesh = "#Mesh\n1\n1\n1 2 3\n1 3 4\n"
    for light, faces, on in [("0.3 0 0.2", None, True),      # on the floor's second triangle
                             ("0.3 0 0.2", mesh, True),      # the same floor as a mesh
                             ("0 0.75 0", None, True),       # on top of the sphere
                             ("0.3 0.001 0.2", None, False),  # a millimetre above the floor
                             ("3 0 0", None, False),         # in the floor's plane, off it
                             ("0 0.5 0", None, False)]:      # at the sphere's centre
        args = (light,) if faces is None else (light, faces)
        scene = _scene(tmp_path, _lit_floor(*args))
        assert lights_on_surfaces(scene) == ([1] if on else []), light
        warnings = check_float32_range(scene)
        assert len(warnings) == on and all("point light 1 lies on a surface" in w
                                           for w in warnings), (light, warnings)
        assert check_float32_range(scene, precise=True) == []  # (precise mode shades in double)


def test_render_warns_where_float32_is_not_exact(tmp_path, ceng2mi_cmd):
    """Below the measured epsilon, float32 renders (scalar_rgb, llvm_ad_rgb --precise off)
    warn and name the exact alternative; the default llvm_ad_rgb switches to its precise mode
    there instead (render.wants_precise uses the same check) and has nothing to warn about."""
    scene = tmp_path / "acne.txt"
    scene.write_text(gen.set_epsilon(gen.base_scene(16).text(), 1e-7))

    def render(*extra):
        r = subprocess.run([*ceng2mi_cmd, "render", str(scene), "-o", str(tmp_path / "o.ppm"),
                            *extra], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert (tmp_path / "o.ppm").exists()
        (tmp_path / "o.ppm").unlink()
        return r.stderr

    warning = f"{scene}: warning: #ShadowRayEpsilon 1e-07 is below what float32"
    for extra in (["--variant", "scalar_rgb"], ["--precise", "off"]):
        err = render(*extra)
        assert warning in err and "./Raytracer" in err, err
    # 1e-7 is below precise mode's (conservative) one float32 step of the farthest vertex too.
    err = render()
    assert "below one float32 step" in err and "precise" in err, err
    scene.write_text(gen.set_epsilon(gen.base_scene(16).text(), 3e-6))
    err = render()
    assert "warning" not in err and "precise" in err, err
    # At epsilon 0 (within double rounding) the edge decisions decide every ray leaving a
    # surface as native does: nothing to warn about either (test_render_agreement's
    # zero-epsilon tests hold the image to native's)
    scene.write_text(gen.set_epsilon(gen.base_scene(16).text(), 0.0))
    err = render()
    assert "warning" not in err and "precise" in err, err
    ok = tmp_path / "ok.txt"
    ok.write_text(gen.base_scene(16).text())
    r = subprocess.run([*ceng2mi_cmd, "render", str(ok), "-o", str(tmp_path / "k.ppm"),
                        "--variant", "scalar_rgb"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "warning" not in r.stderr
