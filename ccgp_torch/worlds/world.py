"""A 2D world of boxes, circles and meshes (their cross-sections), and the robot disc's signed
distance to it.

The distance is written by hand in torch (not fcl) because it is the inner loop of data
collection and evaluation: closed forms batched over (..., 2) points beat a per-pair library
call by orders of magnitude. tests/test_worlds.py checks it against python-fcl.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import numba
import numpy as np
import torch

from ccgp_torch.config import (
    BoxSpec,
    CircleSpec,
    MeshSpec,
    MoveItSceneConfig,
    SceneConfig,
    WorldConfig,
    load_world_config,
)
from ccgp_torch.devices import options_of
from ccgp_torch.errors import ConfigError
from ccgp_torch.files import display_path
from ccgp_torch.worlds.mesh import cross_section, ring_edges
from ccgp_torch.worlds.polygons import polygon_sdf, polygon_segment_distance
from ccgp_torch.worlds.scene import Scene

Points = TypeVar("Points", torch.Tensor, np.ndarray)  # torch, or numpy for the planner's fast path


@dataclass(frozen=True)
class World:
    """Obstacles and bounds; all arrays float64 numpy, converted to tensors on demand.

    Attributes:
        bounds: (2, 2) [[xmin, xmax], [ymin, ymax]], metres.
        robot_radius: radius of the robot disc, metres.
        box_centers: (B, 2); box_half_sizes: (B, 2).
        circle_centers: (C, 2); circle_radii: (C,).
        edges: (E, 2, 2) polygon edges of the meshes' cross-sections; edge_groups: (E,) which
            mesh body (one region, even-odd rule) each edge bounds.
    """

    bounds: np.ndarray
    robot_radius: float
    box_centers: np.ndarray
    box_half_sizes: np.ndarray
    circle_centers: np.ndarray
    circle_radii: np.ndarray
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    edge_groups: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def from_config(cls, config: WorldConfig) -> World:
        """Build a world from its config, drawing the random obstacles from their seed."""
        boxes = [o for o in config.obstacles if isinstance(o, BoxSpec)]
        circles = [o for o in config.obstacles if isinstance(o, CircleSpec)]
        box_c = [b.center for b in boxes]
        box_h = [(b.size[0] / 2, b.size[1] / 2) for b in boxes]
        circ_c = [c.center for c in circles]
        circ_r = [c.radius for c in circles]
        meshes = [  # one polygon group per body of each mesh
            ring_edges(body)
            for o in config.obstacles
            if isinstance(o, MeshSpec)
            for body in cross_section(o.path, o.height)
        ]
        if config.random is not None:
            r = config.random
            rng = np.random.default_rng(r.seed)
            box_c += rng.uniform(r.center_low, r.center_high, (r.boxes, 2)).tolist()
            box_h += [(r.box_size / 2, r.box_size / 2)] * r.boxes
            circ_c += rng.uniform(r.center_low, r.center_high, (r.circles, 2)).tolist()
            circ_r += [r.circle_radius] * r.circles
        return cls(
            bounds=np.asarray(config.bounds, dtype=np.float64),
            robot_radius=float(config.robot_radius),
            box_centers=np.asarray(box_c, dtype=np.float64).reshape(-1, 2),
            box_half_sizes=np.asarray(box_h, dtype=np.float64).reshape(-1, 2),
            circle_centers=np.asarray(circ_c, dtype=np.float64).reshape(-1, 2),
            circle_radii=np.asarray(circ_r, dtype=np.float64).reshape(-1),
            edges=np.concatenate([np.zeros((0, 2, 2)), *meshes]),
            edge_groups=np.concatenate(
                [np.zeros(0, dtype=np.int64)]
                + [np.full(len(e), i, dtype=np.int64) for i, e in enumerate(meshes)]
            ),
        )

    def obstacle_past_bounds(self) -> str | None:
        """The first obstacle that reaches past the bounds, in words (None if none does):
        the planner's state space is the bounds, so an obstacle there is a mistake."""
        c, h, r = self.box_centers, self.box_half_sizes, self.circle_radii[:, None]
        spans = [("box", lo, hi) for lo, hi in zip(c - h, c + h, strict=True)]
        c = self.circle_centers
        spans += [("circle", lo, hi) for lo, hi in zip(c - r, c + r, strict=True)]
        for body in range(self.num_bodies):
            points = self.edges[self.edge_groups == body].reshape(-1, 2)
            spans.append(("mesh body", points.min(0), points.max(0)))
        lo_bound, hi_bound = self.bounds[:, 0], self.bounds[:, 1]
        for kind, lo, hi in spans:
            if np.any(lo < lo_bound - 1e-9) or np.any(hi > hi_bound + 1e-9):
                return (
                    f"a {kind} spans x [{lo[0]:g}, {hi[0]:g}], y [{lo[1]:g}, {hi[1]:g}], past "
                    f"the bounds x [{lo_bound[0]:g}, {hi_bound[0]:g}], y [{lo_bound[1]:g}, "
                    f"{hi_bound[1]:g}]"
                )
        return None

    @property
    def num_bodies(self) -> int:
        return int(self.edge_groups.max()) + 1 if len(self.edge_groups) else 0

    @property
    def num_obstacles(self) -> int:
        return len(self.box_centers) + len(self.circle_centers) + self.num_bodies

    def _mesh_args(self, like: torch.Tensor) -> tuple:
        kw = options_of(like)
        edges = torch.as_tensor(self.edges, **kw)
        return edges, torch.as_tensor(self.edge_groups, device=like.device), self.num_bodies

    def content_hash(self) -> str:
        """sha256 of the world's geometry: datasets and checkpoints record it."""
        payload = {
            "bounds": self.bounds.tolist(),
            "robot_radius": self.robot_radius,
            "boxes": np.concatenate([self.box_centers, self.box_half_sizes], 1).tolist(),
            "circles": np.concatenate(
                [self.circle_centers, self.circle_radii[:, None]], 1
            ).tolist(),
        }
        if len(self.edges):
            payload["edges"] = self.edges.round(12).tolist()
            payload["edge_groups"] = self.edge_groups.tolist()
        blob = json.dumps(payload, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def signed_distance(self, points: Points) -> Points:
        """Signed distance of the robot disc centred at each point to the nearest obstacle.

        Box SDF: with q = |p - c| - h, d = ||max(q, 0)|| + min(max(q_x, q_y), 0): exact outside
        (Euclidean distance) and inside (minus the distance to the nearest side). Circle:
        ||p - c|| - r. The disc's radius is subtracted from both. Where obstacles overlap, the
        minimum over obstacles is exact outside all of them and a lower bound on the depth inside.

        Args:
            points: (..., 2) robot centres, metres: a torch tensor, or a numpy array (then
                computed in numpy, without torch's per-call overhead on the planner's small
                batches, unless the world has mesh bodies).
        Returns:
            (...,) signed distance, metres; +inf when the world has no obstacles.
        """
        if isinstance(points, np.ndarray):
            if self.num_bodies:
                return self.signed_distance(torch.as_tensor(points)).numpy()
            return self._signed_distance_numpy(points)
        per_obstacle = self.obstacle_distances(points)
        if not per_obstacle.shape[-1]:
            return torch.full(points.shape[:-1], float("inf"), **options_of(points))
        return per_obstacle.min(-1).values

    def obstacle_distances(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 2) robot centres -> (..., K) the disc's signed distance to each of the K
        obstacles (boxes, circles, then polygon bodies), metres."""
        parts = [self._box_sdf(points), self._circle_sdf(points)]
        if self.num_bodies:
            parts.append(polygon_sdf(points, *self._mesh_args(points)))
        return torch.cat(parts, -1) - self.robot_radius

    def _signed_distance_numpy(self, p: np.ndarray) -> np.ndarray:
        """`signed_distance` of boxes and circles, compiled (the same closed forms)."""
        flat = np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 2)
        return disc_distance(flat, *self.disc_geometry()).reshape(p.shape[:-1])

    def disc_geometry(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """What `disc_distance` reads: box centres and half sizes, circle centres and radii,
        the robot's radius (float64, contiguous)."""
        boxes, half, circles, radii = (
            np.ascontiguousarray(a, dtype=np.float64)
            for a in (self.box_centers, self.box_half_sizes, self.circle_centers, self.circle_radii)
        )
        return boxes, half, circles, radii, float(self.robot_radius)

    def segment_distance(self, start: torch.Tensor, end: torch.Tensor) -> torch.Tensor:
        """The minimum of `signed_distance` over each straight segment (the swept robot disc).

        Negative exactly when the disc collides somewhere on the segment, not only at its ends.
        Exact, in closed form: along a line the signed distance to a box is convex and piecewise
        linear or distance-to-a-corner, so its minimum lies at an end point, where the line
        crosses a line x = c_x, c_x +- h_x, y = c_y, c_y +- h_y or a diagonal |x - c_x| - h_x =
        |y - c_y| - h_y (the pieces' borders), or at a corner's projection onto the segment;
        for a circle, at the point closest to its centre.

        Args:
            start, end: (..., 2) segment end points, metres.
        Returns:
            (...,) minimum signed distance along each segment, metres.
        """
        kw = options_of(start)
        d = torch.full(start.shape[:-1], float("inf"), **kw)
        p0 = start[..., None, None, :]  # (..., 1, 1, 2)
        step = (end - start)[..., None, None, :]
        if len(self.box_centers):
            c = torch.as_tensor(self.box_centers, **kw)[:, None, :]  # (B, 1, 2)
            h = torch.as_tensor(self.box_half_sizes, **kw)[:, None, :]
            signs = torch.tensor([-1.0, 0.0, 1.0], **kw)
            # Axis-parallel borders: coordinate k equals c_k + sign * h_k.
            lines = c + signs[:, None] * h  # (B, 3, 2)
            s_axis = (lines - p0) / step  # (..., B, 3, 2)
            # Diagonals a (x - c_x) + b (y - c_y) = h_x - h_y, a, b in {-1, 1}.
            ab = torch.tensor([[1.0, -1.0], [1.0, 1.0], [-1.0, -1.0], [-1.0, 1.0]], **kw)
            rhs = (h[..., 0] - h[..., 1]) + (ab * c).sum(-1)  # (B, 4)
            s_diag = (rhs - (ab * p0).sum(-1)) / (ab * step).sum(-1)  # (..., B, 4)
            corners = (
                c + torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]], **kw) * h
            )  # (B, 4, 2)
            length2 = step.square().sum(-1).clamp_min(1e-300)
            s_corner = ((corners - p0) * step).sum(-1) / length2  # (..., B, 4)
            ends = torch.tensor([0.0, 1.0], **kw).expand(*s_diag.shape[:-1], 2)
            s = torch.cat([s_axis.flatten(-2), s_diag, s_corner, ends], -1)  # (..., B, 16)
            s = torch.nan_to_num(s, nan=0.0, posinf=0.0, neginf=0.0).clamp(0.0, 1.0)
            p = (p0 + s[..., None] * step).transpose(-3, -2)  # (..., 16, B, 2)
            sdf = self._box_sdf(p, pairwise=False)  # (..., 16, B)
            d = torch.minimum(d, sdf.flatten(-2).min(-1).values)
        if len(self.circle_centers):
            c = torch.as_tensor(self.circle_centers, **kw)
            step = (end - start)[..., None, :]  # (..., 1, 2)
            length2 = step.square().sum(-1).clamp_min(1e-300)
            s = (((c - start[..., None, :]) * step).sum(-1) / length2).clamp(0.0, 1.0)
            p = start[..., None, :] + s[..., None] * step  # the closest point to each centre
            d = torch.minimum(d, self._circle_sdf(p, pairwise=False).min(-1).values)
        if self.num_bodies:
            meshes = polygon_segment_distance(start, end, *self._mesh_args(start))
            d = torch.minimum(d, meshes.min(-1).values)
        return d - self.robot_radius

    def _box_sdf(self, p: torch.Tensor, pairwise: bool = True) -> torch.Tensor:
        """Signed distance to each box: (..., 2) -> (..., B), or (..., B, 2) -> (..., B)."""
        kw = options_of(p)
        if pairwise:
            p = p.unsqueeze(-2)
        q = (p - torch.as_tensor(self.box_centers, **kw)).abs() - torch.as_tensor(
            self.box_half_sizes, **kw
        )  # (..., B, 2)
        return q.clamp_min(0).norm(dim=-1) + q.max(-1).values.clamp_max(0)

    def _circle_sdf(self, p: torch.Tensor, pairwise: bool = True) -> torch.Tensor:
        """Signed distance to each circle: (..., 2) -> (..., C), or (..., C, 2) -> (..., C)."""
        kw = options_of(p)
        if pairwise:
            p = p.unsqueeze(-2)
        centers = torch.as_tensor(self.circle_centers, **kw)
        return (p - centers).norm(dim=-1) - torch.as_tensor(self.circle_radii, **kw)


