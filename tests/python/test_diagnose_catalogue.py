"""The mistake catalogue (issue 12): its entries, the integrator's check of its switch, and the
probe suite's signature matrix: every mistake that changes pixels changes some on a probe, and no
two mistakes (nor a mistake and none) change them alike."""

import numpy as np
import pytest

from ceng2mi.diagnose.bench import native_ids
from ceng2mi.diagnose.catalogue import CATALOGUE, ENGINES, ids, parse_ids, variant_name
from ceng2mi.diagnose.probes import probe_scenes, rendering_ids, signature_matrix, signatures
from ceng2mi.diagnose.variants import VariantRenderer
from render_helpers import REPO

# The team's table (TEAM.md, issue 12), in its order: the catalogue holds at least these.
TEAM_TABLE = """round-not-truncate no-clamp clamp-per-light clamp-per-bounce specular-gated
phong-reflection-vector light-dir-unnormalized half-vector-unnormalized sphere-normal-unnormalized
inverse-distance ambient-per-light ambient-missing ambient-missing-in-reflections backface-culling
two-sided-lighting nearest-not-taken hits-behind-origin not-watertight shadow-offset-normal
no-shadow-offset shadow-beyond-light one-shadow-all-lights reflection-offset-normal no-pixel-half
image-flipped image-mirrored basis-unnormalized square-pixels mirror-depth-off-by-one
reflection-miss-black float-precision crlf-unsupported needs-final-newline needs-blank-lines
tags-in-order tabs-unsupported ids-from-one singleton-required""".split()
RULES_SECTIONS = ("Camera", "Intersection", "Normals", "Shading", "Shadows", "Mirrors", "Output",
                  "Input that is not a valid scene")


def test_catalogue_holds_the_team_table_in_order():
    in_table = [m for m in CATALOGUE if m in TEAM_TABLE]
    assert in_table == TEAM_TABLE
    assert len(CATALOGUE) >= 20


@pytest.mark.parametrize("mistake", list(CATALOGUE.values()), ids=lambda m: m.id)
def test_entry_is_complete(mistake):
    assert mistake.engine in ENGINES
    assert mistake.summary.endswith(".") and mistake.fix.endswith(".")
    assert mistake.rule.startswith(RULES_SECTIONS) and '"' in mistake.rule  # quotes the rule
    assert mistake.id in native_ids()  # a switch of native/mistakes.h
    assert (mistake.engine == "input") == (mistake.kind == "input")


def test_ids_and_names():
    assert ids("native") == ["nearest-not-taken", "hits-behind-origin", "not-watertight",
                             "no-shadow-offset", "float-precision"]
    assert parse_ids("no-clamp, ambient-missing,") == {"no-clamp", "ambient-missing"}
    with pytest.raises(ValueError, match="no-such-mistake"):
        parse_ids("no-clamp,no-such-mistake")
    assert variant_name({"no-clamp", "ambient-missing"}) == "Raytracer-ambient-missing+no-clamp"


def test_integrator_takes_only_its_switches():
    from ceng2mi.render.engine import set_variant

    mi = set_variant("llvm_ad_rgb")
    integ = mi.load_dict({"type": "ceng2mi_whitted", "mistakes": "ambient-missing, no-clamp"})
    assert integ.mistakes == {"ambient-missing", "no-clamp"}
    assert mi.load_dict({"type": "ceng2mi_whitted"}).mistakes == frozenset()
    for bad in ("ambient-missin", "nearest-not-taken", "crlf-unsupported"):
        with pytest.raises(Exception, match=bad):
            mi.load_dict({"type": "ceng2mi_whitted", "mistakes": f"no-clamp,{bad}"})


@pytest.fixture(scope="module")
def probe_renderers():
    return [VariantRenderer(p, native_root=REPO) for p in probe_scenes()]


@pytest.mark.slow  # every mistake on every probe (27 s cold)
def test_signature_matrix_has_full_rank(probe_renderers):
    mistakes = rendering_ids()
    sigs = signatures(probe_renderers, mistakes)
    silent = [m for m, diffs in sigs.items() if not any(d.any() for d in diffs)]
    assert not silent, f"changing no pixel of the probes: {silent}"
    assert np.linalg.matrix_rank(signature_matrix(sigs)) == len(mistakes)
    # Stronger than the rank: not even the sets of changed pixels coincide.
    masks = {m: np.concatenate([(d != 0).any(axis=2).ravel() for d in diffs]).tobytes()
             for m, diffs in sigs.items()}
    alike = [(a, b) for i, a in enumerate(mistakes) for b in mistakes[i + 1:]
             if masks[a] == masks[b]]
    assert not alike, f"same changed pixels: {alike}"
