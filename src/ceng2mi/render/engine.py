"""Render a scene file (homework ``.txt`` or an exported Mitsuba ``.xml``) with ceng2mi.

    from ceng2mi.render import render_file
    result = render_file("scene.txt")            # llvm_ad_rgb, all cores
    result.image                                 # (H, W, 3) float32, 0..255 scale, unclamped
    result.timings                               # seconds: parse, load, render, total

Mitsuba is imported only here, lazily, so that ``ceng2mi --help`` and scene errors stay fast.
Dr.Jit keeps compiled kernels in its kernel cache, by default ``~/.drjit``; set
``DRJIT_CACHE_DIR`` (or pass ``cache_dir``, or ``ceng2mi render --cache-dir``) before the first
render in the process to move it.
"""

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..scene.errors import UserError

VARIANTS = ("llvm_ad_rgb", "scalar_rgb", "cuda_ad_rgb")
DEFAULT_VARIANT = "llvm_ad_rgb"


@dataclass
class RenderResult:
    image: np.ndarray  # (H, W, 3) float32, unclamped, row 0 at the top
    variant: str
    timings: dict = field(default_factory=dict)  # seconds
    warnings: list = field(default_factory=list)  # "FILE: warning: ..." lines
    scene: object = None  # the scene model (None for .xml input)
    float32_warnings: list = field(default_factory=list)  # ceng2mi.render.exactness, .txt input only
    precise: bool = False  # rendered in precise mode (double-precision hit points)
    # the edge decisions decided every shadow and reflected ray as native does: its epsilon is
    # within double rounding (ceng2mi_plugins.formulas.self_test_unsure)
    epsilon_decided: bool = False


def set_variant(variant=DEFAULT_VARIANT, threads=None, cache_dir=None):
    """Select the Mitsuba variant (checking libLLVM first) and register our plugins."""
    if variant not in VARIANTS:
        raise UserError(f"unknown variant '{variant}' (choose from {', '.join(VARIANTS)})")
    if cache_dir is not None:
        import sys

        if "drjit" in sys.modules and os.environ.get("DRJIT_CACHE_DIR") != str(cache_dir):
            raise UserError("cache_dir must be set before Dr.Jit is imported")
        Path(cache_dir).mkdir(parents=True, exist_ok=True)
        os.environ["DRJIT_CACHE_DIR"] = str(cache_dir)
    if variant.startswith("llvm"):
        from .llvm import check_libllvm

        check_libllvm()
    import drjit as dr
    import mitsuba as mi

    if mi.variant() != variant:
        try:
            mi.set_variant(variant)
        except Exception as e:  # e.g. no CUDA device
            raise UserError(f"cannot use variant {variant}: {e}") from None
    if variant.startswith("llvm"):
        from .lanes import use_lanes

        use_lanes()
    import ceng2mi_plugins

    ceng2mi_plugins.register()
    if threads is not None:
        if threads < 1:
            raise UserError(f"--threads must be >= 1, found {threads}")
        dr.set_thread_count(threads)
    return mi


PRECISE = ("auto", "on", "off")
# Embree's robust mode, for every scene: its float32 test is watertight (a ray through a shared
# edge hits one of the two triangles: no cracks in shadow and mirror rays either, which
# custom_plugins/watertight.py does not re-decide; the mirror-grid torture scene shows 799
# background pixels through its mirror without it). It also builds 2.5-5x faster (1M
# triangles: 1.1 s against 2.5-2.9 s) and traverses 10-25 % slower (demo 800x800 kernel:
# +9 %). Scenes from this many faces had it before the watertight work; now all do.
ROBUST_FROM_FACES = 0


def wants_precise(model, precise="auto"):
    """Whether a parsed scene is rendered in precise mode (double-precision hit points).

    'auto': exactly where float32 alone is not exact, i.e. where ceng2mi.render.exactness warns (a
    shadow epsilon below the measured 2e-6 x the scene's size seen from the camera, a point
    light on a surface): precise mode costs kernel time (about 1.3-1.8x) and 72 bytes per
    triangle, so scenes that do not need it do not pay."""
    if isinstance(precise, bool):
        return precise
    if precise not in PRECISE:
        raise UserError(f"precise must be one of {', '.join(PRECISE)}, found '{precise}'")
    if precise != "auto":
        return precise == "on"
    from .exactness import check_float32_range

    return bool(check_float32_range(model))