# What `World.disc_geometry` gives of no world: the arguments a compiled function that also
# serves other robots takes in its place.
NO_DISC_GEOMETRY = (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), 0.0)


@numba.njit(cache=True, inline="always")
def _box_distance(points, i, j, box_centers, box_half_sizes):
    """The signed distance of points[i] to box j."""
    qx = abs(points[i, 0] - box_centers[j, 0]) - box_half_sizes[j, 0]
    qy = abs(points[i, 1] - box_centers[j, 1]) - box_half_sizes[j, 1]
    return math.hypot(max(qx, 0.0), max(qy, 0.0)) + min(max(qx, qy), 0.0)


@numba.njit(cache=True, inline="always")
def _circle_distance(points, i, j, circle_centers, circle_radii):
    """The signed distance of points[i] to circle j."""
    gap = math.hypot(points[i, 0] - circle_centers[j, 0], points[i, 1] - circle_centers[j, 1])
    return gap - circle_radii[j]


@numba.njit(cache=True)
def disc_distance(points, box_centers, box_half_sizes, circle_centers, circle_radii, radius):
    """(m, 2) disc centres -> (m,) World.signed_distance of boxes and circles. Compiled: the
    certified validator's compiled walk calls it for the geometric prior mean."""
    out = np.empty(len(points))
    for i in range(len(points)):
        d = np.inf
        for j in range(len(box_centers)):
            d = min(d, _box_distance(points, i, j, box_centers, box_half_sizes))
        for j in range(len(circle_centers)):
            d = min(d, _circle_distance(points, i, j, circle_centers, circle_radii))
        out[i] = d - radius
    return out


