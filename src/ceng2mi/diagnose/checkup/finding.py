"""What the check-up says about one rule: the finding a student reads."""

from dataclasses import dataclass, field

from ..rules import Rule


@dataclass
class Finding:
    rule: Rule
    sentence: str  # what the tracer does, in words a student can act on
    measured: dict  # the numbers behind the sentence
    probe: str  # the probe it was measured on (the picture's)
    mistake: str = None  # a catalogue id, only where the measurement matches it
    trusted: bool = True  # False: a deviation seen but not placed (camera unknown, ...)

    def to_json(self):
        return {"rule": self.rule.value, "mistake": self.mistake, "sentence": self.sentence,
                "measured": self.measured, "probe": self.probe, "trusted": self.trusted}


@dataclass
class Checkup:
    findings: list = field(default_factory=list)  # [Finding]
    skipped: dict = field(default_factory=dict)  # family -> why it was not measured
    camera_ids: frozenset = frozenset()  # the camera mistakes every later probe is rendered with
    images: dict = field(default_factory=dict, repr=False)  # probe -> (student, ours)
    seconds: dict = field(default_factory=dict)  # "student", "ours", "fits"

    @property
    def rules(self):
        return {f.rule for f in self.findings if f.trusted}

    @property
    def mistakes(self):
        return {f.mistake for f in self.findings if f.trusted and f.mistake}

    def to_json(self):
        return {"findings": [f.to_json() for f in self.findings], "skipped": self.skipped,
                "camera_ids": sorted(self.camera_ids), "seconds": self.seconds}
