"""The embodiment registry: ``embodiment_registry.json``, validated as a whole.

The file holds a ``schema`` version and one entry per robot under ``embodiments``. Loading reports
every problem in the file at once, each naming the entry and the field. The built-in registry ships
inside the package (the repository root's ``embodiment_registry.json`` is the same file); a user
registry given by ``XEMBODY_REGISTRY`` or ``--registry`` adds robots beside the built-ins.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xembody.errors import ConfigError, RegistryError, UnknownEmbodimentError, closest
from xembody.robots.config import GripperConfig, RobotConfig, SimulatorSpec
from xembody.robots.transforms import Transform

SCHEMA_VERSION = 1
BUILTIN_REGISTRY = Path(__file__).resolve().parent.parent / "embodiment_registry.json"
REGISTRY_ENV = "XEMBODY_REGISTRY"

#: Open X-Embodiment dataset names a registry key must not take (they would be ambiguous).
OXE_DATASET_NAMES: frozenset[str] = frozenset(
    [
        "fractal20220817_data",
        "kuka",
        "bridge",
        "taco_play",
        "jaco_play",
        "berkeley_cable_routing",
        "roboturk",
        "nyu_door_opening_surprising_effectiveness",
        "viola",
        "berkeley_autolab_ur5",
        "toto",
        "language_table",
        "columbia_cairlab_pusht_real",
        "stanford_kuka_multimodal_dataset_converted_externally_to_rlds",
        "nyu_rot_dataset_converted_externally_to_rlds",
        "stanford_hydra_dataset_converted_externally_to_rlds",
        "austin_buds_dataset_converted_externally_to_rlds",
        "nyu_franka_play_dataset_converted_externally_to_rlds",
        "maniskill_dataset_converted_externally_to_rlds",
        "furniture_bench_dataset_converted_externally_to_rlds",
        "cmu_franka_exploration_dataset_converted_externally_to_rlds",
        "ucsd_kitchen_dataset_converted_externally_to_rlds",
        "ucsd_pick_and_place_dataset_converted_externally_to_rlds",
        "austin_sailor_dataset_converted_externally_to_rlds",
        "austin_sirius_dataset_converted_externally_to_rlds",
        "bc_z",
        "usc_cloth_sim_converted_externally_to_rlds",
        "utokyo_pr2_opening_fridge_converted_externally_to_rlds",
        "utokyo_pr2_tabletop_manipulation_converted_externally_to_rlds",
        "utokyo_saytap_converted_externally_to_rlds",
        "utokyo_xarm_pick_and_place_converted_externally_to_rlds",
        "utokyo_xarm_bimanual_converted_externally_to_rlds",
        "robo_net",
        "berkeley_mvp_converted_externally_to_rlds",
        "berkeley_rpt_converted_externally_to_rlds",
        "kaist_nonprehensile_converted_externally_to_rlds",
        "stanford_mask_vit_converted_externally_to_rlds",
        "tokyo_u_lsmo_converted_externally_to_rlds",
        "dlr_sara_pour_converted_externally_to_rlds",
        "dlr_sara_grid_clamp_converted_externally_to_rlds",
        "dlr_edan_shared_control_converted_externally_to_rlds",
        "asu_table_top_converted_externally_to_rlds",
        "stanford_robocook_converted_externally_to_rlds",
        "eth_agent_affordances",
        "imperialcollege_sawyer_wrist_cam",
        "iamlab_cmu_pickup_insert_converted_externally_to_rlds",
        "uiuc_d3field",
        "utaustin_mutex",
        "berkeley_fanuc_manipulation",
        "cmu_food_manipulation",
        "cmu_play_fusion",
        "cmu_stretch",
        "berkeley_gnm_recon",
        "berkeley_gnm_cory_hall",
        "berkeley_gnm_sac_son",
        "droid",
        "fmb",
        "dobbe",
        "robo_set",
        "rt1",
        "bridge_orig",
    ]
)

_ENTRY_KEYS = {
    "description", "urdf", "base_link", "ee_link", "dof", "joint_names", "joint_limits",
    "T_canonical_urdfbase", "T_ee_tcp", "gripper", "control_hz", "workspace", "action_mask",
    "simulator",
}  # fmt: skip
_REQUIRED = ("urdf", "base_link", "ee_link", "joint_names", "joint_limits")


def _parse_entry(name: str, data: Any, root: Path, problems: list[str]) -> RobotConfig | None:
    """Build one config, appending every problem found (prefixed by entry and field)."""
    where = f"entry {name!r}"
    if not isinstance(data, dict):
        problems.append(f"{where}: expected an object, found {type(data).__name__}")
        return None
    before = len(problems)
    for key in sorted(set(data) - _ENTRY_KEYS):
        problems.append(f"{where}, field {key!r}: unknown field{closest(key, _ENTRY_KEYS)}")
    for key in _REQUIRED:
        if key not in data:
            problems.append(f"{where}, field {key!r}: missing (required)")
    kwargs: dict[str, Any] = {"name": name, "root": root}

    def attempt(field_name: str, build: Any) -> None:
        try:
            kwargs[field_name] = build()
        except ConfigError as exc:
            problems.append(f"{where}, field {field_name!r}: {exc}")
        except (TypeError, ValueError, KeyError) as exc:
            problems.append(f"{where}, field {field_name!r}: invalid value ({exc})")

    for key in ("urdf", "base_link", "ee_link", "description"):
        if key in data:
            if isinstance(data[key], str) and (data[key] or key == "description"):
                kwargs[key] = data[key]
            else:
                problems.append(
                    f"{where}, field {key!r}: expected a non-empty string, found {data[key]!r}"
                )
    if "joint_names" in data:
        attempt("joint_names", lambda: _strings(data["joint_names"]))
    if "joint_limits" in data:
        attempt("joint_limits", lambda: tuple(tuple(v) for v in data["joint_limits"]))
    for key in ("T_canonical_urdfbase", "T_ee_tcp"):
        if key in data:
            attempt(key, lambda key=key: Transform.from_dict(data[key]))
    if "gripper" in data:
        attempt(
            "gripper",
            lambda: GripperConfig(
                **{
                    **data["gripper"],
                    "joint_names": tuple(data["gripper"].get("joint_names", ())),
                    "width_range": tuple(data["gripper"].get("width_range", (0.0, 0.08))),
                    "joint_qpos": tuple(tuple(p) for p in data["gripper"].get("joint_qpos", ())),
                    "gap_curve": tuple(data["gripper"].get("gap_curve", ())),
                }
            ),
        )
    if "simulator" in data:
        attempt("simulator", lambda: SimulatorSpec(**data["simulator"]))
    if "control_hz" in data:
        hz = data["control_hz"]
        if isinstance(hz, bool) or not isinstance(hz, int | float):
            problems.append(f"{where}, field 'control_hz': expected a number of Hz, found {hz!r}")
        else:
            kwargs["control_hz"] = hz
    if "workspace" in data:
        attempt("workspace", lambda: tuple(tuple(v) for v in data["workspace"]))
    if "action_mask" in data:
        attempt("action_mask", lambda: _booleans(data["action_mask"]))
    names = data.get("joint_names")
    if "dof" in data and isinstance(names, list) and data["dof"] != len(names):
        problems.append(
            f"{where}, field 'dof': {data['dof']!r} does not match the {len(names)} joint_names"
        )
    if len(problems) > before:
        return None
    try:
        config = RobotConfig(**kwargs)
    except ConfigError as exc:
        match = re.match(r"^([A-Za-z_][\w.]*(?:\[[^\]]*\])?): (.*)$", str(exc), re.DOTALL)
        if match:
            problems.append(f"{where}, field {match.group(1)!r}: {match.group(2)}")
        else:
            problems.append(f"{where}: {exc}")
        return None
    except (TypeError, ValueError, OverflowError) as exc:
        problems.append(f"{where}: invalid value ({exc})")
        return None
    try:
        urdf_file = config.urdf_path
    except ConfigError as exc:
        problems.append(f"{where}, field 'urdf': {exc}")
        return None
    if not urdf_file.is_file():
        problems.append(f"{where}, field 'urdf': file not found: {urdf_file}")
        return None
    return config


def _strings(value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"expected a list of strings, found {value!r}")
    return tuple(value)


def _booleans(value: Any) -> tuple[bool, ...]:
    if not isinstance(value, list) or not all(isinstance(v, bool) for v in value):
        raise ConfigError(f"expected a list of 7 true/false values, found {value!r}")
    return tuple(value)


@dataclass(frozen=True)
class Registry(Mapping[str, RobotConfig]):
    """An immutable mapping from embodiment name to :class:`RobotConfig`."""

    entries: Mapping[str, RobotConfig]
    sources: tuple[Path, ...] = ()

    def __getitem__(self, name: str) -> RobotConfig:
        try:
            return self.entries[name]
        except KeyError:
            raise UnknownEmbodimentError(
                f"unknown embodiment {name!r}{closest(name, self.entries)}; "
                f"registered: {', '.join(sorted(self.entries))}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.entries)

    def __contains__(self, name: object) -> bool:
        # Mapping's own test catches only KeyError; an unknown name raises UnknownEmbodimentError
        return name in self.entries

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.entries)

    def simulated(self, backend: str = "robosuite") -> tuple[str, ...]:
        return tuple(
            n
            for n, c in self.entries.items()
            if c.simulator is not None and c.simulator.backend == backend
        )


def read_registry_text(path: str | os.PathLike[str]) -> str:
    """The UTF-8 text of the registry file ``path``; :class:`RegistryError` if it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RegistryError(f"{path}: registry file not found") from None
    except OSError as exc:
        raise RegistryError(f"{path}: cannot read registry ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise RegistryError(f"{path}: registry is not UTF-8 text") from None


def read_registry_file(path: str | os.PathLike[str]) -> dict[str, RobotConfig]:
    """Parse and validate one registry file; raise :class:`RegistryError` listing every problem."""
    return parse_registry_text(read_registry_text(path), path)


def parse_registry_text(text: str, path: str | os.PathLike[str]) -> dict[str, RobotConfig]:
    """Validate the text of a registry file at ``path`` (relative URDFs resolve against its dir).

    Raises :class:`RegistryError` naming ``path``; one problem is reported on one line, several
    as a list, each naming the entry and the field.
    """
    path = Path(path)
    if not text.strip():
        raise RegistryError(
            f"{path}: registry file is empty (expected a JSON object with 'schema')"
        )
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicate_keys)
    except _DuplicateKey as exc:
        raise RegistryError(f"{path}: duplicate name {exc.args[0]!r} in the registry") from None
    except json.JSONDecodeError as exc:
        raise RegistryError(
            f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    except RecursionError:
        raise RegistryError(f"{path}: not valid JSON (nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer literal longer than Python accepts
        raise RegistryError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise RegistryError(
            f"{path}: expected a JSON object at the top level, found {type(data).__name__}"
        )
    problems: list[str] = []
    schema = data.get("schema")
    if schema is None:
        problems.append("field 'schema': missing (required)")
    elif type(schema) is not int or schema != SCHEMA_VERSION:
        problems.append(f"field 'schema': expected version {SCHEMA_VERSION}, found {schema!r}")
    entries = data.get("embodiments")
    if not isinstance(entries, dict):
        problems.append(
            f"field 'embodiments': expected an object of robots, found {type(entries).__name__}"
        )
        entries = {}
    configs: dict[str, RobotConfig] = {}
    for name, entry in entries.items():
        if name in OXE_DATASET_NAMES:
            problems.append(f"entry {name!r}: name collides with an Open X-Embodiment dataset name")
            continue
        config = _parse_entry(name, entry, path.parent, problems)
        if config is not None:
            configs[name] = config
    if len(problems) == 1:
        raise RegistryError(f"{path}: {problems[0]}")
    if problems:
        listing = "\n  - ".join(problems)
        raise RegistryError(f"{path}: {len(problems)} problems:\n  - {listing}")
    return configs


class _DuplicateKey(Exception):
    pass


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def registry_to_json(configs: Mapping[str, RobotConfig]) -> str:
    """The canonical text of a registry file (sorted names, stable formatting)."""
    body = {
        "schema": SCHEMA_VERSION,
        "embodiments": {n: configs[n].to_dict() for n in sorted(configs)},
    }
    return format_registry_json(body)


def format_registry_json(body: Any) -> str:
    """JSON text with 2-space indentation, lists of plain values kept on one line."""

    def dump(value: Any, indent: int) -> str:
        pad, inner = " " * indent, " " * (indent + 2)
        if isinstance(value, dict):
            if not value:
                return "{}"
            items = [f"{inner}{json.dumps(k)}: {dump(v, indent + 2)}" for k, v in value.items()]
            return "{\n" + ",\n".join(items) + "\n" + pad + "}"
        if isinstance(value, list):
            if all(not isinstance(v, dict | list) for v in value):
                return "[" + ", ".join(json.dumps(v) for v in value) + "]"
            return "[\n" + ",\n".join(inner + dump(v, indent + 2) for v in value) + "\n" + pad + "]"
        return json.dumps(value)

    return dump(body, 0) + "\n"


def user_registry_path(explicit: str | os.PathLike[str] | None = None) -> Path | None:
    if explicit:
        return Path(explicit)
    env = os.environ.get(REGISTRY_ENV)
    return Path(env) if env else None


def load_registry(path: str | os.PathLike[str] | None = None, *, builtins: bool = True) -> Registry:
    """The built-in robots plus those of a user registry (``path`` or ``$XEMBODY_REGISTRY``).

    A user entry may not reuse a built-in name. A user registry that does not exist yet is empty.
    """
    entries: dict[str, RobotConfig] = {}
    sources: list[Path] = []
    if builtins:
        entries.update(read_registry_file(BUILTIN_REGISTRY))
        sources.append(BUILTIN_REGISTRY)
    user = user_registry_path(path)
    if user is not None and user.resolve() != BUILTIN_REGISTRY and user.exists():
        extra = read_registry_file(user)
        clash = sorted(set(extra) & set(entries))
        if clash:
            raise RegistryError(
                f"{user}: names already registered as built-ins: {', '.join(clash)}"
            )
        entries.update(extra)
        sources.append(user)
    return Registry(entries, tuple(sources))


def get_robot(name: str, registry: str | os.PathLike[str] | None = None) -> RobotConfig:
    """The config of one embodiment, raising :class:`UnknownEmbodimentError` with suggestions."""
    return load_registry(registry)[name]


__all__ = [
    "BUILTIN_REGISTRY",
    "OXE_DATASET_NAMES",
    "REGISTRY_ENV",
    "SCHEMA_VERSION",
    "Registry",
    "format_registry_json",
    "get_robot",
    "load_registry",
    "parse_registry_text",
    "read_registry_file",
    "read_registry_text",
    "registry_to_json",
    "user_registry_path",
]