@numba.njit(cache=True)
def disc_nearest_two(points, box_centers, box_half_sizes, circle_centers, circle_radii, radius):
    """(m, 2) disc centres -> (m, 2) the disc's signed distances to its nearest and its
    second-nearest obstacle (World.obstacle_distances' two smallest, ascending; inf where the
    world has fewer obstacles): the clearance features of the compiled walk."""
    out = np.full((len(points), 2), np.inf)
    for i in range(len(points)):
        for j in range(len(box_centers)):
            _keep_two(out, i, _box_distance(points, i, j, box_centers, box_half_sizes) - radius)
        for j in range(len(circle_centers)):
            d = _circle_distance(points, i, j, circle_centers, circle_radii) - radius
            _keep_two(out, i, d)
    return out


@numba.njit(cache=True, inline="always")
def _keep_two(out, i, d):
    """out[i] <- the two smallest of out[i, 0] <= out[i, 1] and d, ascending."""
    if d < out[i, 0]:
        out[i, 1], out[i, 0] = out[i, 0], d
    elif d < out[i, 1]:
        out[i, 1] = d


def load_world(path: Path | str) -> World | Scene:
    """Read a world YAML file (see configs/worlds/): a 2D World, or a 3D Scene for arms (a
    scene YAML, or a MoveIt planning scene)."""
    config = load_world_config(path)
    if isinstance(config, MoveItSceneConfig):
        return Scene.from_moveit(config)
    if isinstance(config, SceneConfig):
        return Scene.from_config(config)
    return bounded_world(config, path)


def bounded_world(config: WorldConfig, path: Path | str, what: str = "") -> World:
    """The world of `config` (read from `path`; `what` names it further, e.g. a scene of its
    generator), refused when an obstacle lies past its bounds."""
    world = World.from_config(config)
    problem = world.obstacle_past_bounds()
    if problem:
        raise ConfigError(
            f"{display_path(Path(path))}{what}: field 'bounds': {problem}; the planner's states "
            "lie within the bounds, so widen them or move the obstacle",
            "bounds",
        )
    return world


def world_mismatch(
    recorded_hash: str | None, recorded_world: str | None, world: World | Scene, world_path: Path
) -> str | None:
    """None when a dataset's or checkpoint's world hash is the hash of `world` (read from
    `world_path`); else what each side has, in words."""
    ours = world.content_hash()
    if recorded_hash == ours:
        return None
    theirs = recorded_world or "a world it does not name"
    return (
        f"it was made in {theirs} (world hash {str(recorded_hash)[:12]}), the config names "
        f"{display_path(world_path)} (world hash {ours[:12]})"
    )
