"""The native episode format: one HDF5 file per (robot, task, session).

Layout on disk::

    <out>/<robot>/<task>/session_<k>.h5
        attrs: format, robot, task, session, xembody_version
        episode_<id>/                       one group per episode, id = 0, 1, 2, ...
            joint_positions   (T, dof)  float64   rad (or m), ordered as attrs['joint_names']
            joint_velocities  (T, dof)  float64
            gripper_qpos      (T, G)    float64   native gripper joint positions (G may be 0)
            raw_action        (T, A)    float64   the robot-native command exactly as sent
            common_action     (T, 7)    float64   the scaled common action that was commanded
            timestamps        (T,)      float64   seconds since the episode start, increasing
            reward            (T,)      float64
            object_state      (T, K)    float64   task objects (K may be 0)
            state             (T, 8)    float64   end-effector-only episodes: the 8-D common state
                                                  (docs/conventions.md), the joint arrays then
                                                  have zero columns (optional)
            images/<camera>   (T, H, W, 3) uint8  upright (row 0 = top), gzip, chunk (1, H, W, 3)
            sim/qpos          (T, nq)   float64   MuJoCo state per step, for replay (optional)
            sim/qvel          (T, nv)   float64
            sim/model_xml     ()        string    MuJoCo model (a hard link when repeated in a file)
            final/joint_positions (dof,) float64  the joints after the last action (optional)
            final/gripper_qpos    (G,)   float64  the gripper joints after the last action
            final/object_state    (K,)   float64  the task objects after it (optional)
            final/state           (8,)   float64  end-effector-only episodes: the state after it
            attrs: robot, task, seed, session, episode_id, success, terminated, instruction,
                   expert, xembody_version, control_hz, joint_names, start

Step convention: step ``t`` holds the observation at time ``t`` (joints, images, object state,
timestamp) and the action taken at ``t`` after that observation (``raw_action[t]``,
``common_action[t]``), and the reward received for it. An episode of ``T`` steps therefore has
``T`` observations and ``T`` actions; the last action is the one sent at the final observation.
``final/`` holds the pose that last action reached (the robot's joints after it, no camera frame):
with it every step's executed motion is known. A recording without it (format 1, or an ingested
source that has no pose after its last action) stores its first ``T - 1`` steps in a dataset
(:func:`executed_episode`).

``terminated`` is true when the episode ended by success or failure, false when it ran out of time.

End-effector-only episodes (ingested through an embodiment card from a dataset without joints)
hold ``state`` (the card-converted TCP pose and finger gap) and ``joint_positions``,
``joint_velocities`` and ``gripper_qpos`` with zero columns: the joint state is absent
(:attr:`Episode.has_joints` false), and ``common_action`` is the card-converted action, scaled
by the fixed bounds but not clipped (the builder clips it).

Files are written to ``<file>.tmp`` and moved into place with :func:`os.replace` on close, so a
reader never sees a half-written file. Every problem found while reading (truncated or corrupt
file, missing key, wrong shape, non-finite number, zero steps) raises
:class:`~xembody.errors.RecordingError` naming the file, the episode and the field.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np

from xembody._version import __version__
from xembody.errors import RecordingError
from xembody.tasks import START_MODES

if TYPE_CHECKING:
    from xembody.robots.config import RobotConfig

#: Version of this on-disk layout (file attribute ``format``): 2 adds ``final/``.
FORMAT_VERSION = 2
SESSION_PATTERN = re.compile(r"^session_(\d+)\.h5$")
EPISODE_PATTERN = re.compile(r"^episode_(\d+)$")

#: Per-step float arrays: name -> number of dimensions (1 = (T,), 2 = (T, n)).
_STEP_ARRAYS: dict[str, int] = {
    "joint_positions": 2,
    "joint_velocities": 2,
    "gripper_qpos": 2,
    "raw_action": 2,
    "common_action": 2,
    "timestamps": 1,
    "reward": 1,
    "object_state": 2,
}
_META_ATTRS = (
    "robot",
    "task",
    "seed",
    "session",
    "episode_id",
    "success",
    "terminated",
    "instruction",
    "expert",
    "xembody_version",
    "control_hz",
    "joint_names",
    "start",
)


def session_key(robot: str, task: str, session: int) -> str:
    """``<robot>/<task>/session_<k>``: a session's key, unique across a raw directory."""
    return f"{robot}/{task}/session_{session}"


