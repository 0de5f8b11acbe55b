"""Collision meshes split into convex pieces: MuJoCo collides a mesh as its hull, which fills the
mouth of an L-shaped jaw; the pieces leave it open."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xembody.errors import URDFError
from xembody.sim.convex_pieces import convex_pieces


def _l_shape(path: Path) -> Path:
    """An L of two 10 mm thick bars (60 and 50 mm long) as one STL: the hull covers the corner
    region between the bars, the mesh does not."""
    import trimesh

    foot = trimesh.creation.box(
        (0.06, 0.02, 0.01), trimesh.transformations.translation_matrix((0.03, 0, 0.005))
    )
    leg = trimesh.creation.box(
        (0.01, 0.02, 0.05), trimesh.transformations.translation_matrix((0.005, 0, 0.025))
    )
    mesh = trimesh.boolean.union([foot, leg], engine="manifold")
    path.write_bytes(mesh.export(file_type="stl"))
    return path


def test_an_l_is_split_and_its_corner_left_open(tmp_path: Path) -> None:
    import trimesh

    mesh_file = _l_shape(tmp_path / "l.stl")
    pieces = convex_pieces(mesh_file)
    assert len(pieces) > 1 and all(p.suffix == ".stl" for p in pieces)
    corner = np.array([[0.02, 0.0, 0.025]])  # above the foot, beside the leg
    whole = trimesh.load(mesh_file)
    assert whole.convex_hull.contains(corner)[0]
    parts = [trimesh.load(p) for p in pieces]
    assert not any(p.convex_hull.contains(corner)[0] for p in parts)
    # the pieces cover the L: a point inside each bar is inside a piece
    for inside in ([0.05, 0.0, 0.005], [0.005, 0.0, 0.04]):
        assert any(p.convex_hull.contains([inside])[0] for p in parts)
    # cached: the second call reuses the same files
    stamps = [p.stat().st_mtime_ns for p in pieces]
    assert convex_pieces(mesh_file) == pieces
    assert [p.stat().st_mtime_ns for p in pieces] == stamps


def test_a_convex_mesh_stays_whole(tmp_path: Path) -> None:
    import trimesh

    path = tmp_path / "box.stl"
    path.write_bytes(trimesh.creation.box((0.02, 0.02, 0.02)).export(file_type="stl"))
    assert convex_pieces(path) == (path,)


def test_unreadable_mesh_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "jaw.stl"
    bad.write_bytes(b"solid nothing\nendsolid\n")
    with pytest.raises(URDFError, match=r"jaw\.stl"):
        convex_pieces(bad)
    with pytest.raises(URDFError, match=r"missing\.stl"):
        convex_pieces(tmp_path / "missing.stl")


def test_an_unwritable_cache_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from xembody.errors import ConfigError
    from xembody.sim.convex_pieces import CACHE_ENV

    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(CACHE_ENV, str(blocker / "cache"))
    with pytest.raises(ConfigError, match=CACHE_ENV):
        convex_pieces(_l_shape(tmp_path / "l.stl"))
