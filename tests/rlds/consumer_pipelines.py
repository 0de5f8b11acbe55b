"""Manual check (not collected by pytest): Octo's and OpenVLA's own data pipelines on xdemo builds.

Needs checkouts of the public sources (unmodified) of Octo, dlimp and OpenVLA; none of them is on
PyPI with this stack, so they are put on ``sys.path``. Modules their data code imports but never
calls here are stubbed: ``huggingface_hub`` (Octo's task augmentation), the torch-model package
``__init__`` files of ``prismatic``, and ``tensorflow_graphics`` (OpenVLA's DROID transforms)::

    python tests/rlds/consumer_pipelines.py --octo OCTO --dlimp DLIMP --openvla OPENVLA \\
        --data-dir TFDS_WITH_CAMERAS --lowdim-data-dir TFDS_WITHOUT_CAMERAS

Each ``--*-data-dir`` holds ``xdemo/all`` (and optionally ``xdemo/panda``) built by
``xembody build``. docs/consumers.md has the results.
"""

from __future__ import annotations

import argparse
import sys
import types
from pathlib import Path

import numpy as np


def _stub(name: str, path: str | None = None, **attrs: object) -> None:
    module = types.ModuleType(name)
    if path is not None:
        module.__path__ = [path]
    for key, value in attrs.items():
        setattr(module, key, value)
    sys.modules[name] = module


def octo(data_dir: str, config: str) -> None:
    import dlimp as dl
    import tensorflow_datasets as tfds
    from octo.data.dataset import make_dataset_from_rlds, make_single_dataset

    from xembody.rlds.oxe import octo_dataset_kwargs

    kwargs = octo_dataset_kwargs(config, data_dir)
    print(f"== Octo, xdemo/{config} in {data_dir}: image_obs_keys={kwargs['image_obs_keys']}")
    ds, stats = make_dataset_from_rlds(**kwargs, train=True, shuffle=False)
    trajs = list(ds.iterator())
    grip = np.concatenate([t["action"][:, 6] for t in trajs])
    proprio = trajs[0]["observation"]["proprio"]
    print(
        f"  train trajectories {len(trajs)} (statistics file: {int(stats['num_trajectories'])}); "
        f"normalized gripper values {sorted(set(np.round(grip, 3).tolist()))}; proprio "
        f"{proprio.shape[1:]} {proprio.dtype}"
    )
    builder = tfds.builder(f"xdemo/{config}", data_dir=data_dir)
    full = dl.DLataset.from_rlds(builder, split="all", shuffle=False)
    ids = [t["traj_metadata"]["episode_metadata"]["episode_id"][0] for t in full.iterator()]
    print(f"  split='all' (Octo's statistics split): {len(ids)} trajectories, {len(set(ids))} ids")
    frames = make_single_dataset(
        kwargs,
        train=True,
        traj_transform_kwargs={"window_size": 2, "action_horizon": 4},
        frame_transform_kwargs={"resize_size": {"primary": (64, 64), "wrist": (64, 64)}},
    )
    pads: dict[str, set[bool]] = {}
    for i, frame in enumerate(frames.flatten().iterator()):
        for key, value in frame["observation"]["pad_mask_dict"].items():
            pads.setdefault(key, set()).update(np.unique(value).tolist())
        if i >= 200:
            break
    print(
        f"  make_single_dataset: pad_mask_dict values { ({k: sorted(v) for k, v in pads.items()}) }"
    )


def octo_joint_proprio(data_dir: str) -> None:
    from octo.data.dataset import make_dataset_from_rlds

    from xembody.rlds.oxe import octo_dataset_kwargs

    kwargs = octo_dataset_kwargs("all", data_dir)
    for key in ("standardize_fn", "dataset_statistics"):
        kwargs.pop(key)
    kwargs["proprio_obs_key"] = "joint_state"  # 1.0.0: "Cast string to float is not supported"
    ds, stats = make_dataset_from_rlds(
        **kwargs, train=True, shuffle=False, force_recompute_dataset_statistics=True
    )
    proprio = next(ds.iterator())["observation"]["proprio"]
    print(
        f"== Octo, proprio_obs_key='joint_state': {proprio.dtype} {proprio.shape[1:]}; "
        f"Octo's own statistics over split='all': {stats['num_trajectories']} trajectories"
    )


def octo_registry(data_dir: str) -> None:
    """The entry added to Octo's OXE registry, through its own make_oxe_dataset_kwargs."""
    from octo.data.dataset import make_dataset_from_rlds
    from octo.data.oxe import make_oxe_dataset_kwargs
    from octo.data.oxe.oxe_dataset_configs import (
        OXE_DATASET_CONFIGS,
        ActionEncoding,
        ProprioEncoding,
    )
    from octo.data.oxe.oxe_standardization_transforms import OXE_STANDARDIZATION_TRANSFORMS

    from xembody.rlds.oxe import OXE_DATASET_CONFIG, standardize

    entry = dict(OXE_DATASET_CONFIG)
    entry["proprio_encoding"] = ProprioEncoding(entry["proprio_encoding"])
    entry["action_encoding"] = ActionEncoding(entry["action_encoding"])
    OXE_DATASET_CONFIGS["xdemo/all"] = entry
    OXE_STANDARDIZATION_TRANSFORMS["xdemo/all"] = standardize
    kwargs = make_oxe_dataset_kwargs(
        "xdemo/all", data_dir, load_camera_views=("primary", "wrist"), load_proprio=True
    )
    kwargs["dataset_statistics"] = f"{data_dir}/xdemo/all/2.0.0/dataset_statistics.json"
    ds, stats = make_dataset_from_rlds(**kwargs, train=True, shuffle=False)
    traj = next(ds.iterator())
    print(
        f"== Octo OXE registry route: {int(stats['num_trajectories'])} train trajectories in "
        f"the statistics; mask {stats['action']['mask'].tolist()}; proprio "
        f"{traj['observation']['proprio'].shape[1:]}"
    )


