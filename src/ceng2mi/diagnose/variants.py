"""One scene rendered with any set of the catalogue's mistakes (8-bit images, cached per set).

    renderer = VariantRenderer("scene.txt", native_root=".")
    correct = renderer.render()                                   # frozenset(): RULES.md
    wrong = renderer.render(frozenset({"ambient-missing"}))       # an integrator switch
    cracks = renderer.render(frozenset({"not-watertight"}))       # build/mistakes/Raytracer-...

The scene is parsed and translated once; every integrator variant re-renders the same Mitsuba
scene with the ``ceng2mi_whitted`` integrator's ``mistakes`` set (each set compiles its kernel
once, then Dr.Jit's kernel cache serves it). A set holding any id the integrator cannot express
goes, whole, to the native variant ``build/mistakes/Raytracer-<ids>`` (every id is a switch
there), built with ``make`` under ``native_root`` when missing and run on the scene.
"""

import subprocess
import time
from pathlib import Path

from ..compare.native_runner import run_native
from ..imageio import to_8bit
from ..render.engine import load_scene, render_loaded
from ..scene.errors import UserError
from .catalogue import CATALOGUE, parse_ids, variant_name

_MADE = set()  # the native variants brought up to date by this process


class VariantRenderer:
    def __init__(self, scene_path, *, native_root=None, threads=None, precise="auto"):
        self.scene_path = Path(scene_path)
        self.native_root = Path(native_root) if native_root is not None else None
        self.scene, self.model, self.warnings, _ = load_scene(self.scene_path, threads=threads,
                                                              precise=precise)
        self.integrator = self.scene.integrator()
        self.images = {}  # frozenset of ids -> (H, W, 3) uint8
        self.native_images = {}  # the same, from native variants (render_native)
        self.seconds = {}  # frozenset of ids -> seconds its image took

    def render(self, mistakes=frozenset()):
        """The (H, W, 3) uint8 image of a tracer with these mistakes (ids, or 'a,b')."""
        mistakes = parse_ids(mistakes)
        if mistakes not in self.images:
            t0 = time.perf_counter()
            if all(CATALOGUE[m].engine == "integrator" for m in mistakes):
                image = self._render_integrator(mistakes)
            else:
                image = self.render_native(mistakes)
            self.seconds[mistakes] = time.perf_counter() - t0
            self.images[mistakes] = image
        return self.images[mistakes]

    def _render_integrator(self, mistakes):
        self.integrator.mistakes = mistakes
        try:
            image, _ = render_loaded(self.scene)
        finally:
            self.integrator.mistakes = frozenset()
        return to_8bit(image)

    def native_variant(self, mistakes):
        """The native variant's executable, built when missing."""
        return native_variant(self.native_root, mistakes)

    def render_native(self, mistakes):
        """The native variant's image, whatever the ids' engine (the tests cross-check the
        integrator's switches against it)."""
        mistakes = parse_ids(mistakes)
        if mistakes not in self.native_images:
            run = run_native(self.native_variant(mistakes), self.scene_path)
            if not run.ok:
                raise UserError(f"{self.scene_path}: native variant {variant_name(mistakes)} "
                                f"{run.failure}")
            self.native_images[mistakes] = run.image
        return self.native_images[mistakes]


def native_variant(native_root, mistakes):
    """build/mistakes/Raytracer-<ids> under native_root, built with make when missing."""
    if native_root is None:
        raise UserError(f"{', '.join(sorted(mistakes))}: rendered by a native variant, "
                        "which needs native_root (the ceng2mi source tree)")
    native_root = Path(native_root)
    target = f"build/mistakes/{variant_name(mistakes)}"
    exe = native_root / target
    if exe not in _MADE and not _newer_than_sources(exe, native_root):
        # once per process: make rebuilds a variant older than native/
        proc = subprocess.run(["make", "-s", "-C", str(native_root), target],
                              capture_output=True, text=True)
        if proc.returncode != 0 or not exe.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise UserError(f"cannot build {target}: {tail[0]}")
        _MADE.add(exe)
    return exe


def _newer_than_sources(exe, native_root):
    """The variant exists and is newer than native/ and the Makefile (make -s would do nothing;
    it costs ~0.2 s a call on a loaded machine, the check-up asks for ~20 variants)."""
    if not exe.is_file():
        return False
    sources = [native_root / "Makefile", *(native_root / "native").glob("*.[ch]*")]
    return exe.stat().st_mtime > max(p.stat().st_mtime for p in sources if p.exists())
