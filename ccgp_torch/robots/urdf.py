"""Reading vendor URDFs and SRDFs: the text, the collision primitives of every link that moves
with the planned chain, and the link pairs a self-collision check skips.

Parsing is pytorch_kinematics' (its urdf_parser_py); what it does not do is here: links off
the planned chain (a gripper on a fixed joint, fingers held at a value) carried by the chain
link they are rigid with, and MoveIt's SRDF (`disable_collisions`, a group's chain).
"""

from __future__ import annotations

import logging
import math
import re
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import fcl
import numpy as np
from scipy.spatial.transform import Rotation

from ccgp_torch.errors import ConfigError

log = logging.getLogger(__name__)
URDF_DIR = Path(__file__).parent / "urdf"  # the shipped URDFs and meshes (package data)
XML_DECLARATION = re.compile(r"^\s*<\?xml[^>]*\?>")


def _robot_file(name: str | Path, field: str, suffix: str) -> str:
    """The text of a robot file: a path, or the name of one shipped in ccgp_torch/robots/urdf."""
    path, shipped = Path(name), URDF_DIR / str(name)
    if path.is_file():
        return path.read_text()
    if shipped.is_file():
        return shipped.read_text()
    names = sorted(str(p.relative_to(URDF_DIR)) for p in URDF_DIR.rglob(f"*{suffix}"))
    raise ConfigError(
        f"field '{field}': {str(name)!r} is neither a file nor a shipped one ({', '.join(names)})"
    )


def strip_declaration(text: str) -> str:
    """A URDF text without its XML declaration: lxml refuses a str that declares its encoding
    (`<?xml ... encoding="utf-8"?>`, the first line of most vendor URDFs)."""
    return XML_DECLARATION.sub("", text, count=1)


def read_urdf(urdf: str | Path) -> str:
    """The text of a URDF (a path or a shipped name), without its XML declaration.

    Raises:
        ConfigError: naming the file, when it is not XML or not a URDF.
    """
    text = strip_declaration(_robot_file(urdf, "robot.urdf", ".urdf"))
    try:
        parse_urdf(text)
    except Exception as exc:  # lxml's syntax errors, urdf_parser_py's for XML that is no URDF
        reason = " ".join(str(exc).split())  # one line
        raise ConfigError(f"field 'robot.urdf': {urdf}: not a URDF ({reason})") from None
    return text


@contextmanager
def quiet_parser() -> Iterator[list[str]]:
    """urdf_parser_py writes a line to stderr per unknown tag or attribute, on every parse
    (vendor URDFs carry many: gazebo, contact, xacro paths); collect them instead."""
    from pytorch_kinematics.urdf_parser_py.xml_reflection import core

    messages: list[str] = []
    previous, core.on_error = core.on_error, messages.append
    try:
        yield messages
    finally:
        core.on_error = previous


def parse_urdf(text: str):
    """The urdf_parser_py robot of a URDF text; what the parser skipped goes to the debug log."""
    from pytorch_kinematics.urdf_parser_py.urdf import URDF

    with quiet_parser() as skipped:
        robot = URDF.from_xml_string(strip_declaration(text))
    if skipped:
        log.debug("the URDF parser skipped %d tags and attributes: %s", len(skipped), skipped)
    return robot


def leaf_link(robot) -> str:
    """The URDF's last link: the one no joint has as its parent (the first, if several)."""
    parents = {j.parent for j in robot.joints}
    return next(link.name for link in robot.links if link.name not in parents)


def origin_matrix(origin) -> np.ndarray:
    """4 x 4 transform of a URDF origin (roll-pitch-yaw about fixed axes: Rz Ry Rx)."""
    out = np.eye(4)
    if origin is not None:
        out[:3, :3] = Rotation.from_euler("xyz", origin.rpy or (0, 0, 0)).as_matrix()
        out[:3, 3] = origin.xyz or (0, 0, 0)
    return out


