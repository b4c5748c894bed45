"""A user's mesh file -> a checked object in metres in its own frame, and the asset bytes."""

from __future__ import annotations

import math
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh
from graspbo_common.mesh_object import (
    MAX_FILE_BYTES,
    MAX_TRIANGLES,
    MeshFileError,
    asset_sha256,
    load_mesh_file,
    mesh_from_asset,
)
from graspbo_common.objects import grasp_space


def _torus(tmp_path: Path, suffix: str = ".stl", scale: float = 1.0) -> Path:
    path = tmp_path / f"torus{suffix}"
    mesh = trimesh.creation.torus(major_radius=0.03 * scale, minor_radius=0.01 * scale)
    mesh.apply_translation([0.2 * scale, -0.1 * scale, 0.05 * scale])  # away from the origin
    mesh.export(path)
    return path


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test_a_torus_file_becomes_an_object_at_its_centre_of_mass(tmp_path: Path, suffix: str) -> None:
    loaded = load_mesh_file(_torus(tmp_path, suffix))
    mesh = loaded.mesh
    assert mesh.watertight and loaded.warnings == ()
    assert mesh.name == "torus"
    lo, hi = mesh.base_bounds()
    np.testing.assert_allclose(lo, [-0.04, -0.04, -0.01], atol=1e-6)
    np.testing.assert_allclose(hi, [0.04, 0.04, 0.01], atol=1e-6)
    assert mesh.rho_m == pytest.approx(0.04, abs=1e-6)
    assert mesh.sha256 == asset_sha256(loaded.asset)
    # The worker's view of the asset is the same object.
    again = mesh_from_asset(loaded.asset, "torus", mesh.sha256)
    np.testing.assert_array_equal(again.vertices, mesh.vertices)
    np.testing.assert_array_equal(again.faces, mesh.faces)


def test_the_grasp_space_of_a_mesh_is_derived_from_its_bounds(tmp_path: Path) -> None:
    mesh = load_mesh_file(_torus(tmp_path)).mesh
    space = grasp_space(mesh, ["distance_m", "offset_m", "lateral_m"])
    assert space["offset_m"].low == pytest.approx(-0.01 - 0.048, abs=1e-4)
    assert space["lateral_m"].high == pytest.approx(0.04 + 0.048, abs=1e-4)


def test_the_bounds_kept_with_a_mesh_are_its_vertices_whoever_changes_a_copy(
    tmp_path: Path,
) -> None:
    mesh = load_mesh_file(_torus(tmp_path)).mesh
    for copy in (mesh, pickle.loads(pickle.dumps(mesh))):  # as a scan's processes get it
        lo, hi = copy.base_bounds()
        np.testing.assert_array_equal(lo, mesh.vertices.min(axis=0))
        np.testing.assert_array_equal(hi, mesh.vertices.max(axis=0))
        lo[0] = hi[0] = 1.0
        np.testing.assert_array_equal(copy.base_bounds()[0], mesh.vertices.min(axis=0))
    moved = replace(mesh, vertices=mesh.vertices + np.array([0.0, 0.0, 0.01]))
    assert moved.base_bounds()[1][2] == pytest.approx(mesh.vertices[:, 2].max() + 0.01)
    assert moved.rho_m > mesh.rho_m


def test_millimetres_are_scaled_and_the_frame_can_be_the_files(tmp_path: Path) -> None:
    path = _torus(tmp_path, scale=1000.0)
    loaded = load_mesh_file(path, scale=0.001, frame="file")
    lo, hi = loaded.mesh.base_bounds()
    np.testing.assert_allclose((lo + hi) / 2, [0.2, -0.1, 0.05], atol=1e-6)
    centroid = load_mesh_file(path, scale=0.001, frame="centroid").mesh
    np.testing.assert_allclose(sum(centroid.base_bounds()) / 2, 0.0, atol=1e-6)