def episode_key(robot: str, task: str, session: int, episode_id: int) -> str:
    """``<robot>/<task>/session_<k>/episode_<id>``: an episode's key across a raw directory."""
    return f"{session_key(robot, task, session)}/episode_{episode_id}"


@dataclass(frozen=True)
class EpisodeMeta:
    """What an episode is: who recorded it, on which task, and how it ended."""

    robot: str
    task: str
    session: int
    episode_id: int
    joint_names: tuple[str, ...]
    control_hz: float
    instruction: str = ""
    seed: int = 0
    success: bool = False
    terminated: bool = False
    expert: str = ""
    xembody_version: str = __version__
    start: str = "native"

    def __post_init__(self) -> None:
        for attr in ("robot", "task"):
            value = getattr(self, attr)
            if not isinstance(value, str) or not value or "/" in value:
                raise RecordingError(
                    f"EpisodeMeta.{attr}: expected a non-empty name without '/', found {value!r}"
                )
        for attr in ("session", "episode_id", "seed"):
            value = getattr(self, attr)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise RecordingError(
                    f"EpisodeMeta.{attr}: expected an integer >= 0, found {value!r}"
                )
            object.__setattr__(self, attr, int(value))
        names = tuple(str(n) for n in self.joint_names)
        if not names:
            raise RecordingError("EpisodeMeta.joint_names: expected at least one joint, found none")
        object.__setattr__(self, "joint_names", names)
        rate = float(self.control_hz)
        if not (math.isfinite(rate) and rate > 0):
            raise RecordingError(
                f"EpisodeMeta.control_hz: expected a positive number, found {self.control_hz!r}"
            )
        object.__setattr__(self, "control_hz", rate)
        if self.start not in START_MODES:
            raise RecordingError(
                f"EpisodeMeta.start: expected one of {list(START_MODES)}, found {self.start!r}"
            )
        object.__setattr__(self, "success", bool(self.success))
        object.__setattr__(self, "terminated", bool(self.terminated))

    @classmethod
    def for_robot(
        cls, config: RobotConfig, *, task: str, session: int, episode_id: int, **fields: Any
    ) -> EpisodeMeta:
        """The meta of an episode of robot ``config``: ``robot``, ``joint_names`` and
        ``control_hz`` from its registry entry, the other fields as given."""
        return cls(
            robot=config.name,
            task=task,
            session=session,
            episode_id=episode_id,
            joint_names=config.joint_names,
            control_hz=config.control_hz,
            **fields,
        )

    @property
    def session_id(self) -> str:
        """``<robot>/<task>/session_<k>``: unique across a raw directory."""
        return session_key(self.robot, self.task, self.session)

    @property
    def key(self) -> str:
        """``<robot>/<task>/session_<k>/episode_<id>``: unique across a raw directory."""
        return episode_key(self.robot, self.task, self.session, self.episode_id)


