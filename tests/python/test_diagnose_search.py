"""ceng2mi diagnose's search against native tracers with mistakes built in (issue 12's tests).

Every student here is a real binary: ``build/mistakes/Raytracer-<ids>`` (native/'s -DMISTAKE_*
switches, an implementation of each mistake independent of the integrator's), run on the probe
suite as a grader runs it. The expected answer is the set of switches it was built with.
"""

import random
import re
import subprocess
import sys

import pytest

from ceng2mi.compare.native_runner import run_native
from ceng2mi.diagnose.catalogue import CATALOGUE
from ceng2mi.diagnose.inputs import student_image
from ceng2mi.diagnose.probes import probe_scenes
from ceng2mi.diagnose.search import default_renderer, diagnose_suite
from render_helpers import REPO

PROBES = [str(p) for p in probe_scenes()]
COMBINATION_SEED = 12
COMBINATIONS = 50  # half of two mistakes, half of three


def native_ids():
    """The catalogue's ids native/ has a switch for (as the Makefile finds them)."""
    text = "".join(p.read_text() for p in sorted((REPO / "native").glob("*.[ch]*")))
    macros = set(re.findall(r"MISTAKE_[A-Z0-9_]+", text))
    return [m.id for m in CATALOGUE.values() if m.macro in macros]


def variant_path(ids):
    return REPO / "build" / "mistakes" / f"Raytracer-{'+'.join(sorted(ids))}"


def build(targets):
    """make -j2 the variants; {target: None, or the reason native/ refuses it}."""
    paths = [str(variant_path(ids).relative_to(REPO)) for ids in targets]
    subprocess.run(["make", "-s", "-k", "-j2", "-C", str(REPO), "Raytracer", *paths],
                   capture_output=True, text=True)
    refused = {}
    for ids, path in zip(targets, paths):
        if not (REPO / path).exists():
            proc = subprocess.run(["make", "-s", "-C", str(REPO), path], capture_output=True,
                                  text=True)
            lines = (proc.stderr or proc.stdout).strip().splitlines()
            refused[ids] = next((line for line in lines if "#error" in line),
                                lines[-1] if lines else "not built")
    return refused


def sample_combinations(ids):
    """COMBINATIONS sets of 2 and 3 ids (fixed seed), half of each size, every one a native
    variant that builds (native/ refuses with #error pairs that exclude each other)."""
    rng = random.Random(COMBINATION_SEED)
    chosen, refused = [], {}
    for size, count in ((2, COMBINATIONS // 2), (3, COMBINATIONS - COMBINATIONS // 2)):
        kept = []
        while len(kept) < count:
            wanted = []
            while len(wanted) < count - len(kept):
                combo = frozenset(rng.sample(ids, size))
                if combo not in kept and combo not in wanted and combo not in refused:
                    wanted.append(combo)
            failed = build(wanted)
            refused.update(failed)
            kept.extend(c for c in wanted if c not in failed)
        chosen.extend(kept)
    return chosen, refused


@pytest.fixture(scope="session")
def mistake_variants():
    """{frozenset of ids: executable} for every single native variant and the combinations."""
    ids = native_ids()
    singles = [frozenset({i}) for i in ids]
    refused = build(singles)
    assert not refused, refused
    combos, _ = sample_combinations(ids)
    return {key: variant_path(key) for key in singles + combos}


@pytest.fixture(scope="session")
def probe_renderers():
    return {scene: default_renderer(scene, threads=1) for scene in PROBES}


def diagnose_tracer(exe, renderers):
    """(the set of mistakes named over the suite, [Diagnosis]) for a tracer, as the command
    runs it: its image of each probe, the search, the input-side checks."""
    def tracer(path):
        return run_native(exe, path)

    cases = []
    for scene in PROBES:
        run, base = student_image(tracer, scene)
        assert run.ok, f"{exe.name} on {scene}: {run.failure}"
        cases.append((scene, run.image, renderers[scene], base))
    diagnoses = diagnose_suite(cases, tracer=tracer, progress=lambda line: None)
    return {m for d in diagnoses for m in d.mistakes}, diagnoses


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


def test_combinations_of_two_and_three_are_named(mistake_variants, probe_renderers, capsys):
    combos = [key for key in mistake_variants if len(key) > 1]
    assert len(combos) == COMBINATIONS
    exact, substituted, rows = 0, [], []
    for combo in combos:
        named, _ = diagnose_tracer(mistake_variants[combo], probe_renderers)
        exact += named == combo
        if (named - combo) and (combo - named):
            substituted.append((sorted(combo), sorted(named)))
        rows.append(f"{'exact' if named == combo else 'MISS ':5}  {'+'.join(sorted(combo))}"
                    f"  ->  {'+'.join(sorted(named)) or '-'}")
    with capsys.disabled():
        print(f"\ncombinations named exactly: {exact} / {len(combos)}", file=sys.stderr)
        print("\n".join(rows), file=sys.stderr)
    assert exact >= 0.95 * len(combos), "\n".join(rows)
    assert not substituted, substituted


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
