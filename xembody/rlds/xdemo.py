"""The TFDS builder ``xdemo``: one config per registered embodiment, plus the pooled ``all``.

Configs are generated from the registry in force whenever TFDS asks for them
(:func:`xembody.robots.load_registry`, built-ins plus ``$XEMBODY_REGISTRY``), not once at import:
a robot registered later in the same process has its config; every config's features come from
:func:`xembody.rlds.features.feature_spec`.
The raw recordings are read from, in order: the ``raw_dir`` argument, ``$XEMBODY_RAW_DIR``, or the
TFDS manual dir (``tfds build xembody/rlds/datasets/xdemo --config panda --manual_dir
data/raw``, see :mod:`xembody.rlds.datasets.xdemo.xdemo_dataset_builder`). Image size: the
``image_size`` argument, ``$XEMBODY_IMAGE_SIZE``, the size of an already prepared version, the
third-person camera size of the first recording of each embodiment under ``raw_dir`` /
``$XEMBODY_RAW_DIR``, else 128 (the manual dir is not known yet when TFDS asks for the features).
Cameras: a build whose recordings have no camera frames has no image feature (found the same way;
``image_size=0`` / ``$XEMBODY_IMAGE_SIZE=0`` says so explicitly); ``wrist_image`` only where a
recording has an eye-in-hand camera. A build whose features disagree with its recordings fails.

Splits: train / val / test only, so ``split="all"`` holds each episode once; ``mini`` (a slice of
train) and ``test_<robot>`` (test filtered by embodiment) are views
(``DatasetInfo.metadata["split_views"]``, :mod:`xembody.rlds.splits`), computed from the stored
train order, which is read back from the written files.

Beside the TFDS files each version directory gets ``dataset_statistics.json`` (the Octo/OpenVLA
layout) and ``xembody_statistics.json`` (per embodiment and pooled), both over the train split
(:mod:`xembody.rlds.statistics`), ``quarantine.json`` (episodes left out, with reasons) and
``DATASET_CARD.md`` and ``embodiment.json`` (the machine-readable embodiment card,
:mod:`xembody.normalize.card`); the statistics, action bounds, conventions and quarantine summary are also
in ``DatasetInfo.metadata``.

This module imports TensorFlow Datasets at import time; ``xembody.rlds`` does not import it eagerly.
"""

from __future__ import annotations

import functools
import json
import logging
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import tensorflow_datasets as tfds

from xembody._atomic import atomic_write_text
from xembody.errors import DatasetError
from xembody.rlds.convert import make_example
from xembody.rlds.features import CAMERAS, FeatureLayout, feature_spec, tfds_features
from xembody.rlds.plan import BuildPlan, make_plan, no_episodes_error
from xembody.rlds.splits import split_views
from xembody.rlds.statistics import CONSUMER_FILE, XEMBODY_FILE
from xembody.rlds.version import XDEMO_VERSION
from xembody.robots.registry import Registry, load_registry

POOLED_CONFIG = "all"
RAW_DIR_ENV = "XEMBODY_RAW_DIR"
IMAGE_SIZE_ENV = "XEMBODY_IMAGE_SIZE"
DEFAULT_IMAGE_SIZE = 128
STATISTICS_FILE = CONSUMER_FILE
XEMBODY_STATISTICS_FILE = XEMBODY_FILE
QUARANTINE_FILE = "quarantine.json"
CARD_FILE = "DATASET_CARD.md"

MANUAL_INSTRUCTIONS = """\
Put native xembody recordings in the manual dir, one HDF5 file per session:
<manual_dir>/<robot>/<task>/session_<k>.h5 (as written by `xembody collect`), or set
$XEMBODY_RAW_DIR to that directory.
"""


RELEASE_NOTE_3 = (
    "Breaking. Every stored action is the motion executed from its observation: the last step's "
    "is the motion to the pose its action reached (episode_metadata/final_state, "
    "final_joint_state), not zero motion. Recordings without that pose store their first T-1 "
    "steps (observation T-1 is the final pose; its reward is added to step T-2's)."
)

