"""Sorted sets of indices (pixels, primitives, pair keys) as numpy int arrays, for refine's
host decisions.

numpy 2.3+'s np.unique finds the distinct values with a hash set (numpy issue 31969), 20-60x
slower than sorting on the arrays refine makes (300,000 pixels: 95-143 ms against 4-6 ms here;
2.5 s of the demo's 7 s at epsilon 0), and its first call imports numpy.ma (13 ms of every
process); np.union1d, np.setdiff1d and np.isin's sort path go through it. These sort.
"""

import numpy as np


def unique(values):
    """The distinct values of an int array of any shape, sorted (np.unique's result)."""
    v = np.sort(np.ravel(values))
    if len(v) < 2:
        return v
    first = np.empty(len(v), dtype=bool)
    first[0] = True
    np.not_equal(v[1:], v[:-1], out=first[1:])
    return v[first]


def union(a, b):
    """The sorted distinct values of ``a`` and ``b`` together (np.union1d)."""
    return unique(np.concatenate([np.ravel(a), np.ravel(b)]))


def member(values, of):
    """Whether each of ``values`` is one of ``of`` (np.isin)."""
    of = unique(of)
    values = np.asarray(values)
    if not len(of):
        return np.zeros(values.shape, dtype=bool)
    at = np.minimum(np.searchsorted(of, values), len(of) - 1)
    return of[at] == values


def difference(a, b):
    """The sorted distinct values of ``a`` that are not in ``b`` (np.setdiff1d)."""
    a = unique(a)
    return a[~member(a, b)]
