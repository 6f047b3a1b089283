"""Both parsers on randomly damaged scenes: ./Raytracer and ceng2mi's parser must give the
same verdict, and for a broken file the same message (the corpus pins the rules; this looks
for the cases nobody thought of). Fixed seeds, so a failure is reproducible."""

import random
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "src"))

parser = pytest.importorskip("ceng2mi.scene.parser")
from ceng2mi.scene.errors import SceneError  # noqa: E402

BASE = (REPO / "tests" / "corpus" / "valid" / "canonical.txt").read_text()
CHARS = "0123456789 .-+eE#\n\t\rax"
WORDS = ["#Camera", "#Sphere", "#Mesh", "#Triangle", "#Material", "#VertexList", "#PointLight",
         "#AmbientLight", "#BackgroundColor", "#MaxRecursionDepth", "#ShadowRayEpsilon", "#Bogus",
         "2147483648", "-1", "0", "1e-400", "1e999", "nan", ".", "9", "\n\n", "\r\n", "\x0b"]


def damaged(rng):
    s = list(BASE)
    for _ in range(rng.randint(1, 4)):
        op, pos = rng.random(), rng.randrange(len(s))
        if op < 0.3:
            del s[pos]
        elif op < 0.6:
            s.insert(pos, rng.choice(CHARS))
        elif op < 0.8:
            s.insert(pos, rng.choice(WORDS))
        else:
            s[pos] = rng.choice(CHARS)
    return "".join(s)


@pytest.mark.parametrize("seed", range(4))
def test_parsers_agree_on_damaged_scenes(release, tmp_path, seed):
    rng = random.Random(seed)
    scene = tmp_path / "damaged.txt"
    for case in range(60):
        text = damaged(rng)
        scene.write_bytes(text.encode())
        result = release.run("-q", "-o", tmp_path / "out.ppm", scene)
        native = result.stderr.rstrip("\n").split("\n")[-1] if result.returncode == 2 else None
        try:
            parser.parse_file(scene)
            python = None
        except SceneError as e:
            python = str(e)
        assert native == python, f"seed {seed} case {case}: {text!r}"
