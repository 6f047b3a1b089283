"""``ceng2mi grade``: a whole class of submissions, sandboxed, on Dask, into a gradebook."""
