"""The questions a check-up answers: one rule of RULES.md each, the vocabulary of every finding.

A finding names a ``Rule`` (which rule the tracer breaks) and, where what was measured matches
one, a catalogue mistake (``catalogue.CATALOGUE``). The student-style evaluation tracers list
their true mistakes by the same ids, so recall and wrong names are counted per rule.
"""

from enum import Enum


class Rule(Enum):
    CAMERA = "camera"                # basis, field of view, pixel centres, row and column order
    NEAREST_HIT = "nearest-hit"      # nearest t > 0 wins, ties to file order, no face skipped
    TRIANGLE_NORMAL = "triangle-normal"  # file-order normal, no flipping, no culling
    AMBIENT = "ambient"              # ka * Ia, once per hit, constant over the scene
    DIFFUSE = "diffuse"              # kd * max(0, n.l) * I / d^2, l normalised
    SPECULAR = "specular"            # ks * max(0, n.h)^phong, h from l and wo, not gated
    SHADOWS = "shadows"              # ray from p + l*eps, blocked by 0 < t < dist, per light
    MIRRORS = "mirrors"              # km * reflected colour, depth, miss colour, wo per bounce
    OUTPUT = "output"                # floor(min(max(c, 0), 255)), P6/P3 maxval 255, row 0 on top
    PRECISION = "precision"          # double precision: far from the origin, small epsilons
    INPUT = "input"                  # reading valid scenes: CRLF, tabs, tag order, layout

    @property
    def title(self):
        return _TITLES[self]


_TITLES = {
    Rule.CAMERA: "Camera and primary rays",
    Rule.NEAREST_HIT: "Which hit wins",
    Rule.TRIANGLE_NORMAL: "Triangle normals and back faces",
    Rule.AMBIENT: "Ambient term",
    Rule.DIFFUSE: "Diffuse term and attenuation",
    Rule.SPECULAR: "Specular (Blinn-Phong) term",
    Rule.SHADOWS: "Shadow rays",
    Rule.MIRRORS: "Mirror reflections",
    Rule.OUTPUT: "Output values and the PPM file",
    Rule.PRECISION: "Precision",
    Rule.INPUT: "Reading the scene file",
}

# Each catalogue mistake breaks exactly one rule.
RULE_OF_MISTAKE = {
    "round-not-truncate": Rule.OUTPUT,
    "no-clamp": Rule.OUTPUT,
    "clamp-per-light": Rule.OUTPUT,
    "clamp-per-bounce": Rule.MIRRORS,
    "specular-gated": Rule.SPECULAR,
    "phong-reflection-vector": Rule.SPECULAR,
    "light-dir-unnormalized": Rule.DIFFUSE,
    "half-vector-unnormalized": Rule.SPECULAR,
    "sphere-normal-unnormalized": Rule.DIFFUSE,
    "inverse-distance": Rule.DIFFUSE,
    "ambient-per-light": Rule.AMBIENT,
    "ambient-missing": Rule.AMBIENT,
    "ambient-missing-in-reflections": Rule.MIRRORS,
    "backface-culling": Rule.TRIANGLE_NORMAL,
    "two-sided-lighting": Rule.TRIANGLE_NORMAL,
    "nearest-not-taken": Rule.NEAREST_HIT,
    "hits-behind-origin": Rule.NEAREST_HIT,
    "not-watertight": Rule.NEAREST_HIT,
    "shadow-offset-normal": Rule.SHADOWS,
    "no-shadow-offset": Rule.SHADOWS,
    "shadow-beyond-light": Rule.SHADOWS,
    "one-shadow-all-lights": Rule.SHADOWS,
    "reflection-offset-normal": Rule.MIRRORS,
    "no-pixel-half": Rule.CAMERA,
    "image-flipped": Rule.OUTPUT,
    "image-mirrored": Rule.CAMERA,
    "basis-unnormalized": Rule.CAMERA,
    "square-pixels": Rule.CAMERA,
    "mirror-depth-off-by-one": Rule.MIRRORS,
    "reflection-miss-black": Rule.MIRRORS,
    "float-precision": Rule.PRECISION,
    "crlf-unsupported": Rule.INPUT,
    "needs-final-newline": Rule.INPUT,
    "needs-blank-lines": Rule.INPUT,
    "tags-in-order": Rule.INPUT,
    "tabs-unsupported": Rule.INPUT,
    "ids-from-one": Rule.INPUT,
    "singleton-required": Rule.INPUT,
}
