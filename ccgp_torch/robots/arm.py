"""A serial arm from a URDF, noisy in joint space, in a 3D Scene of boxes and spheres.

    q[t+1] = q[t] + u[t] + m,  m ~ N(0, q I)      (each joint moves by its command, plus noise)
    z[t+1] = q[t+1] + n,       n ~ N(0, r I)      (joint encoders)

a Kalman filter and an LQR tracker in joint space: the linear robot's model with one dimension
per joint (LinearRobot does the rollouts). Kinematics are pytorch_kinematics' (batched); the
collision geometry is the URDF's box, cylinder and sphere primitives, and the signed distance
between them and the obstacles is python-fcl's (minus the penetration depth when they overlap;
its GJK is accurate to about 1e-4 m on cylinders, far below the data's noise).
"""

from __future__ import annotations

import re
from functools import cached_property
from importlib import resources
from pathlib import Path

import fcl
import numpy as np
import torch
from scipy.spatial.transform import Rotation

from ccgp_torch.config import ArmRobotConfig
from ccgp_torch.errors import ConfigError
from ccgp_torch.polylines import densify, random_lines
from ccgp_torch.robots.linear import LinearRobot, Rollout
from ccgp_torch.worlds.scene import Scene

URDF_DIR = resources.files("ccgp_torch") / "robots" / "urdf"
XML_DECLARATION = re.compile(r"^\s*<\?xml[^>]*\?>")


def read_urdf(urdf: str | Path) -> str:
    """The text of a URDF: a file path, or the name of one shipped in ccgp_torch/robots/urdf."""
    path = Path(urdf)
    if path.is_file():
        return path.read_text()
    shipped = URDF_DIR / str(urdf)
    if shipped.is_file():
        return shipped.read_text()
    names = sorted(p.name for p in URDF_DIR.iterdir() if p.name.endswith(".urdf"))
    raise ConfigError(
        f"field 'robot.urdf': {urdf!r} is neither a file nor a shipped URDF ({', '.join(names)})"
    )


def distance_request() -> fcl.DistanceRequest:
    """Signed distance by FCL's own GJK/EPA (GST_INDEP: ~3x closer to the truth on cylinders
    than libccd, 1e-4 m against 4e-4 m in tests/test_arm.py, at the same cost)."""
    return fcl.DistanceRequest(
        enable_signed_distance=True, gjk_solver_type=fcl.GJKSolverType.GST_INDEP
    )


def _matrix(xyz, rpy) -> np.ndarray:
    """4 x 4 transform of a URDF origin (roll-pitch-yaw about fixed axes: Rz Ry Rx)."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    out[:3, 3] = xyz
    return out


def collision_shapes(urdf_text: str, links: list[str]) -> list[tuple[str, object, np.ndarray]]:
    """(link, fcl geometry, 4 x 4 pose in the link frame) of every collision primitive.

    Raises:
        ConfigError: for collision geometry other than box, cylinder and sphere (meshes).
    """
    from pytorch_kinematics.urdf_parser_py.urdf import URDF, Box, Cylinder, Sphere

    robot = URDF.from_xml_string(urdf_text)
    shapes = []
    for link in robot.links:
        if link.name not in links:
            continue
        for collision in link.collisions:
            geometry, origin = collision.geometry, collision.origin
            if isinstance(geometry, Box):
                shape = fcl.Box(*geometry.size)
            elif isinstance(geometry, Cylinder):
                shape = fcl.Cylinder(geometry.radius, geometry.length)
            elif isinstance(geometry, Sphere):
                shape = fcl.Sphere(geometry.radius)
            else:
                raise ConfigError(
                    f"field 'robot.urdf': link {link.name!r} has {type(geometry).__name__} "
                    "collision geometry; only box, cylinder and sphere are supported"
                )
            xyz = origin.xyz if origin is not None else (0, 0, 0)
            rpy = origin.rpy if origin is not None else (0, 0, 0)
            shapes.append((link.name, shape, _matrix(xyz, rpy)))
    return shapes


def _bounding_radius(shape) -> float:
    """Radius of a sphere about the shape's centre that encloses it."""
    if isinstance(shape, fcl.Box):
        return float(np.linalg.norm(shape.side)) / 2
    if isinstance(shape, fcl.Cylinder):
        return float(np.hypot(shape.radius, shape.lz / 2))
    return float(shape.radius)


def _leaf_link(urdf_text: str) -> str:
    """The URDF's last link: the one no joint has as its parent (the first, if several)."""
    from pytorch_kinematics.urdf_parser_py.urdf import URDF

    robot = URDF.from_xml_string(urdf_text)
    parents = {j.parent for j in robot.joints}
    return next(link.name for link in robot.links if link.name not in parents)


