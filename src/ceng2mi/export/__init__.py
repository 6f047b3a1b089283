"""Stage 3a, export: a scene file in, Mitsuba 3 XML (+ PLY meshes) out.

``command.export_file`` (``ceng2mi export``) writes the exact flavour (our plugins, the same
image byte for byte) or, with ``physical``, stock Mitsuba plugins only (``physical``, an
approximation); ``xml_writer`` writes the dict through Mitsuba's own ``mi.parser``.
"""

from .command import export_file

__all__ = ["export_file"]