RELEASE_NOTE_2 = (
    "Breaking. (a) State quaternion sign: q . q_ref >= 0 with q_ref = [1, 0, 0, 0] xyzw (gripper "
    "down, 180 deg about canonical x) instead of qw >= 0, so the stored quaternion no longer "
    "flips sign at the working pose. (b) Start pose: episode_metadata/start records how the "
    "robot was placed at reset ('canonical' = IK to the task's start TCP pose, 'native' = "
    "robosuite's joints). (c) Consumers: split 'all' holds each episode once (mini and "
    "test_<robot> are views: a train slice and a filter of test, see metadata split_views); "
    "dataset_statistics.json "
    "is in the Octo/OpenVLA layout (action/proprio, mask = dims to normalize), xembody's "
    "per-embodiment statistics moved to xembody_statistics.json (commanded_mask); every step "
    "feature is float32 or an image (joint_state, raw_action, object_state, timestamp were "
    "float64 bytes; raw_action and object_state are zero-padded to 16 and 28 columns); a build "
    "without cameras has no image features."
)


class XdemoConfig(tfds.core.BuilderConfig):
    """A builder config: which embodiments it holds and the joint-state width."""

    def __init__(
        self, *, embodiments: tuple[str, ...], joint_dim: int, pooled: bool, **kwargs: Any
    ) -> None:
        super().__init__(**kwargs)
        self.embodiments = embodiments
        self.joint_dim = joint_dim
        self.pooled = pooled


def make_configs(registry: Registry | None = None) -> list[XdemoConfig]:
    """One config per embodiment of ``registry`` (default: the registry in force) and ``all``.

    The same robots (names and DoF) give the same config objects, as TFDS requires of a
    builder's configs.
    """
    registry = load_registry() if registry is None else registry
    return list(_configs_for(tuple((name, config.dof) for name, config in registry.items())))


@functools.cache
def _configs_for(robots: tuple[tuple[str, int], ...]) -> tuple[XdemoConfig, ...]:
    """The configs of ``robots`` ((name, dof) in registry order)."""
    max_dof = max((dof for _, dof in robots), default=1)
    configs = [
        XdemoConfig(
            name=name,
            version=XDEMO_VERSION,
            description=f"{name} demonstrations ({dof}-DoF), common 8-D state and 7-D action",
            embodiments=(name,),
            joint_dim=dof,
            pooled=False,
        )
        for name, dof in robots
    ]
    configs.append(
        XdemoConfig(
            name=POOLED_CONFIG,
            version=XDEMO_VERSION,
            description="all embodiments pooled in one schema (joint_state padded to "
            f"{max_dof} with joint_state_mask)",
            embodiments=tuple(name for name, _ in robots),
            joint_dim=max_dof,
            pooled=True,
        )
    )
    return tuple(configs)


def _probe_cameras(raw_dir: str | None, embodiments: tuple[str, ...]) -> CameraProbe | None:
    """Cameras of the first recording of each embodiment under ``raw_dir`` (None: none found)."""
    if not raw_dir or not Path(raw_dir).is_dir():
        return None
    import h5py

    from xembody.collect.recording import list_recordings
    from xembody.rlds.convert import third_person_camera, wrist_camera

    size: tuple[int, int] | None = None
    seen = False
    wrist = False
    recordings = list_recordings(raw_dir)
    for robot in embodiments:
        for path in (p for p in recordings if p.parent.parent.name == robot):
            try:
                with h5py.File(path, "r") as f:
                    names = [n for n in f if n.startswith("episode_")]
                    if not names:
                        continue
                    images = f[names[0]].get("images", {})
                    seen = True
                    camera = third_person_camera(images)
                    if camera is not None and size is None:
                        shape = images[camera].shape
                        size = (int(shape[1]), int(shape[2]))
                    wrist = wrist or wrist_camera(images) is not None
                    break
            except (OSError, KeyError):
                continue
    if not seen:
        return None
    return CameraProbe(size, wrist)