class ArmRobot:
    """The arm's kinematics, collision geometry and joint-space noisy closed loop.

    Args:
        urdf_text: the URDF; end_link: the chain's last link (None: the URDF's leaf link).
        check_spacing: largest joint step between the configurations checked on a motion, rad.
        joint_settings: the joint-space LinearRobot's noise, weights and limits
            (ArmRobotConfig's fields). Without them and check_spacing, the arm is its
            kinematics and geometry only (the fk feature map's), and cannot be rolled out.
    """

    turning_radius = None  # plans in R^J (straight edges in joint space)
    bounds_name = "this arm's joint limits"
    state_words = "one angle per joint"

    def __init__(
        self,
        urdf_text: str,
        end_link: str | None = None,
        check_spacing: float | None = None,
        **joint_settings: float,
    ) -> None:
        import pytorch_kinematics as pk

        # lxml refuses a str that declares its encoding (`<?xml ... encoding="utf-8"?>`, the
        # first line of most vendor URDFs); the text is already decoded, so drop the line.
        urdf_text = XML_DECLARATION.sub("", urdf_text, count=1)
        self.urdf_text = urdf_text
        self.end_link = end_link or _leaf_link(urdf_text)
        try:
            chain = pk.build_serial_chain_from_urdf(urdf_text, self.end_link)
        except Exception as exc:  # pk raises bare KeyError/ValueError for a bad URDF or link
            raise ConfigError(
                f"field 'robot.urdf': no serial chain to link {self.end_link!r}: {exc!r}"
            ) from None
        self.chain = chain.to(dtype=torch.float64)
        self.state_dim = len(self.chain.get_joint_parameter_names())
        self.check_spacing = check_spacing
        self.joint_settings = joint_settings
        self.joints = (
            LinearRobot(state_dim=self.state_dim, **joint_settings) if joint_settings else None
        )
        self.shapes = collision_shapes(urdf_text, self.chain.get_link_names())
        self.shape_radii = np.array([_bounding_radius(s) for _, s, _ in self.shapes])

    @classmethod
    def from_config(cls, config: ArmRobotConfig) -> ArmRobot:
        settings = config.model_dump(exclude={"kind", "urdf", "end_link", "check_spacing"})
        return cls(read_urdf(config.urdf), config.end_link, config.check_spacing, **settings)

    def __reduce__(self):  # pickled as its arguments (pytorch_kinematics chains and fcl do not)
        args = (self.urdf_text, self.end_link, self.check_spacing)
        return _rebuild, (args, self.joint_settings)

    def __repr__(self) -> str:
        return f"ArmRobot({self.end_link!r}, {self.state_dim} joints)"

    # ------------------------------------------------------------------ kinematics
    @property
    def kinematics(self) -> dict[str, str]:
        """The URDF and end link, recorded in datasets so that the fk kernel can rebuild them."""
        return {"urdf": self.urdf_text, "end_link": self.end_link}

    def frames(self, q: torch.Tensor) -> dict[str, torch.Tensor]:
        """(N, J) -> link name -> (N, 4, 4) world transforms (float64)."""
        fk = self.chain.forward_kinematics(q.to(torch.float64), end_only=False)
        return {name: t.get_matrix() for name, t in fk.items()}

    def joint_positions(self, states: np.ndarray) -> np.ndarray:
        """(..., J) -> (..., F, 3) every link frame's origin (base to tip), for pictures."""
        states = np.asarray(states, dtype=np.float64)
        q = torch.as_tensor(states.reshape(-1, self.state_dim))
        origins = [m[:, :3, 3] for m in self.frames(q).values()]
        return torch.stack(origins, 1).numpy().reshape(*states.shape[:-1], -1, 3)

    def chain_reach(self) -> tuple[list[str], np.ndarray, list[int]]:
        """The chain's lengths, which no configuration changes: (frame names base to tip,
        summed link offsets from the base to each frame's origin, the frame index each
        revolute joint turns). The distance from joint j's origin to frame f's is at most
        along[f] - along[moved[j]] (triangle inequality along the chain)."""
        q = torch.zeros(1, self.state_dim, dtype=torch.float64)
        frames = self.frames(q)  # base to tip
        types = [self.chain.find_frame(name).joint.joint_type for name in frames]
        if any(t not in ("fixed", "revolute") for t in types):
            raise ConfigError("field 'robot.urdf': Lipschitz bounds cover revolute joints only")
        origins = torch.stack([m[0, :3, 3] for m in frames.values()]).numpy()
        offsets = np.linalg.norm(np.diff(origins, axis=0), axis=1)  # fixed link offsets
        along = np.concatenate([[0.0], np.cumsum(offsets)])
        moved = [i for i, t in enumerate(types) if t == "revolute"]
        return list(frames), along, moved

    @cached_property
    def geometry_reach(self) -> np.ndarray:
        """(J,) R_j: no point of the collision geometry moved by joint j is farther than R_j
        from its axis (the chain's summed offsets to the shape's link, plus the shape's offset
        in its link and its bounding radius)."""
        names, along, moved = self.chain_reach()
        reach = np.zeros(self.state_dim)
        for (link, _, local), radius in zip(self.shapes, self.shape_radii, strict=True):
            f = names.index(link)
            own = float(np.linalg.norm(local[:3, 3])) + radius
            for j, m in enumerate(moved):
                if f >= m:
                    reach[j] = max(reach[j], along[f] - along[m] + own)
        return reach

    # ------------------------------------------------------------------ the robot protocol
    def state_bounds(self, world: Scene) -> np.ndarray:
        """(J, 2) the joint limits."""
        low, high = self.chain.get_joint_limits()
        return np.column_stack([low, high]).astype(np.float64)

    def clearance(self, world: Scene, states: torch.Tensor) -> torch.Tensor:
        """(..., J) configurations -> (...) signed distance between the arm's collision geometry
        and the nearest obstacle (python-fcl; +inf in an empty scene).

        Pairs are visited in order of a lower bound (Scene.lower_bounds of each primitive's
        bounding ball) and skipped once the bound exceeds the best distance found: the result
        is the minimum over all pairs, exactly.
        """
        shape = states.shape[:-1]
        q = states.reshape(-1, self.state_dim)
        out = np.full(len(q), np.inf)
        if world.num_obstacles == 0 or not self.shapes or len(q) == 0:
            return torch.as_tensor(out).reshape(shape)
        frames = self.frames(q)
        poses = np.stack(
            [frames[link].numpy() @ local for link, _, local in self.shapes], 1
        )  # (N, S, 4, 4)
        bound = world.lower_bounds(poses[..., :3, 3], self.shape_radii)  # (N, S, O)
        obstacles = world.collision_objects()
        links = [fcl.CollisionObject(s) for _, s, _ in self.shapes]
        request = distance_request()
        flat = bound.reshape(len(q), -1)
        order = np.argsort(flat, axis=1)
        num_obstacles = len(obstacles)
        # Sphere against sphere the bound is the signed distance itself, exactly, and is used
        # as is: python-fcl's GJK answer is off by ~1e-6 and varies between identical calls.
        spheres = np.array([isinstance(shape, fcl.Sphere) for _, shape, _ in self.shapes])
        exact = (spheres[:, None] & world.sphere_mask()[None, :]).reshape(-1)
        for n in range(len(q)):
            best = np.inf
            for pair in order[n]:
                if flat[n, pair] >= best:
                    break
                if exact[pair]:
                    best = flat[n, pair]
                    continue
                s, o = divmod(int(pair), num_obstacles)
                pose = poses[n, s]
                links[s].setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
                best = min(
                    best, fcl.distance(links[s], obstacles[o], request, fcl.DistanceResult())
                )
            out[n] = best
        return torch.as_tensor(out).reshape(shape)

    def clearance_rate(self, step: np.ndarray) -> np.ndarray:
        """(..., J) joint-space motions -> (...) bound of |clearance(q + t step) -
        clearance(q + t' step)| / |t - t'|: turning joint j at rate w moves no geometry point
        faster than R_j |w| (geometry_reach), and a distance changes no faster than the points
        move, so the rate is sum_j R_j |step_j| (for every q)."""
        return np.abs(step) @ self.geometry_reach

    @property
    def clearance_lipschitz(self) -> float:
        """L with |clearance(q) - clearance(q')| <= L ||q - q'|| (Cauchy-Schwarz on the rate)."""
        return float(np.linalg.norm(self.geometry_reach))

    def swept_clearance(self, world: Scene, start: torch.Tensor, end: torch.Tensor):
        """(..., J) twice -> (...) minimum clearance over configurations along each straight
        joint-space motion, at most `check_spacing` apart (sampled: not a proof between them)."""
        step = float((end - start).abs().max()) if start.numel() else 0.0
        count = max(2, int(np.ceil(step / self.check_spacing)) + 1)
        t = torch.linspace(0.0, 1.0, count, dtype=start.dtype)[:, None, None]
        flat_a, flat_b = start.reshape(1, -1, self.state_dim), end.reshape(1, -1, self.state_dim)
        d = self.clearance(world, flat_a + t * (flat_b - flat_a))  # (count, N)
        return d.min(0).values.reshape(start.shape[:-1])

    def reference_path(self, states: np.ndarray, spacing: float) -> np.ndarray:
        """The joint-space polyline through planned waypoints (K, J), densified."""
        return densify(np.asarray(states, dtype=np.float64), spacing)

    def training_paths(
        self, world: Scene, count: int, margin: float, spacing: float, generator: torch.Generator
    ) -> tuple[torch.Tensor, torch.Tensor, int]:
        """Collection paths: random straight joint-space lines within the joint limits
        (`margin` is ignored: a joint cannot pass its limits), a pair every step."""
        return (*random_lines(self.state_bounds(world), count, 0.0, spacing, generator), 1)

    def track(
        self,
        waypoints: torch.Tensor,
        lengths: torch.Tensor,
        generator: torch.Generator,
        max_steps: int | None = None,
    ) -> Rollout:
        """Roll out R noisy arms along joint-space waypoint paths (LinearRobot.track)."""
        return self.joints.track(waypoints, lengths, generator, max_steps)


def _rebuild(args: tuple, joint_settings: dict) -> ArmRobot:
    return ArmRobot(*args, **joint_settings)