@dataclass(frozen=True, eq=False)
class Episode:
    """One recorded episode of ``T`` steps (see the module docstring for the step convention).

    Arrays: ``joint_positions``/``joint_velocities  # (T, dof)``, ``gripper_qpos  # (T, G)``,
    ``raw_action  # (T, A)``, ``common_action  # (T, 7)``, ``timestamps``/``reward  # (T,)``,
    ``object_state  # (T, K)``, ``images[camera]  # (T, H, W, 3) uint8``, optional
    ``sim_qpos  # (T, nq)``, ``sim_qvel  # (T, nv)``, ``sim_model_xml``, and the pose the last
    action reached, ``final_joint_positions  # (dof,)`` with ``final_gripper_qpos  # (G,)``
    (both or neither) and optionally ``final_object_state  # (K,)``. ``source`` is the file an episode was read from ("" for one built in
    memory). Validated on construction.
    """

    meta: EpisodeMeta
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    gripper_qpos: np.ndarray
    raw_action: np.ndarray
    common_action: np.ndarray
    timestamps: np.ndarray
    reward: np.ndarray
    object_state: np.ndarray
    images: Mapping[str, np.ndarray] = field(default_factory=dict)
    sim_qpos: np.ndarray | None = None
    sim_qvel: np.ndarray | None = None
    sim_model_xml: str | None = None
    final_joint_positions: np.ndarray | None = None
    final_gripper_qpos: np.ndarray | None = None
    final_object_state: np.ndarray | None = None
    #: ``(8,)``: the state the last action reached, of an end-effector-only episode
    final_state: np.ndarray | None = None
    source: str = ""
    #: ``(T, 8)``: the common state of an end-effector-only episode (None: from the joints)
    state: np.ndarray | None = None

    def __post_init__(self) -> None:
        where = f"{self.source or '<memory>'}, episode_{self.meta.episode_id}"
        for name, ndim in _STEP_ARRAYS.items():
            object.__setattr__(self, name, float_field(getattr(self, name), ndim, where, name))
        steps = self.joint_positions.shape[0]
        if steps == 0:
            raise RecordingError(f"{where}, field 'joint_positions': episode has zero steps")
        dof = len(self.meta.joint_names)
        if self.state is not None:
            state = float_field(self.state, 2, where, "state")
            _expect_shape(where, "state", state, (steps, 8))
            expect_finite(where, "state", state)
            object.__setattr__(self, "state", state)
            dof = 0  # end-effector only: the joint arrays have no columns
            if self.gripper_qpos.shape[1]:
                raise RecordingError(
                    f"{where}, field 'gripper_qpos': an end-effector-only episode (with 'state') "
                    f"has no joint arrays, found {self.gripper_qpos.shape[1]} columns"
                )
        _expect_shape(where, "joint_positions", self.joint_positions, (steps, dof))
        _expect_shape(where, "joint_velocities", self.joint_velocities, (steps, dof))
        _expect_shape(where, "common_action", self.common_action, (steps, 7))
        for name in ("gripper_qpos", "raw_action", "timestamps", "reward", "object_state"):
            array = getattr(self, name)
            _expect_shape(where, name, array, (steps, *array.shape[1:]))
        for name in _STEP_ARRAYS:
            expect_finite(where, name, getattr(self, name))
        if steps > 1 and not np.all(np.diff(self.timestamps) > 0):
            bad = int(np.argmin(np.diff(self.timestamps) > 0)) + 1
            raise RecordingError(
                f"{where}, field 'timestamps': expected strictly increasing seconds, found "
                f"{self.timestamps[bad - 1]!r} then {self.timestamps[bad]!r} at step {bad}"
            )
        object.__setattr__(self, "images", image_fields(self.images, steps, where))
        for name in ("sim_qpos", "sim_qvel"):
            value = getattr(self, name)
            if value is not None:
                array = float_field(value, 2, where, name.replace("_", "/", 1))
                _expect_shape(where, name.replace("_", "/", 1), array, (steps, array.shape[1]))
                object.__setattr__(self, name, array)
        self._check_final(where, dof)

    def _check_final(self, where: str, dof: int) -> None:
        q, grip = self.final_joint_positions, self.final_gripper_qpos
        if q is None and grip is None:
            return
        if q is None or grip is None:
            missing = "final/joint_positions" if q is None else "final/gripper_qpos"
            raise RecordingError(f"{where}, field {missing!r}: missing (final/ needs both)")
        for name, value, width in (
            ("final/joint_positions", q, dof),
            ("final/gripper_qpos", grip, self.gripper_qpos.shape[1]),
        ):
            array = float_field(np.reshape(value, (1, -1)), 2, where, name)
            _expect_shape(where, name, array, (1, width))
            expect_finite(where, name, array)
            object.__setattr__(self, name.replace("/", "_"), array[0])
        if self.final_state is not None:
            array = float_field(np.reshape(self.final_state, (1, -1)), 2, where, "final/state")
            _expect_shape(where, "final/state", array, (1, 8))
            expect_finite(where, "final/state", array)
            object.__setattr__(self, "final_state", array[0])
        if self.final_object_state is not None:
            name = "final/object_state"
            array = float_field(np.reshape(self.final_object_state, (1, -1)), 2, where, name)
            _expect_shape(where, name, array, (1, self.object_state.shape[1]))
            expect_finite(where, name, array)
            object.__setattr__(self, "final_object_state", array[0])

    @property
    def has_final_pose(self) -> bool:
        """Whether the pose after the last action is recorded (``final/``)."""
        return self.final_joint_positions is not None

    @property
    def num_steps(self) -> int:
        return int(self.joint_positions.shape[0])

    @property
    def dof(self) -> int:
        return int(self.joint_positions.shape[1])

    @property
    def has_joints(self) -> bool:
        """False for an end-effector-only episode (its ``state`` stands in for the joints)."""
        return self.state is None