class CameraProbe:
    """What the recordings say about cameras: third-person (H, W) or None, and a wrist camera."""

    def __init__(self, size: tuple[int, int] | None, wrist: bool) -> None:
        self.size = size
        self.wrist = wrist


class Xdemo(tfds.core.GeneratorBasedBuilder):
    """xembody demonstrations in RLDS form (see the module docstring)."""

    VERSION = tfds.core.Version(XDEMO_VERSION)
    RELEASE_NOTES: ClassVar[dict[str, str]] = {
        "1.0.0": "First release: 8-D TCP state, scaled 7-D SE(3) delta action.",
        "2.0.0": RELEASE_NOTE_2,
        XDEMO_VERSION: RELEASE_NOTE_3,
    }
    DEFAULT_CONFIG_NAME = POOLED_CONFIG
    MANUAL_DOWNLOAD_INSTRUCTIONS = MANUAL_INSTRUCTIONS

    @tfds.core.utils.classproperty
    @classmethod
    def BUILDER_CONFIGS(cls) -> list[XdemoConfig]:
        """The configs of the registry in force when TFDS asks (:func:`make_configs`)."""
        return make_configs()

    @tfds.core.utils.classproperty
    @classmethod
    def builder_configs(cls) -> dict[str, XdemoConfig]:
        # TFDS memoizes its own per class, which would freeze the registry of the first call.
        return {config.name: config for config in cls.BUILDER_CONFIGS}

    @tfds.core.utils.classproperty
    @classmethod
    def code_path(cls) -> Any:
        # TFDS's default probes `importlib_resources`, which is not installed (and not needed).
        from etils import epath

        return epath.Path(__file__)

    def __init__(
        self,
        *,
        raw_dir: str | os.PathLike[str] | None = None,
        image_size: int | tuple[int, int] | None = None,
        beam: bool = False,
        workers: int = 1,
        progress: bool = False,
        quiet: bool = False,
        **kwargs: Any,
    ) -> None:
        self._raw_dir = str(raw_dir) if raw_dir else os.environ.get(RAW_DIR_ENV) or None
        if isinstance(image_size, int):
            image_size = (image_size, image_size)
        env_size = os.environ.get(IMAGE_SIZE_ENV)
        if image_size is None and env_size:
            try:
                image_size = (int(env_size), int(env_size))
            except ValueError:
                raise DatasetError(
                    f"${IMAGE_SIZE_ENV}: expected an integer, found {env_size!r}"
                ) from None
        self._image_size = image_size
        self._layout: FeatureLayout | None = None
        self._beam = bool(beam)
        self._workers = int(workers)
        self._progress = bool(progress)
        self._quiet = bool(quiet)
        self._plan: BuildPlan | None = None
        self.views: dict[str, dict[str, str]] = {}  # split_views, set after writing
        self._bar: Any = None
        self._marker_dir: str | None = None
        super().__init__(**kwargs)

    @property
    def xdemo_config(self) -> XdemoConfig:
        config = self.builder_config
        assert isinstance(config, XdemoConfig)  # set by BUILDER_CONFIGS
        return config

    def _resolve_image_size(self) -> tuple[int, int]:
        """(H, W) of the cameras ((0, 0) without cameras), fixed at the first call (``_info``)."""
        layout = self._resolve_layout()
        return layout.image_size

    def _resolve_layout(self) -> FeatureLayout:
        """The feature layout, fixed at the first call (``_info``) for this builder."""
        if self._layout is None:
            config = self.xdemo_config
            size, cameras = self._find_cameras()
            self._layout = feature_spec(
                config.joint_dim, size, pooled=config.pooled, cameras=cameras
            )
        return self._layout

    def _find_cameras(self) -> tuple[tuple[int, int] | None, tuple[str, ...]]:
        if self._image_size is not None and min(self._image_size) == 0:
            return None, ()
        prepared = Path(str(self.data_path)) / "features.json"
        if prepared.exists():
            features = json.loads(prepared.read_text(encoding="utf-8"))
            cameras = _find_cameras_in_features(features)
            shape = _find_image_shape(features)
            if self._image_size is None:
                return (shape if cameras else None), cameras
            return self._image_size, cameras or CAMERAS
        probe = _probe_cameras(self._raw_dir, self.xdemo_config.embodiments)
        if probe is not None:
            if probe.size is None:
                return None, ()
            cameras = CAMERAS if probe.wrist else ("image",)
            return self._image_size or probe.size, cameras
        return self._image_size or (DEFAULT_IMAGE_SIZE, DEFAULT_IMAGE_SIZE), CAMERAS

    def _info(self) -> tfds.core.DatasetInfo:
        from xembody.rlds.card import DESCRIPTION

        return tfds.core.DatasetInfo(
            builder=self,
            description=DESCRIPTION,
            features=tfds_features(self._resolve_layout()),
            homepage="https://github.com/xembody/xembody",
            metadata=tfds.core.MetadataDict(),
        )

    def _raw_root(self, dl_manager: Any) -> str:
        if self._raw_dir:
            return self._raw_dir
        try:
            return os.fspath(dl_manager.manual_dir)
        except (AssertionError, ValueError) as exc:
            raise DatasetError(
                f"no raw recordings: pass raw_dir, set ${RAW_DIR_ENV} or --manual_dir "
                f"({' '.join(str(exc).split())})"
            ) from None

    def _split_generators(self, dl_manager: Any) -> dict[str, Any]:
        from xembody.rlds.metadata import dataset_metadata

        config = self.xdemo_config
        registry = load_registry()
        missing = [n for n in config.embodiments if n not in registry]
        if missing:
            raise DatasetError(
                f"config {config.name!r}: embodiments {missing} are no longer in the registry"
            )
        raw = self._raw_root(dl_manager)
        self._raw_dir = raw
        plan = make_plan(
            raw,
            {n: registry[n] for n in config.embodiments},
            workers=self._workers,
            progress=self._progress,
        )
        self._plan = plan
        if not plan.splits:
            raise no_episodes_error(plan, config.name, raw)
        _check_cameras(plan, self._resolve_layout(), config.name)
        layout = self._resolve_layout()
        self.info.metadata.update(
            dataset_metadata(plan, config.name, layout.image_size, layout.cameras, config.pooled)
        )
        splits = dict(plan.splits)
        if self._progress:
            from xembody.rlds.progress import episode_bar

            self._bar = episode_bar(sum(len(k) for k in splits.values()), f"xdemo/{config.name}")
        return {name: self._generate_examples(keys, name) for name, keys in splits.items()}

    def _generate_examples(self, keys: tuple[str, ...], split: str = "") -> Any:  # type: ignore[override]
        plan = self._plan
        if plan is None:  # pragma: no cover - TFDS calls _split_generators first
            raise DatasetError("xdemo: _generate_examples called before _split_generators")
        config = self.xdemo_config
        registry = load_registry()
        jobs = [
            (
                key,
                plan.episodes[key].file_path,
                plan.episodes[key].episode_id,
                registry[plan.episodes[key].embodiment],
                plan.episodes[key].numeric,
            )
            for key in keys
        ]
        # PNG made here (or in the workers) at a fast zlib level; TFDS stores the bytes as they are
        layout = self._resolve_layout()
        options = (layout.image_size, config.joint_dim, config.pooled, True, layout.cameras)
        if self._beam:
            beam = import_beam()
            return (
                beam.Create(jobs)
                | beam.Reshuffle()  # spread the episodes over the workers
                | beam.Map(beam_example, options, self._marker_dir, split)
            )
        if self._workers > 1 and len(jobs) > 1:
            examples = _parallel_examples(jobs, options, self._workers)
        else:
            examples = (make_example(job, options) for job in jobs)
        return _counted(examples, self._bar)

    def _stored_order(self, plan: BuildPlan) -> dict[str, list[tuple[str, str, str]]]:
        """Per split, ``(embodiment, task, episode key)`` in the order TFDS wrote the examples."""
        import tensorflow as tf

        spec = {"episode_metadata/episode_id": tf.io.FixedLenFeature([], tf.string)}
        out: dict[str, list[tuple[str, str, str]]] = {}
        for name, split in self.info.splits.items():
            files = [os.fspath(p) for p in split.filepaths]
            keys = []
            for record in tf.data.TFRecordDataset(files):
                parsed = tf.io.parse_single_example(record, spec)
                keys.append(parsed["episode_metadata/episode_id"].numpy().decode("utf-8"))
            out[name] = [(plan.episodes[k].embodiment, plan.episodes[k].task, k) for k in keys]
        return out

    def _log_download_bytes(self) -> None:
        if not self._quiet:
            super()._log_download_bytes()

    def _log_download_done(self) -> None:
        if not self._quiet:
            super()._log_download_done()

    def _download_and_prepare(self, dl_manager: Any, download_config: Any) -> None:  # type: ignore[override]
        from xembody.rlds.progress import MarkerCounter

        if download_config.beam_options is not None or download_config.beam_runner is not None:
            self._beam = True  # e.g. `tfds build --beam_pipeline_options=...`
        counter = None
        if self._beam and self._progress and _is_local_runner(download_config.beam_options):
            counter = MarkerCounter()  # Beam workers touch one file per finished episode
            self._marker_dir = counter.directory
        try:
            if counter is not None:
                counter.start(lambda: self._bar)
            super()._download_and_prepare(dl_manager, download_config)
        finally:
            if counter is not None:
                counter.stop()
                self._marker_dir = None
            if self._bar is not None:
                self._bar.close()
                self._bar = None
        from xembody.rlds.card import dataset_card

        plan = self._plan
        if plan is None:
            return
        target = Path(str(self.data_path))
        target.mkdir(parents=True, exist_ok=True)
        if plan.statistics is not None:
            from xembody.rlds.statistics import consumer_statistics, write_statistics

            train = [plan.episodes[k].numeric for k in plan.splits.get("train", ())]
            consumer = consumer_statistics((n.action, n.state) for n in train)
            write_statistics(target, consumer, plan.statistics)
        quarantine = {
            "config": self.xdemo_config.name,
            "num_quarantined": len(plan.quarantine),
            "episodes": [q.to_dict() for q in plan.quarantine],
        }
        atomic_write_text(target / QUARANTINE_FILE, json.dumps(quarantine, indent=2) + "\n")
        split_sizes = {name: int(split.num_examples) for name, split in self.info.splits.items()}
        views = split_views(self._stored_order(plan), self.xdemo_config.pooled)
        self.info.metadata["split_views"] = views  # TFDS writes metadata.json after this method
        self.views = views
        layout = self._resolve_layout()
        from xembody.normalize.card import CARD_FILE as EMBODIMENT_FILE
        from xembody.normalize.card import write_card, xdemo_card

        config = self.xdemo_config
        registry = load_registry()
        present = {ep.embodiment for ep in plan.episodes.values()}
        write_card(
            xdemo_card(
                [registry[name] for name in config.embodiments if name in present],
                f"xdemo/{config.name}",
                cameras=layout.cameras,
                pooled=config.pooled,
            ),
            target / EMBODIMENT_FILE,
        )
        atomic_write_text(
            target / CARD_FILE,
            dataset_card(
                plan,
                self.xdemo_config.name,
                layout.image_size,
                split_sizes,
                cameras=layout.cameras,
                views=views,
            ),
        )


