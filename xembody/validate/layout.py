"""Dataset layout checks: ``structure.features`` and ``structure.splits``.

``structure.features``: keys, shapes and dtypes against :mod:`xembody.rlds.features` (a TFDS
build only). ``structure.splits``: an episode / session in one split only; only train / val / test
are TFDS splits, so ``split="all"`` holds each episode once; the views ``mini`` inside train and
``test_<robot>`` = that robot's test episodes.
"""

from __future__ import annotations

from collections import defaultdict

from xembody.validate.context import Context
from xembody.validate.episodes import PRIMARY_SPLITS
from xembody.validate.report import ALL, Finding, check, examples


def expected_features(ctx: Context) -> dict[str, tuple[tuple[int | None, ...], str]]:
    """The flat feature spec the dataset should have (joint width and image size as found)."""
    from xembody.rlds.features import CAMERAS, feature_spec, tfds_features
    from xembody.validate.readers.tfds import flatten_tensor_info

    found = ctx.data.features
    joint = found.get("steps/observation/joint_state", ((1,), ""))[0]
    cameras = tuple(c for c in CAMERAS if f"steps/observation/{c}" in found)
    image = found.get(f"steps/observation/{cameras[0]}" if cameras else "", ((1, 1, 3), ""))[0]
    joint_dim = int(joint[0]) if joint and joint[0] else 1
    size = (int(image[0] or 1), int(image[1] or 1)) if len(image) == 3 else (1, 1)
    pooled = "steps/observation/joint_state_mask" in found or ctx.data.config == "all"
    layout = feature_spec(joint_dim, size, pooled=pooled, cameras=cameras)
    return flatten_tensor_info(tfds_features(layout).get_tensor_info())


@check("structure.features", "features")
def check_features(ctx: Context) -> list[Finding]:
    """``structure.features``: required keys present with the spec's shapes and dtypes."""
    expected = expected_features(ctx)
    found = ctx.data.features
    findings: list[Finding] = []
    missing = [k for k in expected if k not in found]
    wrong = [
        f"{k}: expected {expected[k][0]} {expected[k][1]}, found {found[k][0]} {found[k][1]}"
        for k in expected
        if k in found and found[k] != expected[k]
    ]
    extra = [k for k in found if k not in expected]
    if missing:
        summary = f"missing features: {', '.join(missing)}"
        findings.append(Finding("structure.features", ALL, "error", summary, missing))
    if wrong:
        findings.append(Finding("structure.features", ALL, "error", examples(wrong, 4), wrong))
    joint = found.get("steps/observation/joint_state")
    if joint is not None and joint[0]:
        width = int(joint[0][0] or 0)
        dofs = {n: c.dof for n, c in ctx.configs.items() if n in ctx.episodes}
        narrow = [f"{n} ({d} DoF)" for n, d in dofs.items() if d > width]
        if narrow:
            summary = (
                f"observation/joint_state has {width} columns, fewer than the DoF of "
                f"{', '.join(narrow)}"
            )
            findings.append(Finding("structure.features", ALL, "error", summary, width))
        elif (
            ctx.data.config != "all" and ctx.data.config in dofs and dofs[ctx.data.config] != width
        ):
            summary = (
                f"observation/joint_state has {width} columns; xdemo/{ctx.data.config} "
                f"has {dofs[ctx.data.config]} DoF"
            )
            findings.append(Finding("structure.features", ALL, "error", summary, width))
    if not findings:
        note = f"; extra: {', '.join(extra)}" if extra else ""
        summary = f"{len(expected)} features with the expected shapes and dtypes{note}"
        findings.append(Finding("structure.features", ALL, "info", summary, len(expected)))
    return findings


@check("structure.splits", "splits")
def check_splits(ctx: Context) -> list[Finding]:
    """``structure.splits``: no episode or session in two splits; subset splits consistent."""
    ids = ctx.data.split_ids
    problems: list[str] = []
    owner: dict[str, str] = {}
    session_owner: dict[str, set[str]] = defaultdict(set)
    for split in PRIMARY_SPLITS:
        for eid in ids.get(split, ()):
            if eid in owner:
                problems.append(f"episode {eid} in both {owner[eid]} and {split}")
            owner.setdefault(eid, split)
            session_owner[eid.rsplit("/", 1)[0]].add(split)
        dup = len(ids.get(split, ())) - len(set(ids.get(split, ())))
        if dup:
            problems.append(f"{split}: {dup} duplicated episode id(s)")
    copies = [s for s in ctx.data.declared_splits if s not in PRIMARY_SPLITS]
    if copies:
        problems.append(
            f"TFDS splits {', '.join(copies)} besides train/val/test: split='all' (what Octo and "
            "OpenVLA read for statistics) counts their episodes twice; make them views"
        )
    for session, splits in sorted(session_owner.items()):
        if len(splits) > 1:
            problems.append(f"session {session} split across {', '.join(sorted(splits))}")
    if "mini" in ids:
        outside = sorted(set(ids["mini"]) - set(ids.get("train", ())))
        if outside:
            problems.append(f"mini: {len(outside)} episode(s) not in train, e.g. {outside[0]}")
    test = set(ids.get("test", ()))
    for split, members in ids.items():
        if split.startswith("test_"):
            robot = split[len("test_") :]
            want = {e for e in test if e.split("/", 1)[0] == robot}
            if set(members) != want:
                problems.append(
                    f"{split}: {len(members)} episode(s), expected the {len(want)} test episodes "
                    f"of {robot}"
                )
    if problems:
        return [Finding("structure.splits", ALL, "error", examples(problems, 3), problems)]
    sizes = ", ".join(f"{k} {len(v)}" for k, v in ids.items())
    return [
        Finding(
            "structure.splits",
            ALL,
            "info",
            f"splits by session; {sizes}",
            dict((k, len(v)) for k, v in ids.items()),
        )
    ]


CHECKS = (check_features, check_splits)

__all__ = ["CHECKS", "check_features", "check_splits", "expected_features"]