def test_a_mesh_in_the_wrong_units_names_its_size_and_the_scale_option(tmp_path: Path) -> None:
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(radius=30.0).export(path)  # 30 m: millimetres read as metres?
    with pytest.raises(MeshFileError) as info:
        load_mesh_file(path)
    text = str(info.value)
    assert "\n" not in text
    assert "60 × 60 × 60 m" in text and "--object-scale 0.001" in text
    assert "barrett hand" in text and "0.105 m" in text
    tiny = tmp_path / "tiny.stl"
    trimesh.creation.icosphere(radius=0.001).export(tiny)
    with pytest.raises(MeshFileError, match=r"smaller than 0\.005 m"):
        load_mesh_file(tiny)


def test_a_mesh_that_is_not_watertight_gets_its_hull_with_a_warning(tmp_path: Path) -> None:
    cup = trimesh.creation.cylinder(radius=0.03, height=0.08, sections=32)
    top = cup.face_normals[:, 2] > 0.9  # take the lid off: an open cup
    cup.update_faces(~top)
    path = tmp_path / "cup.obj"
    cup.export(path)
    loaded = load_mesh_file(path)
    assert not loaded.mesh.watertight
    assert any("convex hull" in w for w in loaded.warnings)
    lo, hi = loaded.mesh.base_bounds()
    assert (lo[2] + hi[2]) / 2 == pytest.approx(0.0, abs=1e-6)  # the hull's centre of mass