def _parallel_examples(
    jobs: list[tuple[Any, ...]], options: tuple[Any, ...], workers: int
) -> Iterator[tuple[str, dict[str, Any]]]:
    """Examples made (pixels read, resized, PNG-encoded) by ``workers`` spawned processes."""
    import functools

    from xembody._threads import worker_pool

    with worker_pool(workers) as pool:  # spawned: never fork a process that runs TensorFlow
        yield from pool.map(functools.partial(make_example, options=options), jobs)


def _counted(examples: Iterator[Any], bar: Any) -> Iterator[Any]:
    for example in examples:
        yield example
        if bar is not None:
            bar.update(1)


def beam_example(
    job: tuple[Any, ...], options: tuple[Any, ...], marker_dir: str | None, split: str = ""
) -> tuple[str, dict[str, Any]]:
    """:func:`make_example` in a Beam worker; marks (split, key) done in ``marker_dir`` if given."""
    example = make_example(job, options)
    if marker_dir:
        from xembody.rlds.progress import touch_marker

        touch_marker(marker_dir, f"{split}/{job[0]}")
    return example


def _is_local_runner(beam_options: Any) -> bool:
    """Whether the Beam runner runs on this machine (DirectRunner / unset)."""
    if beam_options is None:
        return True
    runner = beam_options.get_all_options().get("runner")
    return runner in (None, "DirectRunner", "direct", "PrismRunner")