def joint_matrix(joint, value: float) -> np.ndarray:
    """Parent link -> child link transform of a joint held at `value` (rad or m)."""
    motion = np.eye(4)
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    if joint.type in ("revolute", "continuous"):
        motion[:3, :3] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * value).as_matrix()
    elif joint.type == "prismatic":
        motion[:3, 3] = axis / np.linalg.norm(axis) * value
    elif joint.type != "fixed":
        raise ConfigError(f"field 'robot.urdf': joint {joint.name!r} is {joint.type}")
    return origin_matrix(joint.origin) @ motion


def held_value(joint, held: dict[str, float]) -> float:
    """A joint off the planned chain: its value in `held`, else 0, within its limits."""
    value = float(held.get(joint.name, 0.0))
    limit = joint.limit
    if limit is not None and joint.type != "continuous":
        low = limit.lower if limit.lower is not None else -np.inf
        high = limit.upper if limit.upper is not None else np.inf
        value = float(np.clip(value, low, high))
    return value


def carried_links(robot, chain_links: list[str], held: dict[str, float]) -> dict[str, tuple]:
    """Every link rigid with a chain link once the joints off the chain are held: link ->
    (the chain link that carries it, its 4 x 4 pose in that link's frame). Chain links carry
    themselves; a link reached through no joint (a disconnected URDF) is left out.

    Raises:
        ConfigError: `held` names a joint that is not off the chain.
    """
    place = {name: (name, np.eye(4)) for name in chain_links}
    off_chain = [j for j in robot.joints if not (j.parent in place and j.child in place)]
    unknown = set(held) - {j.name for j in off_chain if j.type != "fixed"}
    if unknown:
        raise ConfigError(
            f"field 'robot.held_joints': {sorted(unknown)} are not movable joints off the "
            "planned chain"
        )
    grown = True
    while grown:  # a tree: each joint joins a placed link to a new one at most once
        grown = False
        for joint in off_chain:
            transform = joint_matrix(joint, held_value(joint, held))
            if joint.parent in place and joint.child not in place:
                anchor, pose = place[joint.parent]
                place[joint.child] = (anchor, pose @ transform)
                grown = True
            elif joint.child in place and joint.parent not in place:
                anchor, pose = place[joint.child]
                place[joint.parent] = (anchor, pose @ np.linalg.inv(transform))
                grown = True
    return place


def collision_shapes(robot, place: dict[str, tuple]) -> list[tuple[str, str, object, np.ndarray]]:
    """(link, carrying chain link, fcl geometry, 4 x 4 pose in the carrying link's frame) of
    every collision primitive of the placed links. Meshes beside primitives on a link are
    ignored (noted in the log): a spherized URDF keeps its meshes for pictures.

    Raises:
        ConfigError: a link whose collision geometry is meshes only.
    """
    from pytorch_kinematics.urdf_parser_py.urdf import Box, Cylinder, Sphere

    shapes, ignored = [], []
    for link in robot.links:
        if link.name not in place:
            continue
        anchor, pose = place[link.name]
        primitives = 0
        for collision in link.collisions:
            geometry = collision.geometry
            if isinstance(geometry, Box):
                shape = fcl.Box(*geometry.size)
            elif isinstance(geometry, Cylinder):
                shape = fcl.Cylinder(geometry.radius, geometry.length)
            elif isinstance(geometry, Sphere):
                shape = fcl.Sphere(geometry.radius)
            else:
                ignored.append(link.name)
                continue
            primitives += 1
            shapes.append((link.name, anchor, shape, pose @ origin_matrix(collision.origin)))
        if link.name in ignored and not primitives:
            raise ConfigError(
                f"field 'robot.urdf': link {link.name!r} has only mesh collision geometry; "
                "collision is checked on box, cylinder and sphere primitives (use a "
                "spherized URDF, e.g. the MotionBenchMaker panda_spherized.urdf)"
            )
    if ignored:
        log.info("mesh collision geometry ignored beside primitives on %s", sorted(set(ignored)))
    return shapes