def load_scene(path, variant=DEFAULT_VARIANT, reflection_miss=None, threads=None,
               cache_dir=None, model=None, precise="auto", watertight=True):
    """(mi.Scene, scene model or None, warnings, timings) for a .txt or .xml file.

    ``precise``: 'auto' (precise mode where float32 would not be exact, see wants_precise),
    'on' or 'off'; ``watertight``: the native tracer's decisions at edges
    (ceng2mi_plugins.watertight; off: Embree's alone, as an exported XML renders); llvm/cuda
    and .txt input only."""
    t0 = time.perf_counter()
    timings, warnings = {}, []
    path = str(path)
    is_xml = path.lower().endswith(".xml")
    if not is_xml and model is None:
        from ..scene.parser import parse_file

        model = parse_file(path)
        warnings = [f"{path}: {w}" for w in model.warnings]
    timings["parse"] = time.perf_counter() - t0
    mi = set_variant(variant, threads, cache_dir)
    t1 = time.perf_counter()
    if is_xml:
        try:
            # (serially: loaded in parallel, the shapes join the scene in the order their
            # loads finish, and Embree's pick on an exact tie follows that order)
            scene = mi.load_file(path, parallel=False)
        except Exception as e:
            message = str(e).strip().splitlines()[-1] if str(e).strip() else type(e).__name__
            raise UserError(f"{path}: cannot load Mitsuba scene: {message}") from None
        integrator = scene.integrator()
        if reflection_miss is not None and hasattr(integrator, "reflection_miss"):
            integrator.reflection_miss = reflection_miss
        if hasattr(integrator, "load_geometry"):
            _xml_geometry(integrator, variant, precise, watertight)
    else:
        from .translate import scene_dict

        geometry64 = {} if not variant.startswith("scalar") and wants_precise(model, precise) \
            else None
        d = scene_dict(model, reflection_miss or "background", geometry64=geometry64)
        if model.face_count >= ROBUST_FROM_FACES:
            d["embree_use_robust_intersections"] = True
        if variant.startswith("scalar"):
            # Mitsuba warns that Python integrators are slow in scalar modes: we know.
            level = mi.log_level()
            mi.set_log_level(mi.LogLevel.Error)
            try:
                scene = mi.load_dict(d)
            finally:
                mi.set_log_level(level)
        else:
            scene = mi.load_dict(d)
        scene.integrator().precise_geometry = geometry64
        if watertight and not variant.startswith("scalar"):
            from .translate import watertight_geometry

            scene.integrator().watertight = watertight_geometry(model)
    timings["load"] = time.perf_counter() - t1
    return scene, model, warnings, timings


def _xml_geometry(integrator, variant, precise, watertight):
    """An exact XML's geometry file (export: the scene file's primitives in double) read into
    its integrator, as load_scene sets them for the .txt; ``precise`` 'auto' keeps the XML's
    choice (the export writes wants_precise's), 'on'/'off' force it."""
    from ceng2mi_plugins.geometry import precise_tables

    integrator.load_geometry()
    geometry = integrator.watertight
    if variant.startswith("scalar"):
        integrator.watertight = integrator.precise_geometry = None
        return
    if precise != "auto" and (precise in (False, "off") or geometry is None):
        integrator.precise_geometry = None
    elif precise != "auto":
        integrator.precise_geometry = precise_tables(geometry)
    if not watertight:
        integrator.watertight = None


def render_loaded(scene):
    """Render a loaded Mitsuba scene with its integrator: ((H, W, 3) float32, seconds)."""
    import drjit as dr

    t0 = time.perf_counter()
    image = scene.integrator().render(scene, scene.sensors()[0])
    dr.sync_thread()  # dr.eval returns before an LLVM kernel finishes
    image = np.array(image, dtype=np.float32)
    return image, time.perf_counter() - t0


def render_file(path, variant=DEFAULT_VARIANT, threads=None, reflection_miss=None,
                cache_dir=None, model=None, precise="auto", watertight=True):
    """Parse/load and render ``path``; see RenderResult. ``model`` skips parsing (tests)."""
    t0 = time.perf_counter()
    float32_warnings = []
    if not str(path).lower().endswith(".xml"):
        from .exactness import check_float32_range
        from ..scene.parser import parse_file

        parse_t0 = time.perf_counter()
        parsed = model is None
        model = parse_file(path) if parsed else model
        parse_s = time.perf_counter() - parse_t0
        float32_warnings = check_float32_range(model)  # once: decides 'auto' and warns
        if precise == "auto":
            precise = bool(float32_warnings)
    scene, model, warnings, timings = load_scene(path, variant, reflection_miss, threads,
                                                 cache_dir, model, precise, watertight)
    if not str(path).lower().endswith(".xml"):
        warnings = [f"{path}: {w}" for w in model.warnings]
        timings["parse"] = parse_s if parsed else 0.0
    precise_on = getattr(scene.integrator(), "precise_geometry", None) is not None
    geometry = getattr(scene.integrator(), "watertight", None)
    epsilon_decided = bool(geometry is not None and geometry.self_test_unsure)
    image, timings["render"] = render_loaded(scene)
    timings["total"] = time.perf_counter() - t0
    return RenderResult(image=image, variant=variant, timings=timings, warnings=warnings,
                        scene=model, precise=precise_on, float32_warnings=float32_warnings,
                        epsilon_decided=epsilon_decided)