def executed_episode(episode: Episode) -> Episode:
    """``episode`` with the executed motion of every step known: the steps a dataset stores.

    An episode with ``final/`` (the pose its last action reached) is returned as it is. One
    without it (a format 1 recording, an ingested source with no pose after its last action)
    keeps its first ``T - 1`` steps: observation ``T - 1`` becomes the final pose, so step
    ``T - 2``'s action is the motion to it, and the dropped step's reward is added to step
    ``T - 2``'s (the episode's return is kept; how it ended, ``meta``, stays). A one-step episode
    without ``final/`` has no executed motion: :class:`RecordingError`.
    """
    if episode.has_final_pose:
        return episode
    where = f"{episode.source or '<memory>'}, episode_{episode.meta.episode_id}"
    if episode.num_steps < 2:
        raise RecordingError(
            f"{where}, field 'final/joint_positions': missing, and a one-step episode has no "
            "other pose to take its action's motion to"
        )
    reward = episode.reward[:-1].copy()
    reward[-1] += episode.reward[-1]
    cut = {name: getattr(episode, name)[:-1] for name in _STEP_ARRAYS if name != "reward"}
    return dataclasses.replace(
        episode,
        reward=reward,
        images={camera: frames[:-1] for camera, frames in episode.images.items()},
        sim_qpos=None if episode.sim_qpos is None else episode.sim_qpos[:-1],
        sim_qvel=None if episode.sim_qvel is None else episode.sim_qvel[:-1],
        state=None if episode.state is None else episode.state[:-1],
        final_joint_positions=episode.joint_positions[-1],
        final_gripper_qpos=episode.gripper_qpos[-1],
        final_object_state=episode.object_state[-1],
        final_state=None if episode.state is None else episode.state[-1],
        **cut,
    )


