"""Points against axis-aligned boxes, on the host (numpy): which boxes hold which points, padded
by 1e-9 of the coordinates' size. coplanar asks it for the triangles in a hit's plane that may
hold the hit; host_tests for the primitives that may touch a ray's origin or a hit point
(BoxGrid) and those near a piece of ray (BoxSweep, with a reach), each built once per scene.
"""

import numpy as np

PAIRS_AT_ONCE = 2 ** 18  # (pairs tested at once: some tens of MB)


def in_box(points, lo, hi):
    """Whether ``points`` lie in the boxes lo..hi (broadcast), padded by 1e-9 of their size."""
    pad = 1e-9 * (np.abs(points).max(axis=-1, keepdims=True) + 1.0)
    return ((points >= lo - pad) & (points <= hi + pad)).all(-1)


def points_in_boxes(points, lo, hi, reach=None):
    """Every pair (i, j) of a point and a box that holds it (in_box; ``reach``: (N, 3), the
    box grown by that much for that point), some at a time (BoxSweep's, built for this call)."""
    if len(points) and len(lo):
        yield from BoxSweep(lo, hi).pairs(points, reach)


class BoxSweep:
    """The boxes lo..hi sorted for points_in_boxes, once for many queries (a scene's boxes:
    sorting a million of them was 6 ms a query). Along the axis the boxes spread most, each
    point meets the boxes whose low end lies within the longest box's length below it (a
    sweep over them sorted), the boxes taken in groups of like length (within 4x), so that a
    floor under a mesh widens no mesh triangle's sweep."""

    def __init__(self, lo, hi):
        self.lo, self.hi = lo, hi
        self.groups = []  # (box indices sorted by their low end along axis, those ends, longest)
        if not len(lo):
            return
        self.axis = axis = np.argmax(hi.max(axis=0) - lo.min(axis=0))
        group = np.frexp(hi[:, axis] - lo[:, axis])[1] // 2
        order = np.argsort(group, kind="stable")
        starts = np.flatnonzero(np.diff(group[order], prepend=group[order][0] - 1))
        for boxes in np.split(order, starts[1:]):
            boxes = boxes[np.argsort(lo[boxes, axis], kind="stable")]
            self.groups.append((boxes, lo[boxes, axis], (hi[boxes, axis] - lo[boxes, axis]).max()))

    def pairs(self, points, reach=None):
        """Every pair (i, j) of a point and a box that holds it (points_in_boxes's)."""
        if not len(points) or not self.groups:
            return
        reach = np.zeros_like(points) if reach is None else reach
        x = points[:, self.axis]
        # (twice in_box's pad and the reach: rounding within them)
        pad = 2e-9 * (np.abs(points).max(axis=1) + 1.0) + 2 * reach[:, self.axis]
        for order, low, longest in self.groups:
            first = np.searchsorted(low, x - pad - 2 * longest, "left")
            count = np.searchsorted(low, x + pad, "right") - first
            yield from _expanded(points, reach, self.lo, self.hi, order, first, count)


def _expanded(points, reach, lo, hi, order, first, count):
    """The pairs of each point i with order[first[i]:first[i] + count[i]] that in_box keeps
    (the box grown by the point's reach), some at a time."""
    cuts = np.searchsorted(np.cumsum(count),
                           np.arange(PAIRS_AT_ONCE, count.sum(), PAIRS_AT_ONCE))
    for rows in np.split(np.arange(len(points)), cuts):
        n = count[rows]
        i = np.repeat(rows, n)
        j = order[np.repeat(first[rows], n) + np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)]
        inside = in_box(points[i], lo[j] - reach[i], hi[j] + reach[i])
        yield i[inside], j[inside]


class BoxGrid:
    """The boxes lo..hi ((N, 3) numpy) in a uniform grid of cells about as large as the median
    box, for many point queries against one scene's boxes (``pairs``: what points_in_boxes
    gives without a reach). A box spanning more than CELLS_PER_BOX cells (a floor under a mesh)
    is swept instead (BoxSweep): a sweep along one axis meets every box of a grid's
    strip, and on a grid of 40,000 triangles that was 4.4 s of a render."""

    CELLS_PER_BOX = 64

    def __init__(self, lo, hi):
        self.lo, self.hi = lo, hi
        # (registered padded by twice any point's in_box pad within the boxes' range)
        pad = 2e-9 * (max(np.abs(lo).max(initial=0.0), np.abs(hi).max(initial=0.0)) + 1.0)
        extent = (hi - lo).max(axis=1)
        # the middle extent by np.partition: np.median imports numpy.ma (23 ms a process)
        middle = float(np.partition(extent, len(extent) // 2)[len(extent) // 2]) \
            if len(extent) else 1.0
        self.cell = max(middle, pad, 1e-300)
        first, last = self._cells(lo - pad), self._cells(hi + pad)
        span = last - first + 1
        small = span.prod(axis=1) <= self.CELLS_PER_BOX
        self.big = np.flatnonzero(~small)
        self.swept = BoxSweep(lo[self.big], hi[self.big])
        boxes = np.flatnonzero(small)
        first, span = first[boxes], span[boxes]
        count = span.prod(axis=1)
        box = np.repeat(boxes, count)
        k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        sx, sy = np.repeat(span[:, 0], count), np.repeat(span[:, 1], count)
        cells = np.repeat(first, count, axis=0) + np.stack([k % sx, (k // sx) % sy,
                                                            k // (sx * sy)], axis=1)
        keys = self._keys(cells)
        order = np.lexsort((box, keys))
        keys, box = keys[order], box[order]
        once = np.ones(len(keys), dtype=bool)  # (two cells of one box may share a hash)
        once[1:] = (keys[1:] != keys[:-1]) | (box[1:] != box[:-1])
        self.keys, self.boxes = keys[once], box[once]

    def _cells(self, points):
        return np.floor(points / self.cell).astype(np.int64)

    @staticmethod
    def _keys(cells):
        """One int64 per cell (a hash: cells that collide only add candidates, in_box decides)."""
        return (cells[:, 0] * 73856093) ^ (cells[:, 1] * 19349663) ^ (cells[:, 2] * 83492791)

    def pairs(self, points):
        """Every pair (i, j) of a point and a box that holds it (in_box), some at a time."""
        if not len(points):
            return
        finite = np.isfinite(points).all(axis=1)  # (a NaN point lies in no box)
        keys = self._keys(self._cells(np.where(finite[:, None], points, 0.0)))
        first = np.searchsorted(self.keys, keys, "left")
        count = np.where(finite, np.searchsorted(self.keys, keys, "right") - first, 0)
        yield from _expanded(points, np.zeros_like(points), self.lo, self.hi, self.boxes, first,
                             count)
        for i, j in self.swept.pairs(points):
            yield i, self.big[j]
