"""A 3D world of oriented boxes, spheres and cylinders, for robot arms, with python-fcl
collision objects; read from a scene YAML or from a MoveIt PlanningScene.

The arm's signed distance to it (robots/arm.py) is python-fcl's: exact distance between
separated convex shapes, and minus the penetration depth (EPA) between overlapping ones.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from functools import cached_property

import fcl
import numba
import numpy as np
from scipy.spatial.transform import Rotation

from ccgp_torch.config import (
    Box3Spec,
    CylinderSpec,
    MoveItSceneConfig,
    SceneConfig,
    SphereSpec,
)


def _no_rotations() -> np.ndarray:
    return np.zeros((0, 3, 3))


@dataclass(frozen=True)
class Scene:
    """Obstacles of a 3D world (float64 numpy arrays), in the robot base's frame.

    Attributes:
        box_centers: (B, 3); box_sizes: (B, 3) full extents along the box's own axes;
            box_rotations: (B, 3, 3) box frame -> world (identity when not given).
        sphere_centers: (S, 3); sphere_radii: (S,).
        cylinder_centers: (C, 3); cylinder_radii, cylinder_lengths: (C,) (the length along the
            cylinder's own z axis, as in fcl and MoveIt); cylinder_rotations: (C, 3, 3).
    """

    box_centers: np.ndarray
    box_sizes: np.ndarray
    sphere_centers: np.ndarray
    sphere_radii: np.ndarray
    box_rotations: np.ndarray = field(default_factory=_no_rotations)
    cylinder_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    cylinder_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cylinder_lengths: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cylinder_rotations: np.ndarray = field(default_factory=_no_rotations)

    def __post_init__(self) -> None:
        if len(self.box_rotations) != len(self.box_centers):  # axis-aligned boxes
            identity = np.broadcast_to(np.eye(3), (len(self.box_centers), 3, 3)).copy()
            object.__setattr__(self, "box_rotations", identity)
        # Compile (or load numba's cache) now, not inside a planner's time budget.
        scene_distances(np.zeros((0, 3)), *self.distance_arrays)

    @classmethod
    def from_config(cls, config: SceneConfig) -> Scene:
        """Build a scene from its config, drawing the random obstacles from their seed.

        Random obstacles whose surface comes within `min_base_clearance` of the origin (the
        robot's base) are redrawn, so that the arm is never born inside one.
        """
        boxes = [o for o in config.obstacles if isinstance(o, Box3Spec)]
        spheres = [o for o in config.obstacles if isinstance(o, SphereSpec)]
        cylinders = [o for o in config.obstacles if isinstance(o, CylinderSpec)]
        box_c, box_s = [b.center for b in boxes], [b.size for b in boxes]
        box_q = [b.orientation for b in boxes]
        sph_c, sph_r = [s.center for s in spheres], [s.radius for s in spheres]
        r = config.random
        if r is not None:
            rng = np.random.default_rng(r.seed)
            for count, extent, centers in (
                (r.boxes, r.box_size * np.sqrt(3) / 2, box_c),
                (r.spheres, r.sphere_radius, sph_c),
            ):
                while count:
                    c = rng.uniform(r.center_low, r.center_high)
                    if np.linalg.norm(c) - extent >= r.min_base_clearance:
                        centers.append(c.tolist())
                        count -= 1
            box_s += [(r.box_size,) * 3] * r.boxes
            box_q += [(0.0, 0.0, 0.0, 1.0)] * r.boxes
            sph_r += [r.sphere_radius] * r.spheres
        return cls(
            box_centers=np.asarray(box_c, dtype=np.float64).reshape(-1, 3),
            box_sizes=np.asarray(box_s, dtype=np.float64).reshape(-1, 3),
            sphere_centers=np.asarray(sph_c, dtype=np.float64).reshape(-1, 3),
            sphere_radii=np.asarray(sph_r, dtype=np.float64).reshape(-1),
            box_rotations=_matrices(box_q),
            cylinder_centers=np.asarray([c.center for c in cylinders]).reshape(-1, 3),
            cylinder_radii=np.asarray([c.radius for c in cylinders], dtype=np.float64),
            cylinder_lengths=np.asarray([c.length for c in cylinders], dtype=np.float64),
            cylinder_rotations=_matrices([c.orientation for c in cylinders]),
        )

    @classmethod
    def from_moveit(cls, config: MoveItSceneConfig) -> Scene:
        """The collision objects of a MoveIt PlanningScene YAML (moveit_msgs/PlanningScene:
        `world.collision_objects`, each with `primitives` and `primitive_poses` and, where
        present, an object `pose` that the primitive poses are relative to). The scene's
        frame is taken to be the robot base's (the MotionBenchMaker scenes' virtual joint is
        the identity)."""
        from ccgp_torch.worlds.moveit import moveit_scene_config

        return cls.from_config(moveit_scene_config(config.scene))

    @property
    def num_obstacles(self) -> int:
        return len(self.box_centers) + len(self.sphere_centers) + len(self.cylinder_centers)

    def content_hash(self) -> str:
        """sha256 of the scene's geometry: datasets and checkpoints record it. An
        axis-aligned scene of boxes and spheres hashes as it did before rotations and
        cylinders existed, so its checkpoints stay valid."""
        payload = {
            "boxes": np.concatenate([self.box_centers, self.box_sizes], 1).tolist(),
            "spheres": np.concatenate(
                [self.sphere_centers, self.sphere_radii[:, None]], 1
            ).tolist(),
        }
        if not np.array_equal(
            self.box_rotations, np.broadcast_to(np.eye(3), (len(self.box_rotations), 3, 3))
        ):
            payload["box_rotations"] = self.box_rotations.tolist()
        if len(self.cylinder_centers):
            payload["cylinders"] = np.concatenate(
                [
                    self.cylinder_centers,
                    self.cylinder_radii[:, None],
                    self.cylinder_lengths[:, None],
                    self.cylinder_rotations.reshape(-1, 9),
                ],
                1,
            ).tolist()
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) points -> (..., O) the exact signed distance to each obstacle (boxes,
        spheres, cylinders; negative inside), computed in each obstacle's own frame."""
        points = np.asarray(points, dtype=np.float64)
        flat = np.ascontiguousarray(points.reshape(-1, 3))
        return scene_distances(flat, *self.distance_arrays).reshape(*points.shape[:-1], -1)

    @cached_property
    def distance_arrays(self) -> tuple[np.ndarray, ...]:
        """What `scene_distances` reads (float64, contiguous)."""
        arrays = (
            self.box_centers,
            self.box_sizes / 2,
            self.box_rotations,
            self.sphere_centers,
            self.sphere_radii,
            self.cylinder_centers,
            self.cylinder_radii,
            self.cylinder_lengths / 2,
            self.cylinder_rotations,
        )
        return tuple(np.ascontiguousarray(a, dtype=np.float64) for a in arrays)

    def lower_bounds(self, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """(..., 3) centres and (...) radii of balls -> (..., O) a lower bound of the signed
        distance between anything inside each ball and each obstacle (boxes, spheres,
        cylinders).

        The signed distance to a convex obstacle is 1-Lipschitz and a ball's penetration
        depth is its radius minus its centre's signed distance, so sdf(centre) - radius bounds
        both the distance and minus the depth of whatever the ball encloses.
        """
        return self.signed_distance(centers) - radii[..., None]

    def collision_objects(self) -> list[fcl.CollisionObject]:
        """One python-fcl object per obstacle, in the order of `lower_bounds`."""
        objects = [
            fcl.CollisionObject(fcl.Box(*size), fcl.Transform(rotation, center))
            for center, size, rotation in zip(
                self.box_centers, self.box_sizes, self.box_rotations, strict=True
            )
        ]
        objects += [
            fcl.CollisionObject(fcl.Sphere(float(radius)), fcl.Transform(center))
            for center, radius in zip(self.sphere_centers, self.sphere_radii, strict=True)
        ]
        objects += [
            fcl.CollisionObject(fcl.Cylinder(float(r), float(length)), fcl.Transform(rot, c))
            for c, r, length, rot in zip(
                self.cylinder_centers,
                self.cylinder_radii,
                self.cylinder_lengths,
                self.cylinder_rotations,
                strict=True,
            )
        ]
        return objects

    def hull_points(self) -> list[np.ndarray]:
        """Per box and cylinder, (P, 3) points whose convex hull is it (a cylinder's rims as
        48-gons), for pictures of the scene from any side."""
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T / 2
        out = [
            c + (corners * s) @ r.T
            for c, s, r in zip(self.box_centers, self.box_sizes, self.box_rotations, strict=True)
        ]
        angle = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        for c, radius, length, r in zip(
            self.cylinder_centers,
            self.cylinder_radii,
            self.cylinder_lengths,
            self.cylinder_rotations,
            strict=True,
        ):
            rim = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
            ends = [np.column_stack([rim, np.full(48, z)]) for z in (-length / 2, length / 2)]
            out.append(c + np.concatenate(ends) @ r.T)
        return out


@numba.njit(cache=True)
def scene_distances(
    points, box_centers, box_half, box_rotations, sphere_centers, sphere_radii,
    cylinder_centers, cylinder_radii, cylinder_half_lengths, cylinder_rotations,
):  # fmt: skip
    """(P, 3) points -> (P, O) Scene.signed_distance (`distances_into`). Compiled: the arms'
    geometric mean and clearance evaluate it for every collision sphere of every state, where
    numpy's per-call overhead on (P, O, 3) arrays dominated."""
    count = len(box_centers) + len(sphere_centers) + len(cylinder_centers)
    out = np.empty((len(points), count))
    distances_into(
        points, box_centers, box_half, box_rotations, sphere_centers, sphere_radii,
        cylinder_centers, cylinder_radii, cylinder_half_lengths, cylinder_rotations, out,
    )  # fmt: skip
    return out


@numba.njit(cache=True)
def distances_into(
    points, box_centers, box_half, box_rotations, sphere_centers, sphere_radii,
    cylinder_centers, cylinder_radii, cylinder_half_lengths, cylinder_rotations, out,
):  # fmt: skip
    """out (P, O) <- the signed distance of each point to each obstacle (boxes, then spheres,
    then cylinders), the points in the inner loop: one obstacle's numbers stay in registers
    and the loop vectorises (point by point, with a branch on the kind, the arm's sphere
    clearance spent 3.5x as long on its bounds). The same formulas as `least_distance`."""
    nb, ns = len(box_centers), len(sphere_centers)
    for j in range(nb):
        for i in range(len(points)):
            out[i, j] = _box_distance(points, i, j, box_centers, box_half, box_rotations)
    for j in range(ns):
        for i in range(len(points)):
            out[i, nb + j] = _sphere_distance(points, i, j, sphere_centers, sphere_radii)
    for j in range(len(cylinder_centers)):
        for i in range(len(points)):
            out[i, nb + ns + j] = _cylinder_distance(
                points, i, j, cylinder_centers, cylinder_radii, cylinder_half_lengths,
                cylinder_rotations,
            )  # fmt: skip


@numba.njit(cache=True)
def least_distance(
    points, rows, begin, end, offsets, j, box_centers, box_half, box_rotations,
    sphere_centers, sphere_radii, cylinder_centers, cylinder_radii, cylinder_half_lengths,
    cylinder_rotations,
):  # fmt: skip
    """The least of obstacle j's signed distance (boxes, then spheres, then cylinders) minus
    offsets[k] over the points k = rows[begin:end]: an arm link's spheres against one obstacle.
    The kind is decided once, outside the loop (with a branch per point, as a distance per
    call, the Panda's collision checks took 2.1x as long), and the loop is written in scalars
    and indices: array views cost an atomic reference count each."""
    nb, ns = len(box_centers), len(sphere_centers)
    least = np.inf
    if j < nb:
        for m in range(begin, end):
            k = rows[m]
            d = _box_distance(points, k, j, box_centers, box_half, box_rotations)
            least = min(least, d - offsets[k])
    elif j < nb + ns:
        for m in range(begin, end):
            k = rows[m]
            d = _sphere_distance(points, k, j - nb, sphere_centers, sphere_radii)
            least = min(least, d - offsets[k])
    else:
        for m in range(begin, end):
            k = rows[m]
            d = _cylinder_distance(
                points, k, j - nb - ns, cylinder_centers, cylinder_radii,
                cylinder_half_lengths, cylinder_rotations,
            )  # fmt: skip
            least = min(least, d - offsets[k])
    return least


@numba.njit(cache=True)
def _box_distance(points, i, j, centers, half, rotations):
    """Box j's signed distance from points[i]'s excess over its half extents in its frame."""
    x, y, z = _to_frame(points, i, centers, rotations, j)
    return _excess_distance(abs(x) - half[j, 0], abs(y) - half[j, 1], abs(z) - half[j, 2])


@numba.njit(cache=True)
def _sphere_distance(points, i, j, centers, radii):
    gap = (
        (points[i, 0] - centers[j, 0]) ** 2
        + (points[i, 1] - centers[j, 1]) ** 2
        + (points[i, 2] - centers[j, 2]) ** 2
    )
    return math.sqrt(gap) - radii[j]


@numba.njit(cache=True)
def _cylinder_distance(points, i, j, centers, radii, half_lengths, rotations):
    """Cylinder j's signed distance from points[i]'s radial and axial excesses."""
    x, y, z = _to_frame(points, i, centers, rotations, j)
    return _excess_distance(math.hypot(x, y) - radii[j], abs(z) - half_lengths[j], -np.inf)


@numba.njit(cache=True)
def _to_frame(points, i, centers, rotations, j):
    """R_j^T (points[i] - c_j): a world point in obstacle j's frame (the axes are R_j's
    columns). Indices, not views: a view costs an atomic reference count."""
    x, y, z = (
        points[i, 0] - centers[j, 0],
        points[i, 1] - centers[j, 1],
        points[i, 2] - centers[j, 2],
    )
    r = rotations
    return (
        x * r[j, 0, 0] + y * r[j, 1, 0] + z * r[j, 2, 0],
        x * r[j, 0, 1] + y * r[j, 1, 1] + z * r[j, 2, 1],
        x * r[j, 0, 2] + y * r[j, 1, 2] + z * r[j, 2, 2],
    )


@numba.njit(cache=True)
def _excess_distance(qx, qy, qz):
    """A box's signed distance from the point's excesses over its half extents."""
    outside = math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2)
    return outside + min(max(qx, qy, qz), 0.0)


def _matrices(quaternions: list) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (x, y, z, w) quaternions."""
    if not quaternions:
        return _no_rotations()
    return Rotation.from_quat(np.asarray(quaternions, dtype=np.float64)).as_matrix()
