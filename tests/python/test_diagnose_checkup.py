"""The conformance check-up (issue 16): real native tracers through every probe family.

Recall and wrong names are counted per rule (``rules.RULE_OF_MISTAKE``): a tracer's true rules
against the rules the check-up names; a catalogue id named that the tracer does not have is a
wrong name too.
"""

import sys

import pytest

from ceng2mi.compare.native_runner import run_native
from ceng2mi.diagnose.checkup.explain import diagnose_scene
from ceng2mi.diagnose.checkup.run import run_checkup
from ceng2mi.diagnose.rules import RULE_OF_MISTAKE
from ceng2mi.diagnose.variants import native_variant
from render_helpers import REPO

DEMO = REPO / "scenes" / "demo.txt"
# Mistakes of different rules at once, as students make them (no two excluded by native/).
COMBINATIONS = [
    ("ambient-missing", "inverse-distance", "image-flipped"),
    ("round-not-truncate", "shadow-beyond-light", "backface-culling"),
    ("mirror-depth-off-by-one", "phong-reflection-vector", "nearest-not-taken"),
    ("reflection-miss-black", "no-pixel-half", "hits-behind-origin", "sphere-normal-unnormalized"),
]


def checkup_of(exe):
    return run_checkup(lambda path: run_native(exe, path))


def score(checkup, true_ids):
    """(rules named right, true rules, wrong names)."""
    true_rules = {RULE_OF_MISTAKE[m] for m in true_ids}
    named = {f.rule for f in checkup.findings if f.trusted}
    wrong = len(named - true_rules) + len(checkup.mistakes - set(true_ids))
    return len(named & true_rules), len(true_rules), wrong


@pytest.mark.slow
def test_correct_tracer_names_nothing():
    checkup = checkup_of(REPO / "Raytracer")
    assert checkup.findings == [] and checkup.skipped == {}
    d = diagnose_scene(DEMO, run_native(REPO / "Raytracer", DEMO).image, checkup)
    assert d.verdict == "no mistake found" and d.differing == 0


@pytest.mark.slow
def test_catalogue_combinations_recall_and_no_wrong_names():
    hits = total = wrong = 0
    for ids in COMBINATIONS:
        checkup = checkup_of(native_variant(REPO, frozenset(ids)))
        h, t, w = score(checkup, ids)
        hits, total, wrong = hits + h, total + t, wrong + w
        assert w == 0, (ids, [(f.rule.value, f.mistake, f.sentence) for f in checkup.findings])
    assert hits >= 0.8 * total, (hits, total)


@pytest.mark.slow
def test_scene_explained_by_the_checkup_findings():
    ids = frozenset({"ambient-missing", "inverse-distance"})
    exe = native_variant(REPO, ids)
    checkup = checkup_of(exe)
    assert checkup.mistakes == ids
    d = diagnose_scene(DEMO, run_native(exe, DEMO).image, checkup)
    assert d.verdict == "explained", d.to_json()
    assert {f.id for f in d.findings} <= ids and d.unexplained <= 0.05 * d.differing


STUDENT_SCENE = REPO / "scenes" / "shared-materials.txt"  # sample tag order: every tracer reads it


def named_by(checkup, diagnosis):
    """Rule ids and catalogue ids the check-up and the scene's diagnosis name."""
    named = {f.rule.value for f in checkup.findings if f.trusted} | checkup.mistakes
    if diagnosis is not None:
        named |= {f.id for f in diagnosis.findings} | {f.id for f in diagnosis.inputs}
    return named


@pytest.mark.slow
def test_student_style_tracers_recall_and_no_wrong_names(student_tracers):
    """Tracers written apart from the catalogue (tests/student_tracers/, branch i16a): at least
    80 % of their mistakes' rules named, no wrong name, nothing for the correct one."""
    sys.path.insert(0, str(REPO / "tests" / "student_tracers"))
    import students

    found = total = 0
    wrong, report = [], []
    for name, manifest in students.manifests().items():
        exe = student_tracers[name]
        checkup = checkup_of(exe)
        run = run_native(exe, STUDENT_SCENE)
        d = diagnose_scene(STUDENT_SCENE, run.image, checkup) if run.ok else None
        score = students.score(named_by(checkup, d), manifest)
        found += len(score["found"])
        total += len(manifest["mistakes"])
        wrong += [(name, w) for w in score["wrong"]]
        report.append(f"{name}: {len(score['found'])}/{len(manifest['mistakes'])} "
                      f"wrong {score['wrong']} missed {score['missed']}")
        if not manifest["mistakes"]:
            assert checkup.findings == [] and (d is None or d.verdict == "no mistake found")
    assert wrong == [], "\n".join(report)
    assert found >= 0.8 * total, "\n".join(report)
