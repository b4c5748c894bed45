"""Contact normals of tessellated surfaces: smooth on curved faces, the contact's at creases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from graspbo_worker.normals import SmoothNormals

FALLBACK = np.array([7.0, 7.0, 7.0])


def _cylinder(sections: int = 24) -> SmoothNormals:
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=sections)
    return SmoothNormals.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces))


def _on_side(angle: float, z: float, sections: int = 24) -> np.ndarray:
    """The point of the faceted side at ``angle``: on the chord between two vertices."""
    step = 2 * math.pi / sections
    k = math.floor(angle / step)
    a, b = k * step, (k + 1) * step
    t = (angle - a) / step
    p = (1 - t) * np.array([math.cos(a), math.sin(a)]) + t * np.array([math.cos(b), math.sin(b)])
    return np.array([0.03 * p[0], 0.03 * p[1], z])


def test_side_of_a_faceted_cylinder_gets_the_round_normal() -> None:
    normals = _cylinder()
    for angle in np.linspace(0.01, 2 * math.pi - 0.01, 97):
        n = normals.normal_at(_on_side(angle, 0.01), FALLBACK)
        # Interpolated between the corner normals: within a fraction of the 15 degree facets.
        radial = np.array([math.cos(angle), math.sin(angle), 0.0])
        assert math.degrees(math.acos(min(1.0, n @ radial))) < 1.0


def test_normal_is_continuous_across_a_soft_edge() -> None:
    normals = _cylinder()
    edge = 2 * math.pi / 24
    before = normals.normal_at(_on_side(edge - 1e-7, 0.0), FALLBACK)
    after = normals.normal_at(_on_side(edge + 1e-7, 0.0), FALLBACK)
    assert before == pytest.approx(after, abs=1e-5)


def test_flat_cap_keeps_its_face_normal() -> None:
    n = _cylinder().normal_at(np.array([0.01, 0.005, 0.05]), FALLBACK)
    assert n == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)


def test_crease_edge_and_corner_use_the_contacts_normal() -> None:
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    normals = SmoothNormals.from_mesh(np.asarray(box.vertices), np.asarray(box.faces))
    assert normals.normal_at(np.array([0.01, 0.003, 0.01]), FALLBACK) == pytest.approx(FALLBACK)
    assert normals.normal_at(np.array([0.01, 0.01, 0.01]), FALLBACK) == pytest.approx(FALLBACK)
    # A face's diagonal is no crease: the face normal.
    assert normals.normal_at(np.array([0.01, 0.002, 0.002]), FALLBACK) == pytest.approx(
        [1.0, 0.0, 0.0]
    )
    # The cylinder's rim is a crease too.
    assert _cylinder().normal_at(np.array([0.03, 0.0, 0.05]), FALLBACK) == pytest.approx(FALLBACK)
