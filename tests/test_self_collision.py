"""Vendor URDFs and self-collision: the MotionBenchMaker Panda loads unchanged (shipped in
ccgp_torch/robots/urdf/panda),
links off the chain ride along, and the arm's own link distances match fcl and closed forms."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
import pytorch_kinematics as pk
import torch

from ccgp_torch.config import ArmRobotConfig, SceneConfig, validate_config
from ccgp_torch.errors import ConfigError
from ccgp_torch.robots import make_robot
from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.robots.arm_collision import distance_request
from ccgp_torch.robots.urdf import parse_urdf, read_srdf, read_urdf, srdf_disabled_pairs
from ccgp_torch.worlds.scene import Scene
from tests.helpers import REPO

PANDA = REPO / "ccgp_torch" / "robots" / "urdf" / "panda"
EMPTY = Scene(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))


def panda(**settings) -> ArmRobot:
    files = {"urdf": "panda/panda_spherized.urdf", "srdf": "panda/panda.srdf"}  # shipped
    defaults = {"group": "panda_arm", "self_collision": True}
    return make_robot(ArmRobotConfig(**files, **{**defaults, **settings}))


def test_the_panda_loads_unchanged_and_quietly(capfd):
    arm = panda()
    assert capfd.readouterr().err == ""  # no "Unknown tag contact" flood
    assert arm.state_dim == 7 and arm.base_link == "panda_link0" and arm.end_link == "panda_link8"
    # the hand and the fingers (fixed joints off the chain) ride on panda_link8
    carried = {link for link, (anchor, _, _) in zip(arm.shape_links, arm.shapes, strict=True)
               if anchor == "panda_link8"}  # fmt: skip
    assert {"panda_hand", "panda_leftfinger", "panda_rightfinger"} <= carried
    text = (PANDA / "panda_spherized.urdf").read_text()
    assert text.startswith('<?xml version="1.0" encoding="utf-8"?>')
    assert len(arm.shapes) == text.count("<sphere")


def test_carried_links_match_the_full_trees_kinematics():
    """Every collision sphere's world position from our chain + carried poses equals
    pytorch_kinematics' FK of the whole URDF tree."""
    arm = panda()
    tree = pk.build_chain_from_urdf(read_urdf(PANDA / "panda_spherized.urdf")).to(
        dtype=torch.float64
    )
    q = torch.as_tensor(np.random.default_rng(0).uniform(-1.5, 1.5, (5, 7)))
    ours, theirs = arm.frames(q), tree.forward_kinematics(q)
    robot = parse_urdf(arm.urdf_text)
    locals_ = {link.name: [c.origin.xyz for c in link.collisions] for link in robot.links}
    for k, (link, (anchor, _, pose)) in enumerate(zip(arm.shape_links, arm.shapes, strict=True)):
        index = sum(1 for earlier in arm.shape_links[:k] if earlier == link)
        local = np.r_[locals_[link][index], 1.0]
        expected = theirs[link].get_matrix().numpy() @ local
        np.testing.assert_allclose(ours[anchor].numpy() @ pose @ [0, 0, 0, 1], expected, atol=1e-12)


def test_a_prismatic_finger_is_held_at_its_value(tmp_path):
    """The fingers made prismatic (as in the Panda's mesh URDF): a held value slides the
    finger's spheres along the joint axis by it; unlisted, the finger sits at 0."""
    text = (PANDA / "panda_spherized.urdf").read_text()
    joint = '<joint name="panda_finger_joint1" type="fixed">'
    limit = '<limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>'
    moving = text.replace(joint, joint.replace("fixed", "prismatic") + limit)
    path = tmp_path / "panda_prismatic.urdf"
    path.write_text(moving)
    config = {"urdf": str(path), "srdf": str(PANDA / "panda.srdf"), "group": "panda_arm"}
    rest, open_ = (
        make_robot(ArmRobotConfig(**config, held_joints=h))
        for h in ({}, {"panda_finger_joint1": 0.03})
    )
    fingers = [k for k, link in enumerate(rest.shape_links) if link == "panda_leftfinger"]
    others = [k for k, link in enumerate(rest.shape_links) if link != "panda_leftfinger"]
    for k in fingers:  # the hand's y axis is the joint's; the hand is rigid with panda_link8
        shift = open_.shapes[k][2][:3, 3] - rest.shapes[k][2][:3, 3]
        np.testing.assert_allclose(np.linalg.norm(shift), 0.03, atol=1e-12)
    for k in others:
        np.testing.assert_array_equal(open_.shapes[k][2], rest.shapes[k][2])
    fixed = panda()
    for k in range(len(fixed.shapes)):
        np.testing.assert_allclose(rest.shapes[k][2], fixed.shapes[k][2], atol=1e-12)
    clipped = make_robot(ArmRobotConfig(**config, held_joints={"panda_finger_joint1": 0.5}))
    shift = clipped.shapes[fingers[0]][2][:3, 3] - rest.shapes[fingers[0]][2][:3, 3]
    assert np.linalg.norm(shift) == pytest.approx(0.04)  # within its limits


