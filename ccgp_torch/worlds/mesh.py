"""Mesh obstacles (a floor plan, a scan): read with trimesh, cut at the robot's height.

The planar robot sees a mesh through its horizontal cross-section at `height`: closed rings of
the region each of its bodies occupies there (walls, furniture), kept as polygon edges with one
group per body (worlds/polygons).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ccgp_torch.errors import ConfigError


def cross_section(path: Path, height: float) -> list[list[np.ndarray]]:
    """Per connected body of the mesh at `path`, the closed rings (n_i, 2) where the plane
    z = height cuts it (bodies that the plane misses are left out).

    Bodies are cut one at a time: a cut through touching bodies at once would merge their
    outlines into rings that the even-odd rule misreads.
    """
    import trimesh

    if not path.is_file():
        raise ConfigError(f"{path}: mesh file not found (paths are relative to the world YAML)")
    try:
        mesh = trimesh.load_mesh(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for a malformed file
        raise ConfigError(f"{path}: not a readable mesh ({type(exc).__name__}: {exc})") from None
    if len(mesh.faces) == 0:
        raise ConfigError(f"{path}: the mesh has no faces")
    bodies = []
    for body in mesh.split(only_watertight=False):
        section = body.section(plane_origin=[0.0, 0.0, height], plane_normal=[0.0, 0.0, 1.0])
        if section is not None:
            bodies.append([ring[:, :2].astype(np.float64) for ring in section.discrete])
    if not bodies:
        lo, hi = mesh.bounds[:, 2]
        raise ConfigError(
            f"{path}: field 'height' {height} m does not cut the mesh (it spans z = {lo:.3g} to "
            f"{hi:.3g} m)"
        )
    return bodies


def ring_edges(rings: list[np.ndarray]) -> np.ndarray:
    """(E, 2, 2) edges of closed rings (the last vertex joined to the first if not already)."""
    edges = []
    for ring in rings:
        if not np.allclose(ring[0], ring[-1]):
            ring = np.vstack([ring, ring[:1]])
        edges.append(np.stack([ring[:-1], ring[1:]], axis=1))
    return np.concatenate(edges) if edges else np.zeros((0, 2, 2))
