"""Load ``xembody export lerobot`` directories with lerobot's own dataset classes.

Run with the Python of a venv that has ``lerobot`` (0.4.4 checked; not xembody's venv, see
docs/consumers.md), called by ``tools/lerobot_train_check.sh``::

    HF_HUB_OFFLINE=1 LEROBOT_VENV/bin/python tools/lerobot_dataset_check.py EXPORTS NAME [NAME ...]

``EXPORTS/<NAME>`` are default exports (``--split train``). For each: ``LeRobotDatasetMetadata``
and ``LeRobotDataset`` of the whole directory with ACT-style ``delta_timestamps``; checks that it
holds exactly the train episodes of ``meta/xembody.json`` (``info.json`` ``splits`` = ``train``),
the item keys and shapes against ``meta/info.json``, that ``action_is_pad`` is true exactly past
the episode end, that the last frame is ``next.done``, counts the zero-motion targets over every
item's action chunk where ``action_is_pad`` is false (must be 0: every frame an executed motion,
export format 3, no terminal sidecar), that ``meta/stats.json`` has every numeric and image
feature and no bool one, and that no ``observation.*`` feature is bool. Then one
``MultiLeRobotDataset`` over all NAMEs (lerobot keeps the keys common to all of them). Prints one
line per dataset; exits 1 on the first failed check.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def check(root: Path, name: str) -> None:
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    info = json.loads((root / "meta/info.json").read_text())
    xmeta = json.loads((root / "meta/xembody.json").read_text())
    splits = xmeta["splits"]
    assert xmeta["split"] == "train" and list(splits) == ["train"], f"{name}: not a train export"
    assert xmeta["export_format"] == 3, f"{name}: export format {xmeta['export_format']}"
    assert info["splits"] == {"train": f"0:{len(splits['train'])}"}, f"{name}: {info['splits']}"
    meta = LeRobotDatasetMetadata(name, root=root)
    features = info["features"]
    for key, spec in features.items():
        numeric = spec["dtype"] in ("float32", "float64", "int64", "image", "video")
        assert (key in meta.stats) == numeric, f"{name}: stats of {key} ({spec['dtype']})"
        if key.startswith("observation."):
            assert spec["dtype"] != "bool", f"{name}: bool policy input {key}"
    horizon = 10
    delta = {"action": [i / meta.fps for i in range(horizon)]}
    train = LeRobotDataset(name, root=root, delta_timestamps=delta)  # what lerobot-train reads
    assert train.num_episodes == len(splits["train"]), f"{name}: train episodes"
    # the last frame of the first train episode: its action chunk runs past the episode end
    episodes = meta.episodes
    first = splits["train"][0]
    end = int(episodes[first]["dataset_to_index"])
    start = int(episodes[first]["dataset_from_index"])
    item = train[end - start - 1]
    assert int(item["episode_index"]) == first, f"{name}: item episode {item['episode_index']}"
    pad = item["action_is_pad"]
    assert pad.tolist() == [False] + [True] * (horizon - 1), f"{name}: action_is_pad {pad}"
    assert bool(item["next.done"]), f"{name}: the last frame is not next.done"
    assert bool((item["action"][0, :6] != 0).any()), f"{name}: zero-motion action on the last frame"
    assert "is_action_pad" not in features, f"{name}: is_action_pad (an export before format 2)"
    assert not (root / "meta/xembody_terminal.parquet").exists(), f"{name}: terminal sidecar"
    placeholders, targets = _zero_motion_targets(train)
    assert placeholders == 0, f"{name}: {placeholders} zero-motion targets in the action chunks"
    for key, spec in features.items():
        if key == "action" or key not in item or spec["dtype"] in ("string",):
            continue
        value = item[key]
        if spec["dtype"] in ("image", "video"):
            assert tuple(value.shape) == (3, spec["shape"][0], spec["shape"][1]), key
            assert value.dtype == torch.float32 and 0.0 <= float(value.min()) <= 1.0, key
        elif spec["shape"] != [1]:
            assert tuple(value.shape) == tuple(spec["shape"]), f"{name}: {key} {value.shape}"
    from lerobot.datasets.utils import dataset_to_policy_features

    kinds: dict[str, list[str]] = {}
    for key, feature in dataset_to_policy_features(meta.features).items():
        kinds.setdefault(feature.type.name, []).append(key)
    assert kinds.get("VISUAL") or kinds.get("ENV"), f"{name}: no VISUAL or ENV input for ACT"
    cameras = ", ".join(meta.camera_keys) or "none"
    print(
        f"{name}: LeRobotDataset ok: {meta.total_episodes} episodes, {meta.total_frames} frames, "
        f"{meta.fps} fps, train {train.num_episodes} episodes / {train.num_frames} frames, "
        f"cameras: {cameras}, {len(meta.stats)} stats features; action chunks of {horizon}: "
        f"{targets} unpadded targets, {placeholders} zero-motion (placeholder) targets"
    )
    print(f"  policy features: {' '.join(f'{k}={v}' for k, v in sorted(kinds.items()))}")


def _zero_motion_targets(dataset: Any) -> tuple[int, int]:
    """``(zero-motion, all)`` action-chunk entries of ``dataset`` that are training targets
    (``action_is_pad`` false): what ACT's and Diffusion's losses see."""
    zero = total = 0
    for i in range(len(dataset)):
        item = dataset[i]
        keep = ~item["action_is_pad"]
        motion = item["action"][keep][:, :6]
        total += int(keep.sum())
        zero += int((motion.abs().max(dim=1).values == 0).sum())
    return zero, total


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    exports, names = Path(argv[0]), argv[1:]
    for name in names:
        check(exports / name, name)
    from lerobot.datasets.lerobot_dataset import MultiLeRobotDataset

    multi = MultiLeRobotDataset(names, root=exports)
    item = multi[len(multi) - 1]
    print(
        f"MultiLeRobotDataset ok: {len(names)} datasets, {multi.num_episodes} episodes, "
        f"{multi.num_frames} frames, common keys {len(item) - 1}, "
        f"dataset_index of the last frame {int(item['dataset_index'])}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