def brute_self_distance(arm: ArmRobot, q: torch.Tensor, disabled: set) -> np.ndarray:
    """min over shape pairs of fcl distances; pairs on disabled links, or whose distance
    never changes (the same relative pose at two random configurations, or the same fcl
    distance: spheres on the axes of the joints between them), are skipped."""
    lo, hi = arm.state_bounds(EMPTY).T
    probe = torch.as_tensor(np.random.default_rng(9).uniform(lo, hi, (2, arm.state_dim)))
    frames, probes = arm.frames(q), arm.frames(probe)
    objects = [fcl.CollisionObject(shape) for _, shape, _ in arm.shapes]
    out = np.full(len(q), np.inf)
    for i in range(len(arm.shapes)):
        for j in range(i + 1, len(arm.shapes)):
            if tuple(sorted((arm.shape_links[i], arm.shape_links[j]))) in disabled:
                continue
            (a, _, pa), (b, _, pb) = arm.shapes[i], arm.shapes[j]

            def distance(fa, fb, n, i=i, j=j, pa=pa, pb=pb) -> float:
                for obj, frame, pose in ((objects[i], fa, pa), (objects[j], fb, pb)):
                    world = frame[n].numpy() @ pose
                    obj.setTransform(fcl.Transform(world[:3, :3], world[:3, 3]))
                return fcl.distance(
                    objects[i], objects[j], distance_request(), fcl.DistanceResult()
                )

            rel = [
                np.linalg.inv(probes[a][n].numpy() @ pa) @ probes[b][n].numpy() @ pb for n in (0, 1)
            ]
            if np.allclose(rel[0], rel[1]):
                continue
            # fcl's GJK distances vary by up to ~1e-6 between calls
            if abs(distance(probes[a], probes[b], 0) - distance(probes[a], probes[b], 1)) < 1e-5:
                continue
            for n in range(len(q)):
                out[n] = min(out[n], distance(frames[a], frames[b], n))
    return out


def test_the_pandas_self_distance_is_fcls_over_the_srdf_pairs():
    arm = panda()
    lo, hi = arm.state_bounds(EMPTY).T
    q = torch.as_tensor(np.random.default_rng(1).uniform(lo, hi, (12, 7)))
    disabled = set(srdf_disabled_pairs(read_srdf(PANDA / "panda.srdf")))
    got = arm.clearance(EMPTY, q).numpy()
    np.testing.assert_allclose(got, brute_self_distance(arm, q, disabled), atol=1e-5)
    assert (got < 0).any() and (got > 0).any()  # some configurations fold into themselves


def test_the_pandas_pruned_clearance_is_the_least_of_all_its_terms():
    """With obstacles of each kind and self pairs together, the pruned compiled pass returns
    exactly the least sphere term (every sphere against every obstacle, every self pair),
    brute force."""
    arm = panda()
    rng = np.random.default_rng(3)
    turns = rng.normal(size=(3, 4))
    boxes = [
        {"type": "box", "center": c.tolist(), "size": [0.3, 0.2, 0.4], "orientation": r.tolist()}
        for c, r in zip(
            rng.uniform([0.45, -0.6, 0.3], [0.8, 0.6, 0.9], (3, 3)),
            turns / np.linalg.norm(turns, axis=1)[:, None],
            strict=True,
        )
    ]
    spheres = [{"type": "sphere", "center": [0.5, 0.0, 0.4], "radius": 0.1}]
    post = {"type": "cylinder", "center": [0.3, 0.4, 0.5], "radius": 0.08, "length": 0.8}
    post["orientation"] = (turns[0] / np.linalg.norm(turns[0])).tolist()
    config = validate_config(
        SceneConfig, {"kind": "scene", "obstacles": boxes + spheres + [post]}, "t", None
    )
    world = Scene.from_config(config)
    lo, hi = arm.state_bounds(world).T
    q = torch.as_tensor(rng.uniform(lo, hi, (200, 7)))
    frames = arm.frames(q)
    centres = np.stack(
        [(frames[link].numpy() @ local)[:, :3, 3] for link, _, local in arm.shapes], 1
    )
    terms = world.signed_distance(centres) - arm.shape_radii[:, None]  # (N, S, O)
    a, b = arm.self_pairs.T
    own = (
        np.linalg.norm(centres[:, a] - centres[:, b], axis=-1)
        - arm.shape_radii[a]
        - arm.shape_radii[b]
    )
    want = np.minimum(terms.min((1, 2)), own.min(1))
    got = arm.clearance(world, q).numpy()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert (want < 0).any() and (want > 0).any()


