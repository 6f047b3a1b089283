"""The student-style tracers (tests/student_tracers/): their manifests, the scoring of a
diagnosis against them, and their real binaries."""

import sys
from pathlib import Path

import numpy as np
import pytest

from ceng2mi.compare.native_runner import run_native
from ceng2mi.diagnose.catalogue import CATALOGUE
from ceng2mi.diagnose.rules import RULE_OF_MISTAKE, Rule

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "student_tracers"))
import students  # noqa: E402

CORRECT = "s00-correct"
SCENE = REPO / "scenes" / "shared-materials.txt"  # sample tag order: every tracer reads it
RULE_IDS = {r.value for r in Rule}


def test_each_tracer_has_three_to_six_true_mistakes_with_known_ids():
    manifests = students.manifests()
    assert len(manifests) >= 13 and manifests[CORRECT]["mistakes"] == []
    for name, manifest in manifests.items():
        assert manifest["tracer"] == name
        if name == CORRECT:
            continue
        assert 3 <= len(manifest["mistakes"]) <= 6, name
        for m in manifest["mistakes"]:
            assert m["rule"] in RULE_IDS and set(m["accept"]) <= RULE_IDS - {m["rule"]}, (name, m)
            assert m["what"].endswith("."), (name, m)
            if m["catalogue"] is not None:
                # A catalogue mistake is named under its own rule: that rule must count.
                assert RULE_OF_MISTAKE[m["catalogue"]].value in {m["rule"], *m["accept"]}, (name, m)


def test_every_patch_is_a_real_edit_not_a_mistake_switch():
    for name in students.names():
        added = [line for line in (students.HERE / f"{name}.patch").read_text().splitlines()
                 if line.startswith("+") and not line.startswith("+++")]
        assert (name == CORRECT) == (not added), name
        assert not any("MISTAKE_" in line for line in added), name


MANIFEST = {"mistakes": [
    {"rule": "ambient", "accept": [], "catalogue": None, "what": "Ambient from the origin."},
    {"rule": "mirrors", "accept": ["output"], "catalogue": "clamp-per-bounce", "what": "Clamp."},
    {"rule": "camera", "accept": [], "catalogue": "no-pixel-half", "what": "Corners."},
]}


def test_score_counts_a_rule_or_an_accepted_rule_as_found():
    s = students.score(["ambient", "output"], MANIFEST)
    assert s["recall"] == pytest.approx(2 / 3) and s["wrong"] == []
    assert s["missed"] == ["Corners."]


def test_score_maps_catalogue_ids_to_their_rules():
    s = students.score(["no-pixel-half", "clamp-per-bounce"], MANIFEST)
    assert s["recall"] == pytest.approx(2 / 3) and s["wrong"] == []


def test_score_calls_a_rule_not_broken_and_a_catalogue_id_not_made_wrong():
    # ambient-missing is under a broken rule (it finds the ambient mistake) but is not the
    # tracer's mistake; specular is not broken at all.
    s = students.score(["ambient-missing", "specular"], MANIFEST)
    assert s["recall"] == pytest.approx(1 / 3)
    assert s["wrong"] == ["specular", "ambient-missing"]


def test_score_of_the_correct_tracer_counts_every_name_as_wrong():
    assert students.score([], {"mistakes": []}) == {"recall": 1.0, "found": [], "missed": [],
                                                    "wrong": []}
    assert students.score(["input"], {"mistakes": []})["wrong"] == ["input"]


@pytest.mark.slow  # a cold build compiles about 40 units (minutes on 2 cores); cached after
def test_every_patch_builds_and_changes_the_image_except_the_correct_one(student_tracers, raytracer):
    reference = run_native(raytracer, SCENE)
    assert reference.ok, reference.failure
    assert set(student_tracers) == set(students.names())
    for name, exe in student_tracers.items():
        run = run_native(exe, SCENE)
        assert run.ok, (name, run.failure)  # s01's P3 above maxval too: read, clamped
        changed = int((run.image != reference.image).any(axis=2).sum())
        if name == CORRECT:
            assert changed == 0
        else:
            assert changed > 0, name
    assert np.array_equal(run_native(student_tracers[CORRECT], SCENE).image, reference.image)