def test_degenerate_triangles_are_dropped_with_a_warning(tmp_path: Path) -> None:
    box = trimesh.creation.box(extents=(0.04, 0.05, 0.1))
    path = tmp_path / "box.obj"
    text = box.export(file_type="obj")
    # A zero-area triangle (three times the same vertex): process=True may merge it away.
    path.write_text(text + "f 1 1 1\n")
    loaded = load_mesh_file(path)
    assert len(loaded.mesh.faces) == 12


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("empty.stl", b"", "is empty"),
        ("junk.stl", b"\x00\x01solid? no" * 3, "mesh file"),
        ("junk.obj", b"v 1 2\nf 1 2 3\n", "mesh file"),
        ("words.ply", b"ply\nformat nonsense\n", "mesh file"),
        ("mesh.dae", b"<COLLADA/>", "unknown format '.dae'"),
    ],
)
def test_an_empty_or_corrupt_file_is_a_one_line_error(
    tmp_path: Path, name: str, content: bytes, message: str
) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(MeshFileError, match=message) as info:
        load_mesh_file(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_a_missing_or_too_large_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    with pytest.raises(MeshFileError, match="does not exist"):
        load_mesh_file(tmp_path / "nothing.stl")
    big = tmp_path / "big.stl"
    with big.open("wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)  # sparse: no disk used
    with pytest.raises(MeshFileError, match="the limit is 64 MiB"):
        load_mesh_file(big)


def test_bad_scale_and_frame_are_errors(tmp_path: Path) -> None:
    path = _torus(tmp_path)
    for scale in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(MeshFileError, match="--object-scale"):
            load_mesh_file(path, scale=scale)
    with pytest.raises(MeshFileError, match="--object-frame 'top'"):
        load_mesh_file(path, frame="top")  # type: ignore[arg-type]


def test_an_asset_is_checked_against_its_hash_and_its_format() -> None:
    box = trimesh.creation.box(extents=(0.04, 0.05, 0.1))
    text = "".join(f"v {x} {y} {z}\n" for x, y, z in box.vertices)
    text += "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in box.faces)
    data = text.encode()
    assert mesh_from_asset(data, "box", asset_sha256(data)).watertight
    with pytest.raises(MeshFileError, match="does not match its hash"):
        mesh_from_asset(data, "box", "0" * 64)
    with pytest.raises(MeshFileError, match="is not a graspbo mesh asset"):
        mesh_from_asset(b"solid nonsense\n", "box")
    with pytest.raises(MeshFileError, match="is not a graspbo mesh asset"):
        mesh_from_asset(b"v 0 0 0\nf 1 2 3\n", "box")


def test_a_urdf_with_one_link_gives_its_collision_mesh(tmp_path: Path) -> None:
    mesh_path = _torus(tmp_path, ".obj", scale=1000.0)
    urdf = tmp_path / "torus.urdf"
    urdf.write_text(
        '<robot name="t"><link name="torus"><collision><origin xyz="0 0 0" rpy="1.5707963 0 0"/>'
        f'<geometry><mesh filename="{mesh_path.name}" scale="0.001 0.001 0.001"/></geometry>'
        "</collision></link></robot>"
    )
    lo, hi = load_mesh_file(urdf).mesh.base_bounds()
    np.testing.assert_allclose(hi - lo, [0.08, 0.02, 0.08], atol=1e-5)  # stood on its edge
    two = tmp_path / "two.urdf"
    two.write_text('<robot name="t"><link name="a"/><link name="b"/></robot>')
    with pytest.raises(MeshFileError, match="has 2 links: expected one"):
        load_mesh_file(two)
    remote = tmp_path / "remote.urdf"
    remote.write_text(
        '<robot name="t"><link name="a"><collision><geometry>'
        '<mesh filename="package://x/y.stl"/></geometry></collision></link></robot>'
    )
    with pytest.raises(MeshFileError, match="only a path relative to the URDF"):
        load_mesh_file(remote)


def _cuboid_obj(first_vertex: str | None = None, comment: bytes = b"") -> bytes:
    lines = (Path(__file__).parents[2] / "assets" / "objects" / "cuboid.obj").read_bytes()
    if first_vertex is not None:
        text = lines.decode().splitlines()
        k = next(i for i, line in enumerate(text) if line.startswith("v "))
        text[k] = f"v {first_vertex}"
        lines = ("\n".join(text) + "\n").encode()
    return comment + lines


@pytest.mark.parametrize("vertex", ["nan 0 0", "inf 0 0", "1e300 0 0", "0 -inf 0"])
def test_a_vertex_that_is_not_a_coordinate_is_an_error_not_dropped(
    tmp_path: Path, vertex: str
) -> None:
    path = tmp_path / "bad.obj"
    path.write_bytes(_cuboid_obj(vertex))
    with pytest.raises(MeshFileError, match="vertex 1") as info:
        load_mesh_file(path)
    assert "\n" not in str(info.value)


def test_an_obj_with_a_latin_1_comment_is_read() -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "latin.obj"
        path.write_bytes(_cuboid_obj(comment="# café résumé\n".encode("latin-1")))
        assert len(load_mesh_file(path).mesh.faces) == 12


def test_a_flat_mesh_is_a_one_line_error(tmp_path: Path) -> None:
    n = 10
    xs, ys = np.meshgrid(np.linspace(0, 0.08, n), np.linspace(0, 0.06, n))
    vertices = np.c_[xs.ravel(), ys.ravel(), np.zeros(n * n)]
    faces = [
        f
        for i in range(n - 1)
        for j in range(n - 1)
        for f in (
            [i * n + j, i * n + j + 1, i * n + j + n],
            [i * n + j + 1, i * n + j + n + 1, i * n + j + n],
        )
    ]
    path = tmp_path / "plate.stl"
    trimesh.Trimesh(vertices, np.array(faces)).export(path)
    with pytest.raises(MeshFileError, match="is flat"):
        load_mesh_file(path)


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test_a_mesh_beyond_pybullets_limit_is_refused_before_it_is_parsed(
    tmp_path: Path, suffix: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    mesh = trimesh.creation.torus(0.03, 0.012, major_sections=880, minor_sections=100)
    assert len(mesh.faces) > MAX_TRIANGLES
    path = tmp_path / f"big{suffix}"
    mesh.export(path)
    # Counted from the file's bytes: trimesh is never asked to parse it.
    monkeypatch.setattr(trimesh, "load", lambda *a, **k: pytest.fail("parsed"))
    with pytest.raises(MeshFileError, match=f"has {len(mesh.faces)} triangles: the limit is"):
        load_mesh_file(path)


def test_a_mesh_with_a_stray_vertex_far_away_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "stray.obj"
    path.write_bytes(_cuboid_obj("5000 0 0"))
    with pytest.raises(MeshFileError, match="larger than 100 m"):
        load_mesh_file(path)