def openvla_registry(data_dir: str) -> None:
    """The entry added to OpenVLA's OXE registry, through its own make_oxe_dataset_kwargs."""
    from prismatic.vla.datasets.rlds.dataset import make_dataset_from_rlds
    from prismatic.vla.datasets.rlds.oxe.configs import (
        OXE_DATASET_CONFIGS,
        ActionEncoding,
        StateEncoding,
    )
    from prismatic.vla.datasets.rlds.oxe.materialize import make_oxe_dataset_kwargs
    from prismatic.vla.datasets.rlds.oxe.transforms import OXE_STANDARDIZATION_TRANSFORMS

    from xembody.rlds.oxe import OPENVLA_OXE_DATASET_CONFIG, standardize

    entry = dict(OPENVLA_OXE_DATASET_CONFIG)
    entry["state_encoding"] = StateEncoding(entry["state_encoding"])
    entry["action_encoding"] = ActionEncoding(entry["action_encoding"])
    OXE_DATASET_CONFIGS["xdemo/all"] = entry
    OXE_STANDARDIZATION_TRANSFORMS["xdemo/all"] = standardize
    kwargs = make_oxe_dataset_kwargs("xdemo/all", Path(data_dir))
    kwargs["dataset_statistics"] = f"{data_dir}/xdemo/all/2.0.0/dataset_statistics.json"
    ds, stats = make_dataset_from_rlds(**kwargs, train=True, shuffle=False)
    traj = next(ds.iterator())
    print(
        f"== OpenVLA OXE registry route: {int(stats['num_trajectories'])} train trajectories; "
        f"proprio {traj['observation']['proprio'].shape[1:]}; image keys "
        f"{sorted(k for k in traj['observation'] if k.startswith('image_'))}"
    )


def openvla(data_dir: str) -> None:
    from prismatic.vla.datasets.rlds.dataset import make_single_dataset
    from prismatic.vla.datasets.rlds.utils.data_utils import NormalizationType

    from xembody.rlds.oxe import openvla_dataset_kwargs

    kwargs = openvla_dataset_kwargs("all", data_dir)
    kwargs["image_obs_keys"] = {"primary": kwargs["image_obs_keys"]["primary"]}
    kwargs["action_proprio_normalization_type"] = NormalizationType.BOUNDS_Q99
    dataset, n, stats = make_single_dataset(
        kwargs,
        train=True,
        traj_transform_kwargs={"window_size": 1, "future_action_window_size": 0},
        frame_transform_kwargs={"resize_size": (224, 224)},
    )
    trajs = list(dataset.iterator())
    motion = np.concatenate([t["action"][..., :6].reshape(-1, 6) for t in trajs])
    grip = np.concatenate([t["action"][..., 6].ravel() for t in trajs])
    obs = trajs[0]["observation"]
    print(
        f"== OpenVLA, xdemo/all: {n} train trajectories; image {obs['image_primary'].shape[1:]}, "
        f"proprio {obs['proprio'].shape[1:]} {obs['proprio'].dtype}; BOUNDS_Q99 motion in "
        f"[{motion.min():.3f}, {motion.max():.3f}], gripper values "
        f"{sorted(set(np.round(grip, 3).tolist()))}; mask {stats['action']['mask'].tolist()}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("octo", "dlimp", "openvla", "data-dir", "lowdim-data-dir"):
        parser.add_argument(f"--{name}", required=True)
    args = parser.parse_args()
    sys.path[:0] = [args.octo, args.dlimp, args.openvla]
    _stub("huggingface_hub", hf_hub_download=None)
    prismatic = Path(args.openvla) / "prismatic"
    for name, sub in (
        ("prismatic", ""),
        ("prismatic.vla", "vla"),
        ("prismatic.vla.datasets", "vla/datasets"),
    ):
        _stub(name, str(prismatic / sub))
    for name in ("tensorflow_graphics", "tensorflow_graphics.geometry"):
        _stub(name, None)
    _stub("tensorflow_graphics.geometry.transformation")
    configs = ["all"] + (["panda"] if (Path(args.data_dir) / "xdemo" / "panda").is_dir() else [])
    for config in configs:
        octo(args.data_dir, config)
    octo(args.lowdim_data_dir, "all")
    octo_joint_proprio(args.data_dir)
    octo_registry(args.data_dir)
    openvla(args.data_dir)
    openvla_registry(args.data_dir)


if __name__ == "__main__":
    main()
