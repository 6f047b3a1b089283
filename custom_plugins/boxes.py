"""Points against axis-aligned boxes, on the host (numpy): which boxes hold which points, padded
by 1e-9 of the coordinates' size. coplanar asks it for the triangles in a hit's plane that may
hold the hit; host_tests for the primitives that may touch a ray's origin.
"""

import numpy as np

PAIRS_AT_ONCE = 2 ** 18  # (pairs tested at once: some tens of MB)


def in_box(points, lo, hi):
    """Whether ``points`` lie in the boxes lo..hi (broadcast), padded by 1e-9 of their size."""
    pad = 1e-9 * (np.abs(points).max(axis=-1, keepdims=True) + 1.0)
    return ((points >= lo - pad) & (points <= hi + pad)).all(-1)


def points_in_boxes(points, lo, hi, reach=None):
    """Every pair (i, j) of a point and a box that holds it (in_box; ``reach``: (N, 3), the
    box grown by that much for that point), some at a time. Along the axis the boxes spread
    most, each point meets the boxes whose low end lies within the longest box's length below
    it (a sweep over them sorted), the boxes taken in groups of like length (within 4x), so
    that a floor under a mesh widens no mesh triangle's sweep."""
    if not len(points) or not len(lo):
        return
    reach = np.zeros_like(points) if reach is None else reach
    axis = np.argmax(hi.max(axis=0) - lo.min(axis=0))
    group = np.frexp(hi[:, axis] - lo[:, axis])[1] // 2
    order = np.argsort(group, kind="stable")
    starts = np.flatnonzero(np.diff(group[order], prepend=group[order][0] - 1))
    for boxes in np.split(order, starts[1:]):
        yield from _swept(points, reach, lo, hi, boxes, axis)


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
