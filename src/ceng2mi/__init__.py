"""ceng2mi: the CENG ray-tracing homework scene format on Mitsuba 3.

The flow, one subpackage per stage:
- ``scene``: scene text -> scene model (parser, model, errors; the procedural generator);
- ``render``: scene model -> Mitsuba scene -> image (translate, load/render, float32 checks);
- ``export``: scene model -> Mitsuba XML + PLY (exact and physical flavours);
- ``compare``: a native tracer's images against ours (running it, statistics, pictures);
- ``bench``: speed against accuracy, stability and scaling of every method.
At the top: ``imageio`` (PPM/EXR/PNG, used by every stage) and the ``cli`` entry point.
"""

from pathlib import Path

__version__ = "0.1.0"

# The source tree this package is in (an editable install), where make builds ./Raytracer and
# scenes/ and native/ are; the one place that knows how deep the modules sit in it.
REPO = Path(__file__).resolve().parents[2]
