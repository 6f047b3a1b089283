"""ceng2mi diagnose's search against native tracers with mistakes built in (issue 12's tests).

Every student here is a real binary: ``build/mistakes/Raytracer-<ids>`` (native/'s -DMISTAKE_*
switches, an implementation of each mistake independent of the integrator's), run on the probe
suite as a grader runs it. The expected answer is the set of switches it was built with.
"""

import sys

import pytest

from ceng2mi.diagnose import bench
from ceng2mi.diagnose.bench import build, covering_sample, native_ids, variant_path
from ceng2mi.diagnose.probes import probe_scenes
from ceng2mi.diagnose.search import default_renderer

PROBES = [str(p) for p in probe_scenes()]
# Every test here runs the search over the 7 dense probes (5-23 s each cold, 38 single variants).
pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def mistake_variants():
    """{frozenset of ids: executable} for every single native variant and the combinations."""
    ids = native_ids()
    singles = [frozenset({i}) for i in ids]
    refused = build(singles)
    assert not refused, refused
    # The full seeded sweep (50 combinations) is `make bench-diagnose`; the test runs the
    # fewest of its kind that switch every mistake on at least once.
    combos = covering_sample(ids)
    return {key: variant_path(key) for key in singles + combos}


@pytest.fixture(scope="session")
def probe_renderers():
    return {scene: default_renderer(scene, threads=1) for scene in PROBES}


def diagnose_tracer(exe, renderers):
    return bench.diagnose_tracer(exe, renderers, PROBES)


def test_correct_tracer_gets_no_mistake_found(raytracer, probe_renderers):
    named, diagnoses = diagnose_tracer(raytracer, probe_renderers)
    assert named == set()
    assert [d.verdict for d in diagnoses] == ["no mistake found"] * len(PROBES)


@pytest.mark.parametrize("mistake", native_ids())
def test_each_native_variant_alone_is_named_exactly(mistake, mistake_variants, probe_renderers):
    exe = mistake_variants[frozenset({mistake})]
    named, diagnoses = diagnose_tracer(exe, probe_renderers)
    assert named == {mistake}, [d.to_json() for d in diagnoses if d.differing or d.inputs]
    for d in diagnoses:
        for f in d.findings:  # the share it explains is the share of the differing pixels
            assert 0 < f.pixels <= d.differing and f.share == f.pixels / d.differing


def test_combinations_of_two_and_three_are_named(mistake_variants, probe_renderers):
    combos = [key for key in mistake_variants if len(key) > 1]
    assert set().union(*combos) == set(native_ids())
    rows = bench.sweep(combos, probe_renderers, PROBES, progress=lambda line: None)
    table = "\n".join(f"{'exact' if r['exact'] else 'MISS '}  {r['mistakes']}  ->  "
                      f"{r['named'] or '-'}" for r in rows)
    # The full sweep's bound (95 %: 48 of 50) is make bench-diagnose's. This sample of 18 holds
    # one of each known miss (docs/diagnose-search.md), each naming a subset: float moves the
    # cracks not-watertight opens, and hits-behind-origin hides clamp-per-light's pixels.
    assert sum(r["exact"] for r in rows) >= len(rows) - 2, table
    assert not any(r["substituted"] for r in rows), table


GAMMA_WRAPPER = """#!{python}
# A tracer outside the catalogue: the correct image through a gamma 2.2 curve.
import subprocess, sys
import numpy as np
from ceng2mi.imageio import read_ppm, write_ppm
subprocess.run(["{raytracer}", "-q", "-j", "1", sys.argv[1]], check=True)
image = read_ppm("output.ppm") / 255.0
write_ppm("output.ppm", np.floor(255 * image ** (1 / 2.2)).astype(np.uint8))
"""


def test_mistake_outside_the_catalogue_is_unexplained(tmp_path, raytracer, probe_renderers):
    exe = tmp_path / "gamma-tracer"
    exe.write_text(GAMMA_WRAPPER.format(python=sys.executable, raytracer=raytracer))
    exe.chmod(0o755)
    named, diagnoses = diagnose_tracer(exe, probe_renderers)
    assert named == set(), [d.to_json() for d in diagnoses]
    assert all(d.verdict == "unexplained" for d in diagnoses)
    assert all(d.unexplained > 0.5 * d.differing for d in diagnoses)
