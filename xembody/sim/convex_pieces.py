"""Convex pieces of a collision mesh, because MuJoCo collides every mesh as its convex hull.

For an arm link the hull is a fair, slightly conservative bound. A one-jaw gripper is different:
its fixed jaw is usually one L-shaped mesh (Unitree z1's ``z1_GripperStator.STL``: the wrist
housing and the lower jaw), and the hull of an L fills the mouth between the jaws. On z1 the hull
reaches 9 mm past the jaw's face onto the TCP axis, so the gripper lands on the cube and pushes it
away instead of closing around it. The meshes of a URDF's own gripper are therefore split into
convex pieces by V-HACD (:func:`trimesh.decomposition.convex_decomposition`, the ``vhacdx``
package that yourdfpy's ``trimesh[easy]`` installs); each piece becomes one MuJoCo geom
(:func:`xembody.sim.urdf_mjcf._own_gripper`).

V-HACD takes a few seconds per mesh, so the pieces are kept in a cache directory
(``$XEMBODY_CACHE``, else ``$XDG_CACHE_HOME/xembody``, else ``~/.cache/xembody``), keyed by the
mesh file's SHA-256 and the decomposition's settings. They are written to a scratch directory
that is renamed into place, so a reader never sees half a set.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import shutil
from pathlib import Path

from xembody.errors import ConfigError, URDFError

__all__ = ["CACHE_ENV", "MAX_PIECES", "cache_dir", "convex_pieces"]

#: Environment variable naming xembody's cache directory.
CACHE_ENV = "XEMBODY_CACHE"
#: Most convex pieces V-HACD may make of one mesh.
MAX_PIECES = 16
#: Bumped when the decomposition changes, so old pieces are not reused.
_VERSION = 1


def cache_dir() -> Path:
    """xembody's cache directory (module docstring); created on first use."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "xembody"


def convex_pieces(mesh_file: str | os.PathLike[str]) -> tuple[Path, ...]:
    """STL files of the convex pieces of ``mesh_file`` (cached, module docstring).

    A mesh that V-HACD keeps in one piece is returned as itself: ``(mesh_file,)``. A file that
    trimesh cannot read as a triangle mesh is a :class:`~xembody.errors.URDFError` naming it.
    """
    path = Path(mesh_file)
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:32]
    except OSError as exc:
        raise URDFError(f"{path}: cannot read the collision mesh ({exc.strerror})") from None
    target = cache_dir() / "convex" / f"{digest}-v{_VERSION}-{MAX_PIECES}"
    if not target.is_dir():
        _decompose(path, target)
    pieces = tuple(sorted(target.glob("piece*.stl")))
    return pieces if len(pieces) > 1 else (path,)


def _decompose(path: Path, target: Path) -> None:
    import trimesh
    from trimesh.decomposition import convex_decomposition

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise URDFError(f"{path}: not a readable collision mesh ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) < 4:
        raise URDFError(f"{path}: not a readable collision mesh (no triangles)")
    parts = convex_decomposition(mesh, maxConvexHulls=MAX_PIECES)
    scratch = target.parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}"
    try:
        scratch.mkdir(parents=True)
    except OSError as exc:
        raise ConfigError(
            f"{target.parent}: cannot write the convex pieces of {path.name} ({exc.strerror}); "
            f"set {CACHE_ENV} to a writable directory"
        ) from None
    try:
        for i, part in enumerate(parts):
            piece = trimesh.Trimesh(vertices=part["vertices"], faces=part["faces"])
            data = piece.export(file_type="stl")  # binary STL
            assert isinstance(data, bytes)
            (scratch / f"piece{i:02d}.stl").write_bytes(data)
        try:
            os.rename(scratch, target)
        except OSError:
            if not target.is_dir():  # else another process put the same pieces there first
                raise
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
