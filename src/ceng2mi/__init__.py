"""ceng2mi: the CENG ray-tracing homework scene format on Mitsuba 3.

The parts, one module each:
- ``scene``: the scene model (plain dataclasses); ``parser``: the text format into it;
- ``translate``: the model into a Mitsuba scene dict (with the plugins in ``ceng2mi_plugins``);
- ``render``: render a scene; ``imageio``: PPM/EXR/PNG; ``llvm``: the libLLVM check;
- ``export``, ``compare``, ``bench``: the other subcommands of ``cli``.
"""

__version__ = "0.1.0"
