"""Signed distance to polygonal regions (a mesh's cross-section), batched in torch.

A region is a set of closed rings (outer boundaries and holes) under the even-odd rule, given
by its edges; several regions are told apart by a group index per edge. Written by hand in
torch, like the box and circle distances, because it is the inner loop of collection and
execution (a point against a hundred edges is one broadcast); tests/test_worlds.py checks it
against trimesh's and python-fcl's distances to the mesh itself.
"""

from __future__ import annotations

import torch


def _point_segment_distance(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(..., 1, 2) points, (E, 2) segments a-b -> (..., E) Euclidean distances."""
    ab = b - a
    t = (((p - a) * ab).sum(-1) / ab.square().sum(-1).clamp_min(1e-300)).clamp(0.0, 1.0)
    return (p - (a + t[..., None] * ab)).norm(dim=-1)


def _per_group(values: torch.Tensor, group: torch.Tensor, groups: int, reduce: str) -> torch.Tensor:
    """(..., E) -> (..., G): reduce each group's edges ('amin' or 'sum')."""
    index = group.expand(*values.shape[:-1], -1)
    fill = float("inf") if reduce == "amin" else 0.0
    out = values.new_full((*values.shape[:-1], groups), fill)
    return out.scatter_reduce(-1, index, values, reduce=reduce, include_self=True)


def _inside(p: torch.Tensor, a: torch.Tensor, b: torch.Tensor, group: torch.Tensor, groups: int):
    """(..., 1, 2) -> (..., G) bool: an odd number of the group's edges cross the ray +x."""
    ay, by = a[:, 1], b[:, 1]
    y, x = p[..., 1], p[..., 0]
    straddles = (ay > y) != (by > y)
    x_cross = a[:, 0] + (y - ay) * (b[:, 0] - a[:, 0]) / torch.where(by == ay, 1.0, by - ay)
    crossings = (straddles & (x < x_cross)).to(p.dtype)
    return _per_group(crossings, group, groups, "sum").remainder(2) == 1


def polygon_sdf(points: torch.Tensor, edges: torch.Tensor, group: torch.Tensor, groups: int):
    """(..., 2) points -> (..., G) signed distance to each region (negative inside)."""
    p = points[..., None, :]
    a, b = edges[:, 0], edges[:, 1]
    dist = _per_group(_point_segment_distance(p, a, b), group, groups, "amin")
    return torch.where(_inside(p, a, b, group, groups), -dist, dist)


def _cross(u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def polygon_segment_distance(
    start: torch.Tensor, end: torch.Tensor, edges: torch.Tensor, group: torch.Tensor, groups: int
) -> torch.Tensor:
    """(..., 2) segments -> (..., G): min signed distance to each region along the segment.

    Exact where the segment stays outside a region: the least of the distances between the
    segment and the region's edges (zero if they cross). Where it touches or enters the region
    the value is negative: the smaller of the end points' signed distances if one lies inside,
    else -1e-12 (the segment passes through; the depth it reaches is not computed).
    """
    a, b = edges[:, 0], edges[:, 1]
    p, q = start[..., None, :], end[..., None, :]
    # Segment-segment distance: 0 if they properly intersect, else the least end-point distance.
    d = torch.stack(
        [
            _point_segment_distance(p, a, b),
            _point_segment_distance(q, a, b),
            _segment_to_points(a, p, q),
            _segment_to_points(b, p, q),
        ]
    ).amin(0)
    o1, o2 = _cross(q - p, a - p), _cross(q - p, b - p)
    o3, o4 = _cross(b - a, p - a), _cross(b - a, q - a)
    collinear = (o1 == 0) & (o2 == 0)  # then the end-point distances above are exact
    intersect = (o1 * o2 <= 0) & (o3 * o4 <= 0) & ~collinear
    d = torch.where(intersect, torch.zeros_like(d), d)
    dist = _per_group(d, group, groups, "amin")
    ends = torch.minimum(
        polygon_sdf(start, edges, group, groups), polygon_sdf(end, edges, group, groups)
    )
    touched = (dist <= 0) | (ends < 0)
    return torch.where(touched, torch.minimum(ends, torch.full_like(ends, -1e-12)), dist)


def _segment_to_points(c: torch.Tensor, p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """(E, 2) points, (..., 1, 2) segments p-q -> (..., E) distances of points to segments."""
    pq = q - p
    t = (((c - p) * pq).sum(-1) / pq.square().sum(-1).clamp_min(1e-300)).clamp(0.0, 1.0)
    return (c - (p + t[..., None] * pq)).norm(dim=-1)