def test_self_collision_on_hand_built_poses_of_the_planar_arm():
    """Links of 1.0, 0.8, 0.6 m along x (radii 0.05, 0.05, 0.04; a sphere at each link's end):
    straight, link 3 starts 0.75 m past link 1's end sphere; folded back (q2 = pi), link 3 lies
    along link 1, and two coaxial cylinders separate by their radii, 0.09 m."""
    arm = ArmRobot(read_urdf("planar_arm_3.urdf"), self_collision=True)
    q = torch.tensor([[0.0, 0.0, 0.0], [0.3, np.pi, 0.0]], dtype=torch.float64)
    np.testing.assert_allclose(arm.clearance(EMPTY, q).numpy(), [0.75, -0.09], atol=1e-4)
    np.testing.assert_allclose(
        arm.clearance(EMPTY, q).numpy(), brute_self_distance(arm, q, set(arm_adjacent())), atol=1e-6
    )
    # an SRDF's list replaces the adjacency rule: it names the adjacent pairs itself, and here
    # the only other pair as well, so nothing is left to check
    srdf = [*arm_adjacent(), ("link1", "link3")]
    ignored = ArmRobot(read_urdf("planar_arm_3.urdf"), self_collision=True, disabled_pairs=srdf)
    assert torch.isinf(ignored.clearance(EMPTY, q)).all()
    joined = ArmRobot(read_urdf("planar_arm_3.urdf"), self_collision=True, disabled_pairs=[])
    assert (joined.clearance(EMPTY, q) < 0).all()  # links overlap at their joints
    # with obstacles, the clearance is the smaller of both distances
    ball = Scene(np.zeros((0, 3)), np.zeros((0, 3)), np.array([[0.0, 2.0, 0.0]]), np.array([0.1]))
    both = arm.clearance(ball, q).numpy()
    alone = ArmRobot(read_urdf("planar_arm_3.urdf")).clearance(ball, q).numpy()
    np.testing.assert_allclose(both, np.minimum(alone, [0.75, -0.09]), atol=1e-4)


def arm_adjacent() -> list[tuple[str, str]]:
    return [("base", "link1"), ("link1", "link2"), ("link2", "link3"), ("link3", "tip")]


def test_self_collision_rate_bounds_the_change_along_motions():
    """The certified validator's Lipschitz rate covers the self distance (clearance_rate)."""
    arm = panda()
    rng = np.random.default_rng(3)
    lo, hi = arm.state_bounds(EMPTY).T
    a = rng.uniform(lo, hi, (20, 7))
    step = rng.normal(0, 0.3, (20, 7))
    t = np.linspace(0, 1, 41)
    q = torch.as_tensor(a[:, None] + t[None, :, None] * step[:, None])
    d = arm.clearance(EMPTY, q).numpy()
    slope = np.abs(np.diff(d, axis=1)).max(1) / (t[1] - t[0])
    assert np.all(slope <= arm.clearance_rate(step) + 1e-9)


def test_bad_robot_geometry_settings_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="robot.group"):  # a group without its SRDF
        make_robot(ArmRobotConfig(urdf=str(PANDA / "panda_spherized.urdf"), group="panda_arm"))
    with pytest.raises(ConfigError, match="no chain group 'arm'"):
        panda(group="arm")
    with pytest.raises(ConfigError, match="robot.held_joints"):
        panda(held_joints={"panda_finger_joint1": 0.04})  # fixed in the spherized Panda
    bad = tmp_path / "bad.srdf"
    bad.write_text("<robot><group")
    with pytest.raises(ConfigError, match="robot.srdf"):
        make_robot(ArmRobotConfig(urdf=str(PANDA / "panda_spherized.urdf"), srdf=str(bad)))


def test_the_pandas_sphere_pairs_at_a_fixed_distance_are_not_measured(monkeypatch):
    """Every measured self pair's distance changes with the joints and every dropped one's
    does not, over 200 configurations through pytorch_kinematics' FK (an independent FK)."""
    arm = panda()
    monkeypatch.setattr(ArmRobot, "_drop_fixed_sphere_pairs", lambda self, pairs: pairs)
    candidates = panda().self_pairs
    kept = {tuple(p) for p in arm.self_pairs.tolist()}
    dropped = np.array([p for p in candidates.tolist() if tuple(p) not in kept])
    assert len(dropped) == 2 and len(kept) == len(candidates) - 2  # links 5 and 7
    lo, hi = arm.state_bounds(EMPTY).T
    q = torch.as_tensor(np.random.default_rng(4).uniform(lo, hi, (200, 7)))
    frames = arm.chain.forward_kinematics(q, end_only=False)
    centres = np.stack(
        [(frames[link].get_matrix().numpy() @ pose)[:, :3, 3] for link, _, pose in arm.shapes], 1
    )

    def spread(pairs: np.ndarray) -> np.ndarray:
        gaps = np.linalg.norm(centres[:, pairs[:, 0]] - centres[:, pairs[:, 1]], axis=-1)
        return np.ptp(gaps, axis=0)

    assert spread(dropped).max() < 1e-9 and spread(arm.self_pairs).min() > 1e-6
