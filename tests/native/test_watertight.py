"""Watertightness of the native tracer against the exact oracle (tests/edge_oracle.py) on the
torture scenes (scenes/torture/): every pixel is the colour of the triangle that exact
rational arithmetic finds nearest for the ray native casts (of one of the tied triangles on an
exact tie), also through mirrors and for shadow rays. A crack (background or a farther surface
through a surface) or a knife edge decided by rounding would be a pixel off."""

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from edge_oracle import LIT, Oracle, exact_hit, off_pixels
from reference_tracer import exact_edge_sign

REPO = Path(__file__).resolve().parents[2]
TORTURE = REPO / "scenes" / "torture"
# ground-quad has a sphere (the oracle takes triangles only): it is held to the reference
# (test_reference.py) and to ceng2mi (tests/python/test_render_agreement.py).
ORACLE_SCENES = ["floor-grid", "fan", "closed-box", "shadow-occluder", "mirror-grid", "knife-edge"]
# the oracle's exact arithmetic, 9-16 s each, in `make test` only (fan and knife-edge: 2-4 s)
SLOW_ORACLES = {"floor-grid", "shadow-occluder", "mirror-grid", "closed-box"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.slow] * (n in SLOW_ORACLES))
                                  for n in ORACLE_SCENES])
def test_native_matches_exact_oracle(release, name, tmp_path, exact_colours):
    allowed = exact_colours(name)
    image = release.render(TORTURE / f"{name}.txt", tmp_path)
    off = off_pixels(image, allowed)
    if off:
        j, i = off[0]
        pytest.fail(f"{name}: {len(off)} pixel(s) differ from the exact oracle, first at column {i}, row {j}: "
                    f"native {tuple(int(c) for c in image[j, i])}, allowed {allowed[j * image.shape[1] + i]}")


@pytest.mark.slow  # (floor-grid's oracle, as its own test above)
def test_torture_scenes_put_rays_on_edges(exact_colours):
    """The scenes do what they are for: many pixels are exact ties between triangles (a ray
    exactly through a shared edge or vertex) or lie on an edge a rounding could decide."""
    allowed = exact_colours("floor-grid")
    assert sum(len(a) > 1 for a in allowed) >= 300  # exact ties: on shared diagonals and vertices


@pytest.mark.slow  # (shadow-occluder's oracle, as its own test above)
def test_shadow_torture_scene_puts_shadow_rays_on_edges(exact_colours):
    allowed = exact_colours("shadow-occluder")
    assert sum(LIT in a for a in allowed) > 1000 and sum(LIT not in a for a in allowed) > 1000


def test_oracle_on_hand_made_edges():
    """A ray exactly through the shared diagonal hits both triangles at the same t: a tie,
    the first in file order wins; nudged by one double step off it, only one is hit."""
    a, b, c, d = (np.array(v, dtype=np.float64) for v in ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)))
    oracle = Oracle([(a, b, c), (a, c, d)])
    o = np.array([[0.5, 0.5, 1.0], [np.nextafter(0.5, 1), 0.5, 1.0], [np.nextafter(0.5, 0), 0.5, 1.0],
                  [1.0, 1.0, 1.0], [2.0, 0.5, 1.0]])
    dirs = np.tile([0.0, 0.0, -1.0], (len(o), 1))
    best, tied = oracle.closest(o, dirs)
    assert list(best) == [0, 0, 1, 0, -1]
    assert tied[0] == [0, 1] and tied[1] == [0] and tied[2] == [1] and tied[3] == [0, 1]
    # the vertex (1, 1) is on both triangles; a ray in the plane of the triangles hits neither
    assert exact_hit((a, b, c), np.array([1.0, 1.0, 1.0]), np.array([0.0, 0.0, -1.0]))
    assert not exact_hit((a, b, c), np.array([-1.0, 0.5, 0.0]), np.array([1.0, 0.0, 0.0]))
    assert list(oracle.occluded(o, dirs, np.array([1.0, 1.0, 1.0, 0.5, 9.0]))) == [False, False, False, False, False]
    assert list(oracle.occluded(o, dirs, np.array([1.5, 1.5, 1.5, 1.5, 1.5]))) == [True, True, True, True, False]


def test_reference_exact_edge_sign_is_exact():
    """The reference's integer edge sign against Fractions on random near-degenerate cases."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        p, q, o = rng.normal(size=(3, 3)) * rng.choice([1e-3, 1.0, 1e4])
        d = (p + q) / 2 - o + rng.normal(size=3) * 1e-15  # through the edge, within rounding
        exact = sum(Fraction(d[k]) * (
            (Fraction(p[(k + 1) % 3]) - Fraction(o[(k + 1) % 3])) * (Fraction(q[(k + 2) % 3]) - Fraction(o[(k + 2) % 3]))
            - (Fraction(p[(k + 2) % 3]) - Fraction(o[(k + 2) % 3])) * (Fraction(q[(k + 1) % 3]) - Fraction(o[(k + 1) % 3])))
            for k in range(3))
        assert exact_edge_sign(p, q, o, d) == (exact > 0) - (exact < 0)
