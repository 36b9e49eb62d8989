"""A 3D world of boxes and spheres, for robot arms, with python-fcl collision objects.

The arm's signed distance to it (robots/arm.py) is python-fcl's: exact distance between
separated convex shapes, and minus the penetration depth (EPA) between overlapping ones.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import fcl
import numpy as np

from ccgp_torch.config import Box3Spec, SceneConfig, SphereSpec


@dataclass(frozen=True)
class Scene:
    """Obstacles of a 3D world (float64 numpy arrays).

    Attributes:
        box_centers: (B, 3); box_sizes: (B, 3) full extents (axis-aligned).
        sphere_centers: (S, 3); sphere_radii: (S,).
    """

    box_centers: np.ndarray
    box_sizes: np.ndarray
    sphere_centers: np.ndarray
    sphere_radii: np.ndarray

    @classmethod
    def from_config(cls, config: SceneConfig) -> Scene:
        """Build a scene from its config, drawing the random obstacles from their seed.

        Random obstacles whose surface comes within `min_base_clearance` of the origin (the
        robot's base) are redrawn, so that the arm is never born inside one.
        """
        boxes = [o for o in config.obstacles if isinstance(o, Box3Spec)]
        spheres = [o for o in config.obstacles if isinstance(o, SphereSpec)]
        box_c, box_s = [b.center for b in boxes], [b.size for b in boxes]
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
            sph_r += [r.sphere_radius] * r.spheres
        return cls(
            box_centers=np.asarray(box_c, dtype=np.float64).reshape(-1, 3),
            box_sizes=np.asarray(box_s, dtype=np.float64).reshape(-1, 3),
            sphere_centers=np.asarray(sph_c, dtype=np.float64).reshape(-1, 3),
            sphere_radii=np.asarray(sph_r, dtype=np.float64).reshape(-1),
        )

    @property
    def num_obstacles(self) -> int:
        return len(self.box_centers) + len(self.sphere_centers)

    def content_hash(self) -> str:
        """sha256 of the scene's geometry: datasets and checkpoints record it."""
        payload = {
            "boxes": np.concatenate([self.box_centers, self.box_sizes], 1).tolist(),
            "spheres": np.concatenate(
                [self.sphere_centers, self.sphere_radii[:, None]], 1
            ).tolist(),
        }
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()

    def lower_bounds(self, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """(..., 3) centres and (...) radii of balls -> (..., O) a lower bound of the signed
        distance between anything inside each ball and each obstacle (boxes first).

        The signed distance to a box or sphere is 1-Lipschitz and a ball's penetration depth
        is its radius minus its centre's signed distance, so sdf(centre) - radius bounds both
        the distance and minus the depth of whatever the ball encloses.
        """
        p = centers[..., None, :]
        excess = np.abs(p - self.box_centers) - self.box_sizes / 2  # (..., B, 3)
        box = np.linalg.norm(np.maximum(excess, 0), axis=-1) + np.minimum(excess.max(-1), 0)
        sphere = np.linalg.norm(p - self.sphere_centers, axis=-1) - self.sphere_radii
        return np.concatenate([box, sphere], -1) - radii[..., None]

    def sphere_mask(self) -> np.ndarray:
        """(O,) which obstacles, in the order of `lower_bounds`, are spheres."""
        return np.r_[np.zeros(len(self.box_centers), bool), np.ones(len(self.sphere_centers), bool)]

    def collision_objects(self) -> list[fcl.CollisionObject]:
        """One python-fcl object per obstacle, in the order of `lower_bounds`."""
        objects = [
            fcl.CollisionObject(fcl.Box(*size), fcl.Transform(center))
            for center, size in zip(self.box_centers, self.box_sizes, strict=True)
        ]
        objects += [
            fcl.CollisionObject(fcl.Sphere(float(radius)), fcl.Transform(center))
            for center, radius in zip(self.sphere_centers, self.sphere_radii, strict=True)
        ]
        return objects
