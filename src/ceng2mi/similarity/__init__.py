"""``ceng2mi similarity``: a class's submissions (and a corpus of known code) in, the pairs whose
C/C++ sources are alike out, with the evidence for a person to judge.

Each submission (a folder, ``.zip`` or tar) is read as data, never unpacked onto disk nor run
(``sources``); third-party libraries copied into it are recognised and set aside
(``vendored``); what is left is fingerprinted and compared, pair by pair, by copydetect's
winnowing (MOSS's algorithm) in a separate, limited process (``detect``, ``engine``), with a
template's code subtracted. The result is written as a CSV, a ranked HTML table and a page per
flagged pair with the matched fragments side by side (``report``). ``command`` is
``ceng2mi similarity``; ``ceng2mi grade --similarity`` calls ``compare_class``.
"""
