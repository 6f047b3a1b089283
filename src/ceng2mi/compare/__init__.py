"""Stage 3b, comparison: scene files and a native tracer in, per-scene verdicts out.

``native_runner`` runs a tracer the way the assignment does (a fresh folder, ``input.txt``,
a timeout) and reads back its image; ``image_diff`` gives the statistics and the pictures;
``command`` is ``ceng2mi compare``.
"""
