"""What a diagnosis of one scene found: the mistakes named, the share of the differing pixels
each explains, and the verdict (search and check-up alike)."""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


def matches(image, student):
    """Per pixel: all three channels equal."""
    return (image == student).all(axis=2)

# Left over after the search, at most this share of a scene's pixels still counts as "no
# mistake found": float32 (ceng2mi) against double (a native tracer) moves a handful of values
# that sit on an integer (measured 0.0013 % of scenes/demo.txt's pixels).
NOISE_SHARE = 0.0005
EXPLAINED_SHARE = 0.95  # of the differing pixels, for "explained" after a check-up


class Finding(NamedTuple):
    id: str
    pixels: int  # differing pixels this mistake explains (the set without it does not)
    share: float  # pixels / differing pixels of the scene


@dataclass
class Diagnosis:
    scene: str
    pixels: int  # in the image
    differing: int  # pixels where the student's image is not the correct one
    findings: list = field(default_factory=list)  # [Finding], largest share first
    unexplained: int = 0  # differing pixels no finding explains
    alternatives: dict = field(default_factory=dict)  # id -> ids that fit exactly as well here
    inputs: list = field(default_factory=list)  # [inputs.InputFinding]
    terms: list = field(default_factory=list)  # [terms.TermNote], where pixels stay unexplained
    note: str = ""  # why nothing could be searched (image size differs, ...)
    # What the check-up found (checkup.Finding; None: diagnosed by the search alone). Then the
    # verdict is "explained" only when the named mistakes reproduce EXPLAINED_SHARE of the
    # differing pixels.
    checkup: list = None
    output_file: object = None  # imageio.PpmFile the image was read from (the missing clamp)
    # Pictures for the report (not in JSON): the correct and the student's image, per finding
    # the correct scene rendered with that mistake alone and the mask of pixels it explains.
    correct: np.ndarray = field(default=None, repr=False)
    student: np.ndarray = field(default=None, repr=False)
    variant_images: dict = field(default_factory=dict, repr=False)
    explained_masks: dict = field(default_factory=dict, repr=False)
    report_files: list = field(default_factory=list, repr=False)

    @property
    def student_differs(self):
        """HxW bool: where the student's image is not the correct one (None: sizes differ)."""
        if self.student is None or self.student.shape != self.correct.shape:
            return None
        return ~matches(self.correct, self.student)

    @property
    def mistakes(self):
        """Every mistake named for this scene, image-side and input-side."""
        return [f.id for f in self.findings] + [f.id for f in self.inputs]

    @property
    def verdict(self):
        if self.note:
            return "unexplained"
        if self.checkup is not None:
            return self._checkup_verdict()
        noise = self.unexplained <= NOISE_SHARE * self.pixels
        unclamped = self.output_file is not None and self.output_file.out_of_range
        if not self.mistakes and not unclamped:
            return "no mistake found" if noise else "unexplained"
        return "explained" if noise else "partly explained"

    def _checkup_verdict(self):
        unclamped = self.output_file is not None and self.output_file.out_of_range
        if self.unexplained <= NOISE_SHARE * self.pixels:
            return "explained" if self.findings or unclamped else "no mistake found"
        share = 1 - self.unexplained / self.differing
        if share >= EXPLAINED_SHARE:
            return "explained"
        return "partly explained" if self.findings or self.checkup else "unexplained"

    def to_json(self):
        return {
            "scene": self.scene,
            "rules": [f.to_json() for f in self.checkup or ()],  # what the check-up measured
            "verdict": self.verdict,
            "pixels": self.pixels,
            "differing": self.differing,
            "mistakes": [{"id": f.id, "pixels_explained": f.pixels, "share": f.share,
                          "alternatives": list(self.alternatives.get(f.id, ()))}
                         for f in self.findings],
            "input_mistakes": [{"id": f.id, "rewrite": f.rewrite, "outcome": f.outcome}
                               for f in self.inputs],
            "unexplained": self.unexplained,
            "unexplained_share": self.unexplained / self.differing if self.differing else 0.0,
            "terms": [t.to_json() for t in self.terms],
            "note": self.note,
            "output_file": self.output_file.to_json() if self.output_file else None,
        }
