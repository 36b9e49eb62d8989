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

from functools import cached_property
from typing import Any

import fcl
import numpy as np
import torch
from pydantic import BaseModel, ConfigDict

from ccgp_torch.config import ArmRobotConfig
from ccgp_torch.errors import ConfigError
from ccgp_torch.polylines import densify, random_lines
from ccgp_torch.robots.arm_collision import bounding_radius, distance_request, sphere_clearance
from ccgp_torch.robots.fk import CompiledChain
from ccgp_torch.robots.linear import LinearRobot
from ccgp_torch.robots.rollout import Rollout
from ccgp_torch.robots.urdf import (
    adjacent_pairs,
    carried_links,
    collision_shapes,
    cover_cylinders,
    leaf_link,
    parse_urdf,
    quiet_parser,
    read_srdf,
    read_urdf,
    srdf_chain,
    srdf_disabled_pairs,
    strip_declaration,
)
from ccgp_torch.worlds.scene import Scene
from ccgp_torch.worlds.world import World


def scene_of(world: World | Scene) -> Scene:
    """The 3D scene an arm moves in (stages.load_world_for checks it first)."""
    if not isinstance(world, Scene):
        raise TypeError("an arm moves in a 3D Scene, not a 2D World")
    return world


class Kinematics(BaseModel):
    """An arm's geometry as datasets and checkpoints record it (ArmRobot.kinematics): the fk
    feature map and the geometric mean rebuild the arm from it. Only the settings that differ
    from the defaults are set, so an arm without them records what it always did; an older
    file has the URDF text and end link only."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    urdf: str
    end_link: str
    base_link: str | None = None
    held_joints: dict[str, float] | None = None
    self_collision: bool | None = None
    disabled_pairs: list[tuple[str, str]] | None = None


class ArmRobot:
    """The arm's kinematics, collision geometry and joint-space noisy closed loop.

    Args:
        urdf_text: the URDF. end_link, base_link: the planned chain's ends (None: the URDF's
            leaf link, its root). Links off the chain ride on the chain link they are rigid
            with, their joints held at `held_joints` (name -> value; others at 0, within their
            limits): a gripper on a fixed joint, the Panda's fingers.
        check_spacing: largest joint step between the configurations checked on a motion, rad.
        self_collision: the clearance is also the distance between the arm's own links, over
            the link pairs not in `disabled_pairs` (an SRDF's; None: links joined by a
            joint) and not rigid with each other.
        joint_settings: the joint-space LinearRobot's noise, weights and limits
            (ArmRobotConfig's fields). Without them and check_spacing, the arm is its
            kinematics and geometry only (the fk feature map's), and cannot be rolled out.
    """

    turning_radius = None  # plans in R^J (straight edges in joint space)
    bounds_name = "this arm's joint limits"
    state_words = "one angle per joint"
    length_unit = "rad"  # of a path's length (joint space)
    world_type = Scene  # the kind of world it moves in
    world_words = "a 3D scene (`kind: scene`)"

    def __init__(
        self,
        urdf_text: str,
        end_link: str | None = None,
        check_spacing: float | None = None,
        *,
        base_link: str | None = None,
        held_joints: dict[str, float] | None = None,
        self_collision: bool = False,
        disabled_pairs: list[tuple[str, str]] | None = None,
        **joint_settings: Any,  # LinearRobotConfig's fields, validated there
    ) -> None:
        import pytorch_kinematics as pk

        self.urdf_text = urdf_text = strip_declaration(urdf_text)
        robot = parse_urdf(urdf_text)
        self.end_link = end_link or leaf_link(robot)
        self.base_link = base_link
        self.held_joints = dict(held_joints or {})
        self.self_collision = self_collision
        self.disabled_pairs = None if disabled_pairs is None else [tuple(p) for p in disabled_pairs]
        try:
            with quiet_parser():
                chain = pk.build_serial_chain_from_urdf(
                    urdf_text, self.end_link, root_link_name=base_link or ""
                )
        except Exception as exc:  # pk raises bare KeyError/ValueError for a bad URDF or link
            raise ConfigError(
                f"field 'robot.urdf': no serial chain to link {self.end_link!r}"
                + (f" from {base_link!r}" if base_link else "")
                + f": {exc!r}"
            ) from None
        self.chain = chain.to(dtype=torch.float64)
        self.state_dim = len(self.chain.get_joint_parameter_names())
        self.check_spacing = check_spacing
        self.joint_settings = joint_settings
        self.joints = (
            LinearRobot(state_dim=self.state_dim, **joint_settings) if joint_settings else None
        )
        place = carried_links(robot, self.chain.get_link_names(), self.held_joints)
        shapes = collision_shapes(robot, place)
        self.shape_links = [s[0] for s in shapes]  # each primitive's own link, for the SRDF
        self.shapes = [s[1:] for s in shapes]  # (chain link carrying it, fcl geometry, pose)
        self.shape_radii = np.array([bounding_radius(s) for _, s, _ in self.shapes])
        self.self_pairs = self._self_pairs(robot) if self_collision else np.zeros((0, 2), int)

    def _self_pairs(self, robot) -> np.ndarray:
        """(P, 2) indices of the shape pairs the self-collision check measures: on links not
        disabled, and not rigid with each other (their distance never changes)."""
        disabled = set(
            adjacent_pairs(robot) if self.disabled_pairs is None else self.disabled_pairs
        )
        frames = list(self.frames(torch.zeros(1, self.state_dim)))
        body = np.cumsum(
            [self.chain.find_frame(f).joint.joint_type != "fixed" for f in frames]
        )  # rigid body of each chain frame: a new one after each moving joint
        rigid = {f: b for f, b in zip(frames, body, strict=True)}
        pairs = [
            (i, j)
            for i in range(len(self.shapes))
            for j in range(i + 1, len(self.shapes))
            if rigid[self.shapes[i][0]] != rigid[self.shapes[j][0]]
            and tuple(sorted((self.shape_links[i], self.shape_links[j]))) not in disabled
        ]
        return self._drop_fixed_sphere_pairs(np.array(pairs, dtype=int).reshape(-1, 2))

    def _drop_fixed_sphere_pairs(self, pairs: np.ndarray, samples: int = 64) -> np.ndarray:
        """`pairs` less the sphere pairs whose distance is the same at every configuration: two
        spheres on different bodies whose centres lie on the axes of the joints between them
        (the MBM Panda's link 5 and link 7 spheres, 1.5 cm apart whatever the joints). Such a
        pair can never collide (or always does, which an SRDF disables), and kept, it would
        cap the clearance at its distance for every configuration, hiding what the joints and
        the noise change. Found on `samples` configurations uniform in the joint limits
        (fixed seed): distances varying by less than 1e-9 m over all of them."""
        carrier, locals_, sphere = self._shape_layout
        both = sphere[pairs[:, 0]] & sphere[pairs[:, 1]]
        if not both.any():
            return pairs
        low, high = (
            np.clip(np.asarray(v, dtype=np.float64), -np.pi, np.pi)
            for v in self.chain.get_joint_limits()
        )
        q = low + (high - low) * np.random.default_rng(0).random((samples, self.state_dim))
        frames = self.transforms(q)[:, carrier]  # (N, S, 4, 4)
        centres = np.einsum("nsij,sj->nsi", frames[..., :3, :], locals_[:, :, 3])
        apart = np.linalg.norm(centres[:, pairs[:, 0]] - centres[:, pairs[:, 1]], axis=-1)
        fixed = both & (np.ptp(apart, axis=0) < 1e-9)
        return pairs[~fixed]

    @classmethod
    def from_config(cls, config: ArmRobotConfig) -> ArmRobot:
        geometry = {"kind", "urdf", "end_link", "base_link", "check_spacing", "srdf", "group"}
        settings = config.model_dump(exclude=geometry | {"held_joints", "self_collision"})
        base, end, disabled = config.base_link, config.end_link, None
        if config.srdf is not None:
            srdf = read_srdf(config.srdf)
            disabled = srdf_disabled_pairs(srdf)
            if config.group is not None:
                base, end = srdf_chain(srdf, config.group)
        elif config.group is not None:
            raise ConfigError("field 'robot.group': a group needs the SRDF that defines it (srdf)")
        return cls(
            read_urdf(config.urdf),
            end,
            config.check_spacing,
            base_link=base,
            held_joints=config.held_joints,
            self_collision=config.self_collision,
            disabled_pairs=disabled,
            **settings,
        )

    @classmethod
    def from_kinematics(cls, kinematics: Kinematics) -> ArmRobot:
        """The arm's geometry as a dataset or checkpoint records it (`kinematics`)."""
        return cls(
            kinematics.urdf,
            kinematics.end_link,
            base_link=kinematics.base_link,
            held_joints=kinematics.held_joints,
            self_collision=bool(kinematics.self_collision),
            disabled_pairs=kinematics.disabled_pairs,
        )

    def __reduce__(self):  # pickled as its arguments (pytorch_kinematics chains and fcl do not)
        args = (self.urdf_text, self.end_link, self.check_spacing)
        return _rebuild, (args, {**self._geometry(), **self.joint_settings})

    def __repr__(self) -> str:
        return f"ArmRobot({self.end_link!r}, {self.state_dim} joints)"

    # ------------------------------------------------------------------ kinematics
    def _geometry(self) -> dict[str, object]:
        """The geometry's arguments beyond the URDF and end link, where they are not the
        defaults (so an arm without them records what it always did)."""
        extra = {
            "base_link": self.base_link,
            "held_joints": self.held_joints or None,
            "self_collision": self.self_collision or None,
            "disabled_pairs": self.disabled_pairs,
        }
        return {k: v for k, v in extra.items() if v is not None}

    @property
    def kinematics(self) -> Kinematics:
        """The URDF, end link and the rest of the geometry, recorded in datasets so that the
        fk kernel and the geometric mean can rebuild them (ArmRobot.from_kinematics)."""
        return Kinematics(urdf=self.urdf_text, end_link=self.end_link, **self._geometry())

    @cached_property
    def compiled_chain(self) -> CompiledChain:
        """The chain's FK compiled for small CPU batches (robots/fk.py)."""
        return CompiledChain(self.chain)

    def transforms(self, q: np.ndarray) -> np.ndarray:
        """(N, J) -> (N, F, 4, 4) world transforms of the chain's frames (`frames`' order)."""
        return self.compiled_chain(q)

    def frames(self, q: torch.Tensor) -> dict[str, torch.Tensor]:
        """(N, J) -> link name -> (N, 4, 4) world transforms (float64, on the CPU), base to tip."""
        matrices = torch.from_numpy(self.transforms(q.detach().cpu().numpy()))
        return dict(zip(self.compiled_chain.names, matrices.unbind(1), strict=True))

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
    def state_bounds(self, world: World | Scene) -> np.ndarray:
        """(J, 2) the joint limits."""
        low, high = self.chain.get_joint_limits()
        return np.column_stack([low, high]).astype(np.float64)

    def off_map(self, world: World | Scene, states: torch.Tensor, margin: float) -> torch.Tensor:
        """(..., J) -> (...) False: joint-space tracking keeps an arm near its path."""
        return torch.zeros(states.shape[:-1], dtype=torch.bool)

    @cached_property
    def _shape_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For `clearance`: each shape's carrier link as a chain frame index (S,), its (4, 4)
        pose in that link (S, 4, 4) and whether it is a sphere (S,)."""
        names = self.compiled_chain.names
        carrier = np.array([names.index(link) for link, _, _ in self.shapes], dtype=int)
        locals_ = np.array([local for _, _, local in self.shapes]).reshape(-1, 4, 4)
        spheres = np.array([isinstance(shape, fcl.Sphere) for _, shape, _ in self.shapes])
        return carrier, locals_, spheres

    @cached_property
    def _sphere_layout(self) -> tuple[np.ndarray, ...]:
        """For `sphere_clearance`, an arm of spheres grouped by the chain link that carries
        them: each sphere's centre in its link (S, 3) and radius (S,); the sphere indices
        ordered by group (S,), group g's from members[start[g]] to members[start[g + 1]]; each
        group's link (G,), bounding ball centre in that link (G, 3) and radius (G,); the self
        pairs (P, 2) sorted by the group pair they join, with group pair k's (a, b) (K, 2)
        from pair_start[k] to pair_start[k + 1]."""
        carrier, locals_, _ = self._shape_layout
        offsets = np.ascontiguousarray(locals_[:, :3, 3])
        links, group = np.unique(carrier, return_inverse=True)
        members = np.argsort(group, kind="stable")
        start = np.searchsorted(group[members], np.arange(len(links) + 1))
        centres = np.array([offsets[group == g].mean(0) for g in range(len(links))])
        reach = np.linalg.norm(offsets - centres[group], axis=1) + self.shape_radii
        radii = np.array([reach[group == g].max() for g in range(len(links))])
        joined = np.sort(group[self.self_pairs], axis=1)  # (P, 2) group pairs
        key = joined[:, 0] * len(links) + joined[:, 1]
        order = np.argsort(key, kind="stable")
        keys, pair_start = np.unique(key[order], return_index=True)
        group_pairs = np.column_stack(np.divmod(keys, len(links))).reshape(-1, 2)
        return (
            offsets,
            np.ascontiguousarray(self.shape_radii),
            members,
            start,
            links,
            np.ascontiguousarray(centres).reshape(-1, 3),
            radii,
            np.ascontiguousarray(self.self_pairs[order]),
            np.ascontiguousarray(group_pairs.astype(np.int64)),
            np.r_[pair_start, len(order)].astype(np.int64),
        )

    @cached_property
    def sphere_cover(self) -> ArmRobot | None:
        """This arm with every collision cylinder replaced by spheres that contain it
        (urdf.cover_cylinders), the rest the same: itself when made of spheres, None when it
        has boxes. Its clearance is at most this arm's at every configuration, so an execution
        that collides here may not collide there, never the reverse."""
        if self._shape_layout[2].all():
            return self
        text = cover_cylinders(self.urdf_text)
        if text is None:
            return None
        args = (text, self.end_link, self.check_spacing)
        return _rebuild(args, {**self._geometry(), **self.joint_settings})

    def clearance(self, world: World | Scene, states: torch.Tensor) -> torch.Tensor:
        """(..., J) configurations -> (...) signed distance between the arm's collision geometry
        and the nearest obstacle, and (with self_collision) between its own links
        (python-fcl; +inf when there is nothing to be near).

        Pairs are visited in order of a lower bound (the signed distance between their
        bounding balls: Scene.lower_bounds, or centre distance minus radii) and skipped once
        the bound exceeds the best distance found: the result is the minimum over all pairs,
        exactly. A sphere's bound is its signed distance (the obstacles are convex, so a
        sphere's penetration depth is its radius minus its centre's signed distance too) and
        is used as is: python-fcl's GJK answer is off by ~1e-6 and varies between calls. An
        arm made of spheres (the MBM Panda) takes one compiled pass (arm_collision.py).
        """
        world = scene_of(world)
        shape = states.shape[:-1]
        q = states.reshape(-1, self.state_dim)
        if not self.shapes or len(q) == 0 or world.num_obstacles + len(self.self_pairs) == 0:
            return torch.full(shape, torch.inf, dtype=torch.float64)
        carrier, locals_, spheres = self._shape_layout
        transforms = self.transforms(q.numpy())
        if spheres.all():  # every pair's bound is its distance: one compiled pass
            out = sphere_clearance(transforms, *self._sphere_layout, *world.distance_arrays)
            return torch.as_tensor(out).reshape(shape)
        poses = transforms[:, carrier] @ locals_  # (N, S, 4, 4)
        centers = poses[..., :3, 3]
        bound = world.lower_bounds(centers, self.shape_radii)  # (N, S, O)
        a, b = self.self_pairs.T
        apart = np.linalg.norm(centers[:, a] - centers[:, b], axis=-1)
        own = apart - self.shape_radii[a] - self.shape_radii[b]  # (N, P)
        flat = np.concatenate([bound.reshape(len(q), -1), own], 1)
        exact = np.r_[np.repeat(spheres, world.num_obstacles), spheres[a] & spheres[b]]
        out = np.where(exact, flat, np.inf).min(1)  # the exact pairs at once (all: spheres)
        inexact = np.flatnonzero(~exact)
        if not len(inexact):
            return torch.as_tensor(out).reshape(shape)
        obstacles = world.collision_objects()
        links = [fcl.CollisionObject(s) for _, s, _ in self.shapes]
        request = distance_request()
        order = inexact[np.argsort(flat[:, inexact], axis=1)]
        num_pairs = len(self.shapes) * world.num_obstacles
        for n in range(len(q)):
            best = out[n]
            for pair in order[n]:
                if flat[n, pair] >= best:
                    break
                if pair < num_pairs:
                    s, o = divmod(int(pair), world.num_obstacles)
                    first, second = s, obstacles[o]
                else:
                    s, t = self.self_pairs[pair - num_pairs]
                    first, second = s, links[t]
                    links[t].setTransform(fcl.Transform(poses[n, t, :3, :3], poses[n, t, :3, 3]))
                links[first].setTransform(
                    fcl.Transform(poses[n, first, :3, :3], poses[n, first, :3, 3])
                )
                distance = fcl.distance(links[first], second, request, fcl.DistanceResult())
                best = min(best, distance)
            out[n] = best
        return torch.as_tensor(out).reshape(shape)

    def clearance_rate(self, step: np.ndarray) -> np.ndarray:
        """(..., J) joint-space motions -> (...) bound of |clearance(q + t step) -
        clearance(q + t' step)| / |t - t'|: turning joint j at rate w moves no geometry point
        faster than R_j |w| (geometry_reach), and a distance changes no faster than the points
        move, so the rate is sum_j R_j |step_j| (for every q). The same holds between two
        links: joints before both move them rigidly together, and each later joint moves the
        farther link's points relative to the nearer link's frame at most at R_j |w|. A
        minimum of functions with this rate has it too."""
        return np.abs(step) @ self.geometry_reach

    @property
    def clearance_lipschitz(self) -> float:
        """L with |clearance(q) - clearance(q')| <= L ||q - q'|| (Cauchy-Schwarz on the rate)."""
        return float(np.linalg.norm(self.geometry_reach))

    def swept_clearance(self, world: World | Scene, start: torch.Tensor, end: torch.Tensor):
        """(..., J) twice -> (...) minimum clearance over configurations along each straight
        joint-space motion, at most `check_spacing` apart (sampled: not a proof between them)."""
        if self.check_spacing is None:
            raise TypeError("this arm has kinematics and geometry only; it checks no motions")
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
        self,
        world: World | Scene,
        count: int,
        margin: float,
        spacing: float,
        generator: torch.Generator,
        focus: torch.Tensor | None = None,
        focus_fraction: float = 0.0,
    ) -> tuple[torch.Tensor, torch.Tensor, int]:
        """Collection paths: random straight joint-space lines within the joint limits
        (`margin` is ignored: a joint cannot pass its limits; a share anchored at `focus`
        states: polylines.anchor_ends), a pair every step."""
        bounds = self.state_bounds(world)
        lines = random_lines(bounds, count, 0.0, spacing, generator, focus, focus_fraction)
        return (*lines, 1)

    def track(
        self,
        waypoints: torch.Tensor,
        lengths: torch.Tensor,
        generator: torch.Generator,
        max_steps: int | None = None,
    ) -> Rollout:
        """Roll out R noisy arms along joint-space waypoint paths (LinearRobot.track)."""
        if self.joints is None:
            raise TypeError("this arm has kinematics and geometry only; it cannot be rolled out")
        return self.joints.track(waypoints, lengths, generator, max_steps)


def _rebuild(args: tuple, settings: dict) -> ArmRobot:
    return ArmRobot(*args, **settings)
