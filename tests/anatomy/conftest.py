"""Fixtures of the anatomy tests: synthetic tubes, ../shared data, the phantom.

Real meshes live in the repo's sibling ``../shared`` (never copied into the project);
tests that need them skip with the reason when it is absent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
MESHES = SHARED / "data" / "meshes"
REFERENCE = SHARED / "data" / "vmtk_reference"


def need_shared() -> None:
    if not MESHES.is_dir() or not REFERENCE.is_dir():
        pytest.skip(f"real meshes not available: {MESHES} is absent (the repo's sibling "
                    "../shared holds them; they are never copied into the project)")


def open_tube(radius: float = 1.5, length: float = 20.0, n_around: int = 48,
              n_along: int = 80, axis=(0.0, 0.0, 1.0), offset=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """A straight cylinder open at both ends (no caps), outward normals."""
    theta = 2 * np.pi * np.arange(n_around) / n_around
    z = np.linspace(0.0, length, n_along + 1)
    ring = np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1)
    verts = np.array([[x, y, zz] for zz in z for x, y in ring])
    faces = []
    for i in range(n_along):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            c, d = a + n_around, b + n_around
            faces += [[a, b, d], [a, d, c]]
    m = trimesh.Trimesh(verts, np.array(faces), process=False)
    ax = np.asarray(axis, dtype=float)
    ax /= np.linalg.norm(ax)
    if not np.allclose(ax, [0, 0, 1]):
        rot = trimesh.geometry.align_vectors([0, 0, 1], ax)
        m.apply_transform(rot)
    m.apply_translation(offset)
    return m




@pytest.fixture()
def make_tube():
    """Factory of open straight tubes: make_tube(radius, length, n_around, n_along, ...)."""
    return open_tube


@pytest.fixture()
def shared_data() -> tuple[Path, Path]:
    """(meshes folder, vmtk_reference folder) of ../shared/data, or skip."""
    need_shared()
    return MESHES, REFERENCE


@pytest.fixture(scope="session")
def phantom_vessel():
    from anatomy.mesh import load_vessel
    from anatomy.phantom import bundled_mesh_path

    return load_vessel(bundled_mesh_path())


@pytest.fixture(scope="session")
def phantom_network(phantom_vessel):
    from anatomy.centerlines import extract_centerlines

    return extract_centerlines(phantom_vessel, inlet=0)


@pytest.fixture(scope="session")
def phantom_target():
    from anatomy import target_from_vessel

    return target_from_vessel(path="ica_pcom", progress=False)