def cover_cylinders(text: str, radius_share: float = 0.5) -> str | None:
    """The URDF `text` with every collision cylinder replaced by spheres that contain it: for
    a cylinder of radius r and length L, n = ceil(L / (radius_share r)) spheres on its axis, s
    = L / n apart, each of radius sqrt(r^2 + (s/2)^2) (the sphere at the centre of a slab of
    height s contains that slab's disc: its rim is sqrt(r^2 + (s/2)^2) away). The union
    contains the cylinder, bulges past its side by r (sqrt(1 + (s/2r)^2) - 1) (3 % of r at the
    default share) and past each flat end only within the ball of radius r around the end's
    centre (a capsule's end sphere, as the shipped arms have). Spheres and meshes are kept;
    None when a link has a box. Hand-written: no URDF tool spherizes primitives, and the
    compiled executions of an arm need spheres (planning.monte_carlo)."""
    root = ElementTree.fromstring(strip_declaration(text))
    if root.find("link/collision/geometry/box") is not None:
        return None
    for link in root.iter("link"):
        for collision in list(link.findall("collision")):
            cylinder = collision.find("geometry/cylinder")
            if cylinder is None:
                continue
            r, length = float(cylinder.get("radius", 0)), float(cylinder.get("length", 0))
            pose = origin_matrix(_xml_origin(collision.find("origin")))
            count = max(1, math.ceil(length / (radius_share * r)))
            step = length / count
            radius = math.sqrt(r**2 + (step / 2) ** 2)
            index = list(link).index(collision)
            link.remove(collision)
            for k in range(count):
                centre = pose[:3, :3] @ [0.0, 0.0, -length / 2 + step * (k + 0.5)] + pose[:3, 3]
                sphere = ElementTree.Element("collision")
                ElementTree.SubElement(sphere, "origin", xyz=" ".join(f"{v:.17g}" for v in centre))
                shape = ElementTree.SubElement(sphere, "geometry")
                ElementTree.SubElement(shape, "sphere", radius=f"{radius:.17g}")
                link.insert(index + k, sphere)
    return ElementTree.tostring(root, encoding="unicode")


def _xml_origin(element: ElementTree.Element | None) -> SimpleNamespace | None:
    """A URDF <origin> element as the parser's origin (xyz, rpy), for origin_matrix."""
    if element is None:
        return None
    read = {key: [float(v) for v in element.get(key, "0 0 0").split()] for key in ("xyz", "rpy")}
    return SimpleNamespace(**read)


def read_srdf(srdf: str | Path) -> ElementTree.Element:
    """An SRDF's XML (a path or a shipped name)."""
    text = _robot_file(srdf, "robot.srdf", ".srdf")
    try:
        return ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise ConfigError(f"field 'robot.srdf': {srdf}: {exc}") from None


def _attribute(element: ElementTree.Element, name: str) -> str:
    value = element.get(name)
    if value is None:
        raise ConfigError(f"field 'robot.srdf': a <{element.tag}> element without '{name}'")
    return value


def srdf_disabled_pairs(srdf: ElementTree.Element) -> list[tuple[str, str]]:
    """The link pairs an SRDF's `disable_collisions` lists (sorted within each pair)."""
    pairs: set[tuple[str, str]] = set()
    for e in srdf.iter("disable_collisions"):
        a, b = sorted((_attribute(e, "link1"), _attribute(e, "link2")))
        pairs.add((a, b))
    return sorted(pairs)


def srdf_chain(srdf: ElementTree.Element, group: str) -> tuple[str, str]:
    """(base_link, tip_link) of an SRDF group defined by a chain."""
    for element in srdf.iter("group"):
        chain = element.find("chain")
        if element.get("name") == group and chain is not None:
            return _attribute(chain, "base_link"), _attribute(chain, "tip_link")
    groups = sorted(
        _attribute(e, "name") for e in srdf.iter("group") if e.find("chain") is not None
    )
    raise ConfigError(f"field 'robot.group': no chain group {group!r} in the SRDF ({groups})")


def adjacent_pairs(robot) -> list[tuple[str, str]]:
    """Link pairs joined by a joint: what a self-collision check skips without an SRDF."""
    return sorted({tuple(sorted((j.parent, j.child))) for j in robot.joints})
