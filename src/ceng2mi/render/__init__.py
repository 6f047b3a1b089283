"""Stage 2, rendering: a scene file (or its exported XML) in, the image out.

``translate`` turns the scene model into a Mitsuba scene dict for the plugins of
``ceng2mi_plugins``; ``engine`` loads and renders it on a Dr.Jit variant; ``exactness`` decides
where float32 is not exact; ``llvm`` checks the libLLVM Dr.Jit needs; ``command`` is
``ceng2mi render``.

    from ceng2mi.render import render_file
    result = render_file("scene.txt")        # result.image: (H, W, 3) float32, 0..255 scale
"""

from .engine import (DEFAULT_VARIANT, VARIANTS, RenderResult, load_scene, render_file,
                     render_loaded, set_variant, wants_precise)

__all__ = ["DEFAULT_VARIANT", "VARIANTS", "RenderResult", "load_scene", "render_file",
           "render_loaded", "set_variant", "wants_precise"]
