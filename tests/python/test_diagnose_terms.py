"""The term-by-term fit against tracers whose terms are off by a known factor."""

import pytest

from ceng2mi.compare.native_runner import run_native
from ceng2mi.diagnose.terms import fit_terms, render_terms
from ceng2mi.render import render_file
from render_helpers import REPO

SHADING = REPO / "scenes" / "probes" / "shading.txt"


def test_terms_add_up_to_the_correct_image():
    terms, object_map, names = render_terms(SHADING, threads=1)
    full = render_file(SHADING, threads=1).image
    assert abs(sum(terms.values()) - full).max() < 1e-3
    assert {"ambient", "light 1 diffuse", "light 2 specular", "mirror"} <= set(terms)
    assert set(object_map.ravel()) <= set(range(len(names) + 1))


def test_correct_tracer_has_every_weight_one(raytracer):
    assert fit_terms(SHADING, run_native(raytracer, SHADING).image, threads=1) == []


def test_light_at_half_intensity_gives_its_terms_weight_one_half(raytracer, tmp_path):
    # The student's scene: light 1's intensity halved, so both its terms halve exactly.
    lines = SHADING.read_text().splitlines()
    at = lines.index("#PointLight") + 3
    lines[at] = " ".join(str(float(v) / 2) for v in lines[at].split())
    halved = tmp_path / "halved.txt"
    halved.write_text("\n".join(lines) + "\n")
    notes = fit_terms(SHADING, run_native(raytracer, halved).image, threads=1)
    light1 = [n for n in notes if n.term.startswith("light 1")]
    assert light1 and all(n.weight == pytest.approx(0.5, abs=0.05) for n in light1)
    assert all(n.term.startswith("light 1") for n in notes), [n.text for n in notes]


def test_missing_ambient_is_named(tmp_path):
    exe = REPO / "build" / "mistakes" / "Raytracer-ambient-missing"
    if not exe.exists():
        import subprocess

        subprocess.run(["make", "-s", "-C", str(REPO), "build/mistakes/Raytracer-ambient-missing"],
                       check=True)
    notes = fit_terms(SHADING, run_native(exe, SHADING).image, threads=1)
    assert notes and all(n.term == "ambient" and n.weight < 0.3 for n in notes)
    assert "your image has no ambient term" in " ".join(n.text for n in notes)