def float_field(
    value: Any, ndim: int, where: str, name: str, *, promote: bool = False
) -> np.ndarray:
    """Field ``name`` of the recording at ``where`` as a float64 array of ``ndim`` (1: ``(T,)``,
    2: ``(T, n)``) dimensions; ``promote``: a ``(T,)`` field stands for ``(T, 1)``.

    :class:`RecordingError` naming ``where`` and the field otherwise.
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise RecordingError(
            f"{where}, field {name!r}: expected numbers, found {value!r}"
        ) from None
    if promote and ndim == 2 and array.ndim == 1:
        array = array[:, None]
    if array.ndim != ndim:
        want = "(T,)" if ndim == 1 else "(T, n)"
        raise RecordingError(
            f"{where}, field {name!r}: expected shape {want}, found {array.shape} "
            f"({array.ndim} dimensions)"
        )
    return array


def image_fields(images: Mapping[str, Any], steps: int, where: str) -> dict[str, np.ndarray]:
    """Every camera's frames as a uint8 ``(steps, H, W, 3)`` array (upright RGB), or a
    :class:`RecordingError` naming ``where`` and the field ``images/<camera>``."""
    out: dict[str, np.ndarray] = {}
    for camera, value in images.items():
        frames = np.asarray(value)
        label = f"images/{camera}"
        if frames.dtype != np.uint8:
            raise RecordingError(
                f"{where}, field {label!r}: expected uint8 pixels, found {frames.dtype}"
            )
        if frames.ndim != 4 or frames.shape[3] != 3:
            raise RecordingError(
                f"{where}, field {label!r}: expected shape (T, H, W, 3), found {frames.shape}"
            )
        if frames.shape[0] != steps:
            raise RecordingError(
                f"{where}, field {label!r}: expected {steps} frames (one per joint_positions "
                f"row), found {frames.shape[0]}"
            )
        out[str(camera)] = frames
    return out


def _expect_shape(where: str, name: str, array: np.ndarray, shape: tuple[int, ...]) -> None:
    if array.shape != shape:
        raise RecordingError(
            f"{where}, field {name!r}: expected shape {shape} (T = number of joint_positions "
            f"rows), found {array.shape}"
        )


def expect_finite(where: str, name: str, array: np.ndarray, unit: str = "step") -> None:
    """:class:`RecordingError` naming the first ``unit`` (row) of ``array`` with a NaN or inf."""
    finite = np.isfinite(array)
    if not finite.all():
        row = int(np.argwhere(~finite)[0][0])
        raise RecordingError(
            f"{where}, field {name!r}: expected finite numbers, found NaN or inf at {unit} {row}"
        )


# ----------------------------------------------------------------------------------- writing
def recording_path(out_dir: str | os.PathLike[str], robot: str, task: str, session: int) -> Path:
    """``<out_dir>/<robot>/<task>/session_<session>.h5``."""
    return Path(out_dir) / robot / task / f"session_{int(session)}.h5"


class RecordingWriter:
    """Append episodes of one (robot, task, session) to one HDF5 file.

    Use as a context manager. Data go to ``<path>.tmp``; a clean exit moves it onto ``path`` with
    :func:`os.replace`; an exception inside the ``with`` block removes the temporary file and leaves
    any previous ``path`` untouched. Each appended episode is flushed to disk.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        robot: str,
        task: str,
        session: int,
        overwrite: bool = False,
        image_compression: int = 4,
    ) -> None:
        self.path = Path(path)
        self.robot, self.task, self.session = robot, task, int(session)
        self.tmp_path = self.path.with_name(self.path.name + ".tmp")
        self._overwrite = overwrite
        self._compression = int(image_compression)
        self._file: Any = None
        self._ids: set[int] = set()
        self._model_xml_link: tuple[str, str] | None = None  # (xml text, dataset path)

    @classmethod
    def for_session(
        cls, out_dir: str | os.PathLike[str], robot: str, task: str, session: int, **kwargs: Any
    ) -> RecordingWriter:
        """A writer for ``<out_dir>/<robot>/<task>/session_<session>.h5``."""
        path = recording_path(out_dir, robot, task, session)
        return cls(path, robot=robot, task=task, session=session, **kwargs)

    def __enter__(self) -> RecordingWriter:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def open(self) -> None:
        import h5py

        if self._file is not None:
            return
        if self.path.exists() and not self._overwrite:
            raise RecordingError(
                f"{self.path}: recording already exists (pass overwrite=True to replace it)"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = h5py.File(self.tmp_path, "w")
        attrs = self._file.attrs
        attrs["format"] = FORMAT_VERSION
        attrs["robot"], attrs["task"], attrs["session"] = self.robot, self.task, self.session
        attrs["xembody_version"] = __version__

    @property
    def num_episodes(self) -> int:
        return len(self._ids)

    def append(self, episode: Episode) -> None:
        """Write one episode as group ``episode_<id>`` and flush."""
        if self._file is None:
            self.open()
        meta = episode.meta
        where = f"{self.tmp_path}, episode_{meta.episode_id}"
        mine = (self.robot, self.task, self.session)
        if (meta.robot, meta.task, meta.session) != mine:
            raise RecordingError(
                f"{where}: episode is for (robot, task, session) "
                f"{(meta.robot, meta.task, meta.session)}, this file holds {mine}"
            )
        if meta.episode_id in self._ids:
            raise RecordingError(f"{where}, field 'episode_id': duplicate id {meta.episode_id}")
        group = self._file.create_group(f"episode_{meta.episode_id}")
        for name in _STEP_ARRAYS:
            group.create_dataset(name, data=getattr(episode, name))
        if episode.state is not None:
            group.create_dataset("state", data=episode.state)
        images = group.create_group("images")
        for camera, frames in episode.images.items():
            images.create_dataset(
                camera,
                data=frames,
                chunks=(1, *frames.shape[1:]),
                compression="gzip",
                compression_opts=self._compression,
            )
        if episode.sim_qpos is not None or episode.sim_qvel is not None:
            sim = group.require_group("sim")
            if episode.sim_qpos is not None:
                sim.create_dataset("qpos", data=episode.sim_qpos)
            if episode.sim_qvel is not None:
                sim.create_dataset("qvel", data=episode.sim_qvel)
        if episode.sim_model_xml is not None:
            sim = group.require_group("sim")
            link = self._model_xml_link
            if link is not None and link[0] == episode.sim_model_xml:
                sim["model_xml"] = self._file[link[1]]  # hard link: stored once per file
            else:
                sim.create_dataset("model_xml", data=episode.sim_model_xml)
                self._model_xml_link = (episode.sim_model_xml, f"{group.name}/sim/model_xml")
        if episode.final_joint_positions is not None:
            final = group.create_group("final")
            final.create_dataset("joint_positions", data=episode.final_joint_positions)
            final.create_dataset("gripper_qpos", data=episode.final_gripper_qpos)
            if episode.final_object_state is not None:
                final.create_dataset("object_state", data=episode.final_object_state)
            if episode.final_state is not None:
                final.create_dataset("state", data=episode.final_state)
        for key in _META_ATTRS:
            value = getattr(meta, key)
            group.attrs[key] = list(value) if key == "joint_names" else value
        group.attrs["has_joints"] = episode.has_joints
        self._ids.add(meta.episode_id)
        self._file.flush()

    def close(self) -> None:
        """Finish the file and move it into place."""
        if self._file is None:
            return
        self._file.close()
        self._file = None
        os.replace(self.tmp_path, self.path)

    def abort(self) -> None:
        """Drop the temporary file; ``path`` keeps whatever it held before."""
        if self._file is not None:
            self._file.close()
            self._file = None
        self.tmp_path.unlink(missing_ok=True)


# ----------------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class RecordingHeader:
    """File-level facts of one recording, read without loading any episode."""

    path: Path
    robot: str
    task: str
    session: int
    episode_ids: tuple[int, ...]

    @property
    def session_id(self) -> str:
        return f"{self.robot}/{self.task}/session_{self.session}"


def list_recordings(raw_dir: str | os.PathLike[str]) -> list[Path]:
    """Every ``<robot>/<task>/session_<k>.h5`` under ``raw_dir``, sorted (robot, task, k)."""
    root = Path(raw_dir)
    if not root.is_dir():
        raise RecordingError(f"{root}: raw recording directory not found")
    found: list[tuple[str, str, int, Path]] = []
    for path in root.glob("*/*/session_*.h5"):
        match = SESSION_PATTERN.match(path.name)
        if match and path.is_file():
            found.append((path.parent.parent.name, path.parent.name, int(match.group(1)), path))
    return [p for *_, p in sorted(found)]


def _open(path: Path) -> Any:
    import h5py

    if path.is_dir():
        raise RecordingError(f"{path}: is a directory, expected a recording file (.h5)")
    try:
        return h5py.File(path, "r")
    except FileNotFoundError:
        raise RecordingError(f"{path}: recording not found") from None
    except OSError as exc:
        detail = " ".join(str(exc).split())  # HDF5 messages may span lines
        raise RecordingError(
            f"{path}: cannot open recording (truncated or not an HDF5 file: {detail})"
        ) from None


def _text(value: Any) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def _attr(attrs: Any, key: str, where: str) -> Any:
    if key not in attrs:
        raise RecordingError(f"{where}, attribute {key!r}: missing")
    return attrs[key]


def read_header(path: str | os.PathLike[str]) -> RecordingHeader:
    """The file attributes and the sorted episode ids of one recording."""
    path = Path(path)
    with _open(path) as f:
        try:
            robot = _text(_attr(f.attrs, "robot", str(path)))
            task = _text(_attr(f.attrs, "task", str(path)))
            session = int(_attr(f.attrs, "session", str(path)))
            ids: list[int] = []
            for name in f:
                match = EPISODE_PATTERN.match(name)
                if match is None:
                    raise RecordingError(
                        f"{path}, group {name!r}: unexpected top-level entry "
                        "(expected episode_<id> groups only)"
                    )
                ids.append(int(match.group(1)))
        except (OSError, KeyError, RuntimeError) as exc:
            raise RecordingError(f"{path}: corrupt recording ({exc})") from None
    return RecordingHeader(path, robot, task, session, tuple(sorted(ids)))


def read_episode(
    path: str | os.PathLike[str], episode_id: int, *, images: bool = True, sim: bool = True
) -> Episode:
    """Read one episode; ``images=False`` / ``sim=False`` skip the pixel and MuJoCo arrays."""
    path = Path(path)
    with _open(path) as f:
        return _read_group(f, path, int(episode_id), images=images, sim=sim)


def read_recording(
    path: str | os.PathLike[str], *, images: bool = True, sim: bool = True
) -> Iterator[Episode]:
    """Every episode of one recording, in episode-id order.

    Raises :class:`RecordingError` at the first bad episode; use :func:`read_header` and
    :func:`read_episode` to read past bad episodes.
    """
    header = read_header(path)
    with _open(header.path) as f:
        for episode_id in header.episode_ids:
            yield _read_group(f, header.path, episode_id, images=images, sim=sim)


def _read_group(f: Any, path: Path, episode_id: int, *, images: bool, sim: bool) -> Episode:
    import h5py

    where = f"{path}, episode_{episode_id}"
    name = f"episode_{episode_id}"
    if name not in f:
        raise RecordingError(f"{where}: no such episode in the file")
    try:
        group = f[name]
        arrays: dict[str, Any] = {}
        for key in _STEP_ARRAYS:
            if key not in group:
                raise RecordingError(f"{where}, field {key!r}: missing")
            arrays[key] = group[key][()]
        attrs = group.attrs
        meta = _read_meta(attrs, where)
        if meta.episode_id != episode_id:
            raise RecordingError(
                f"{where}, attribute 'episode_id': expected {episode_id} (the group name), "
                f"found {meta.episode_id}"
            )
        state = group["state"][()] if "state" in group else None
        frames: dict[str, np.ndarray] = {}
        if images and "images" in group:
            for camera, dataset in group["images"].items():
                if not isinstance(dataset, h5py.Dataset):
                    raise RecordingError(f"{where}, field 'images/{camera}': not an array")
                frames[camera] = dataset[()]
        sim_qpos = sim_qvel = None
        model_xml = None
        if sim and "sim" in group:
            sim_group = group["sim"]
            sim_qpos = sim_group["qpos"][()] if "qpos" in sim_group else None
            sim_qvel = sim_group["qvel"][()] if "qvel" in sim_group else None
            if "model_xml" in sim_group:
                model_xml = _text(sim_group["model_xml"][()])
        final_q = final_grip = final_objects = final_state = None
        if "final" in group:
            final = group["final"]
            for key in ("joint_positions", "gripper_qpos"):
                if key not in final:
                    raise RecordingError(f"{where}, field 'final/{key}': missing")
            final_q, final_grip = final["joint_positions"][()], final["gripper_qpos"][()]
            if "object_state" in final:
                final_objects = final["object_state"][()]
            if "state" in final:
                final_state = final["state"][()]
        return Episode(
            meta=meta,
            images=frames,
            sim_qpos=sim_qpos,
            sim_qvel=sim_qvel,
            sim_model_xml=model_xml,
            final_joint_positions=final_q,
            final_gripper_qpos=final_grip,
            final_object_state=final_objects,
            final_state=final_state,
            source=str(path),
            state=state,
            **arrays,
        )
    except (OSError, KeyError, RuntimeError) as exc:
        raise RecordingError(f"{where}: corrupt data ({exc})") from None


def _read_meta(attrs: Any, where: str) -> EpisodeMeta:
    try:
        return EpisodeMeta(
            robot=_text(_attr(attrs, "robot", where)),
            task=_text(_attr(attrs, "task", where)),
            session=int(_attr(attrs, "session", where)),
            episode_id=int(_attr(attrs, "episode_id", where)),
            joint_names=tuple(_text(n) for n in _attr(attrs, "joint_names", where)),
            control_hz=float(_attr(attrs, "control_hz", where)),
            instruction=_text(_attr(attrs, "instruction", where)),
            seed=int(_attr(attrs, "seed", where)),
            success=bool(_attr(attrs, "success", where)),
            terminated=bool(_attr(attrs, "terminated", where)),
            expert=_text(_attr(attrs, "expert", where)),
            xembody_version=_text(_attr(attrs, "xembody_version", where)),
            # recordings written before the start mode existed used robosuite's joints
            start=_text(attrs["start"]) if "start" in attrs else "native",
        )
    except RecordingError as exc:
        if str(exc).startswith(where):
            raise
        raise RecordingError(f"{where}, attributes: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise RecordingError(f"{where}, attributes: invalid value ({exc})") from None


__all__ = [
    "FORMAT_VERSION",
    "START_MODES",
    "Episode",
    "EpisodeMeta",
    "RecordingHeader",
    "RecordingWriter",
    "episode_key",
    "executed_episode",
    "expect_finite",
    "float_field",
    "image_fields",
    "list_recordings",
    "read_episode",
    "read_header",
    "read_recording",
    "recording_path",
    "session_key",
]