class _DropApitoolsNotice(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return "apitools not found" not in record.getMessage()


def import_beam(quiet: bool = True) -> Any:
    """``apache_beam``, or a :class:`DatasetError` saying how to install it.

    ``quiet``: drop Beam's import-time notice that the optional GCP BigQuery client is missing.
    """
    root = logging.getLogger()
    notice = _DropApitoolsNotice()
    if quiet:
        root.addFilter(notice)
    try:
        import apache_beam as beam
    except ImportError:
        raise DatasetError(
            "--beam needs Apache Beam, which is not installed; install the optional extra "
            "`pip install 'xembody[beam]'` (apache-beam==2.78.0) or build without --beam"
        ) from None
    finally:
        root.removeFilter(notice)
    return beam


def _check_cameras(plan: BuildPlan, layout: FeatureLayout, config: str) -> None:
    """A :class:`DatasetError` when the features' cameras disagree with the recordings."""
    has_image = [ep for ep in plan.episodes.values() if ep.has_image]
    has_wrist = [ep for ep in plan.episodes.values() if ep.has_wrist_image]
    fix = "pass image_size (0: no cameras) or set $XEMBODY_IMAGE_SIZE, or point raw_dir at the recordings"
    if not layout.cameras and has_image:
        raise DatasetError(
            f"config {config!r}: features have no cameras, but {has_image[0].file_path} has camera "
            f"frames ({fix})"
        )
    if "image" in layout.cameras and not has_image:
        raise DatasetError(
            f"config {config!r}: features declare cameras, but no recording has camera frames: "
            f"the dataset would hold blank images ({fix})"
        )
    if "wrist_image" not in layout.cameras and has_wrist:
        raise DatasetError(
            f"config {config!r}: features have no wrist_image, but {has_wrist[0].file_path} has "
            f"an eye-in-hand camera ({fix})"
        )


def _find_cameras_in_features(features_json: Any) -> tuple[str, ...]:
    """The camera features recorded in a prepared ``features.json``."""
    text = json.dumps(features_json)
    return tuple(c for c in CAMERAS if f'"{c}"' in text)


def _find_image_shape(features_json: Any) -> tuple[int, int] | None:
    """The ``observation/image`` (H, W) recorded in a prepared ``features.json``, if any."""
    stack = [features_json]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            image = node.get("image")
            if isinstance(image, dict) and "image" in image:
                dims = image["image"].get("shape", {}).get("dimensions")
                if dims and len(dims) == 3:
                    return int(dims[0]), int(dims[1])
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return None


__all__ = [
    "CARD_FILE",
    "POOLED_CONFIG",
    "QUARANTINE_FILE",
    "STATISTICS_FILE",
    "XDEMO_VERSION",
    "XEMBODY_STATISTICS_FILE",
    "Xdemo",
    "XdemoConfig",
    "import_beam",
    "make_configs",
]
