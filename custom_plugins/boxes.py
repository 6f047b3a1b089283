"""Points against axis-aligned boxes, on the host (numpy): which boxes hold which points, padded
by 1e-9 of the coordinates' size. coplanar asks it for the triangles in a hit's plane that may
hold the hit; geometry for the primitives that may touch a ray's origin.
"""

import numpy as np

PAIRS_AT_ONCE = 2 ** 18  # (pairs tested at once: some tens of MB)
WIDE = 8  # a box this many times longer than the median one is tested against every point


def in_box(points, lo, hi):
    """Whether ``points`` lie in the boxes lo..hi (broadcast), padded by 1e-9 of their size."""
    pad = 1e-9 * (np.abs(points).max(axis=-1, keepdims=True) + 1.0)
    return ((points >= lo - pad) & (points <= hi + pad)).all(-1)


def points_in_boxes(points, lo, hi, reach=None):
    """Every pair (i, j) of a point and a box that holds it (in_box; ``reach``: (N, 3), the
    box grown by that much for that point), some at a time. Along the axis the boxes spread
    most, each point meets the boxes whose low end lies within the longest box's length below
    it (a sweep over them sorted); the few boxes far longer than most (a floor under a mesh)
    are tested against every point instead."""
    if not len(points) or not len(lo):
        return
    reach = np.zeros_like(points) if reach is None else reach
    axis = np.argmax(hi.max(axis=0) - lo.min(axis=0))
    length = hi[:, axis] - lo[:, axis]
    wide = length > WIDE * np.median(length)
    yield from _swept(points, reach, lo, hi, np.flatnonzero(~wide), axis)
    wide = np.flatnonzero(wide)
    for rows in np.array_split(np.arange(len(points)),
                               max(1, len(points) * len(wide) // PAIRS_AT_ONCE)):
        grow = reach[rows, None]
        i, j = np.nonzero(in_box(points[rows, None], lo[wide] - grow, hi[wide] + grow))
        yield rows[i], wide[j]


def _swept(points, reach, lo, hi, boxes, axis):
    """points_in_boxes's sweep over the boxes ``boxes`` (indices): a superset, then in_box."""
    if not len(boxes):
        return
    order = boxes[np.argsort(lo[boxes, axis], kind="stable")]
    low = lo[order, axis]
    longest = (hi[boxes, axis] - lo[boxes, axis]).max()
    x = points[:, axis]
    # (twice in_box's pad and the reach: rounding within them)
    pad = 2e-9 * (np.abs(points).max(axis=1) + 1.0) + 2 * reach[:, axis]
    first = np.searchsorted(low, x - pad - 2 * longest, "left")
    count = np.searchsorted(low, x + pad, "right") - first
    cuts = np.searchsorted(np.cumsum(count),
                           np.arange(PAIRS_AT_ONCE, count.sum(), PAIRS_AT_ONCE))
    for rows in np.split(np.arange(len(points)), cuts):
        n = count[rows]
        i = np.repeat(rows, n)
        j = order[np.repeat(first[rows], n) + np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)]
        inside = in_box(points[i], lo[j] - reach[i], hi[j] + reach[i])
        yield i[inside], j[inside]
