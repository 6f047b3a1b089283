"""``ceng2mi grade``: a class's submissions and a few scenes in, a gradebook out.

Each submission (a folder, ``.zip`` or ``.tar.gz``) is unpacked (``unpack``), built with
``make`` and run on every scene inside a sandbox (``sandbox``, ``build``), as Dask jobs
(``jobs``) whose results go to SQLite as they arrive (``store``); its images are compared with
ceng2mi's and diagnosed, and the verdicts written as a gradebook (``gradebook``: CSV and HTML).
``command`` is ``ceng2mi grade``.
"""
