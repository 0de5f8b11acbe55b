"""Experiment records: one committed file per experiment the docs cite.

A record is ``results/<name>.record.json``: the experiment's output JSON verbatim (``output``: a
``diagnose.json``, a bench JSON, or any JSON object), the exact command that produced it, the git
revision it ran at, the machine and the date. The docs' results tables are rendered from records
(:mod:`xembody.results.render`), and the numbers the docs cite are checked against them
(:mod:`xembody.results.citations`).

Schema (``RECORD_SCHEMA``)::

    {"schema": 1, "name": "lift-3arm-seeds", "title": "Lift, three arms, 3 training seeds",
     "kind": "diagnose",                # how it is rendered: see xembody.results.views.KINDS
     "command": "xembody collect ...\\nxembody build ...\\nxembody diagnose ...",
     "revision": "<40 hex digits>", "revision_dirty": false,
     "date": "2026-12-23T17:02:11+00:00",       # when the output was written (its mtime)
     "recorded": "2026-12-23T17:05:40+00:00",   # when the record was made
     "machine": {"cpu": "...", "cores": 2, "memory_gib": 23.4, "gpu": null,
                 "load_avg": [3.1, 2.9, 2.7], "under_load": true, "note": "..."},
     "wall_s": 1234.5,                  # or null: the command's wall time, when known
     "source": "out/lift/diagnose.json", "notes": "", "output": {...}}
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xembody._atomic import atomic_write_text
from xembody.errors import ResultRecordError, check_choice

RECORD_SCHEMA = 1
#: a record's file name is ``<name>`` + this suffix, in the results directory
RECORD_SUFFIX = ".record.json"
#: lowercase words joined by ``-``: a record name is also a file name and a docs anchor
NAME_PATTERN = re.compile(r"^[a-z0-9]+(?:-[a-z0-9]+)*$")
_SHA = re.compile(r"^[0-9a-f]{40}$")
_FIELDS = (
    "schema",
    "name",
    "title",
    "kind",
    "command",
    "revision",
    "revision_dirty",
    "date",
    "recorded",
    "machine",
    "wall_s",
    "source",
    "notes",
    "output",
)


@dataclass(frozen=True)
class Record:
    """One experiment: its output JSON and how, where and when it was produced."""

    name: str
    title: str
    kind: str
    command: str
    revision: str
    revision_dirty: bool
    date: str
    recorded: str
    machine: Mapping[str, Any]
    output: Mapping[str, Any]
    wall_s: float | None = None
    source: str = ""
    notes: str = ""
    schema: int = RECORD_SCHEMA
    path: Path | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        where = f"{self.path or self.name}"
        if not NAME_PATTERN.match(self.name):
            raise ResultRecordError(
                f"{where}: field 'name': expected lowercase words joined by '-', found "
                f"{self.name!r}"
            )
        if not _SHA.match(self.revision):
            raise ResultRecordError(
                f"{where}: field 'revision': expected a 40-digit git sha, found {self.revision!r}"
            )
        if not self.command.strip():
            raise ResultRecordError(f"{where}: field 'command': empty")
        if not isinstance(self.output, Mapping):
            raise ResultRecordError(f"{where}: field 'output': expected a JSON object")

    def to_json(self) -> str:
        data = {name: getattr(self, name) for name in _FIELDS}
        return json.dumps(data, indent=1, sort_keys=False, allow_nan=False) + "\n"

    @property
    def short_revision(self) -> str:
        return self.revision[:7] + ("+dirty" if self.revision_dirty else "")


def record_path(results_dir: str | os.PathLike[str], name: str) -> Path:
    return Path(results_dir) / f"{name}{RECORD_SUFFIX}"


def _json_object(path: Path, what: str) -> dict[str, Any]:
    """The JSON object in ``path``; missing, not JSON or not an object: one error naming it."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultRecordError(f"{path}: no such file ({what})") from None
    except json.JSONDecodeError as exc:
        raise ResultRecordError(f"{path}: not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ResultRecordError(f"{path}: expected a JSON object")
    return data


def read_record(path: str | os.PathLike[str]) -> Record:
    """The record in ``path``; a malformed one is a :class:`ResultRecordError` naming file and field."""
    p = Path(path)
    data = _json_object(p, "a results record")
    if data.get("schema") != RECORD_SCHEMA:
        raise ResultRecordError(
            f"{p}: field 'schema': expected {RECORD_SCHEMA}, found {data.get('schema')!r}"
        )
    missing = [k for k in _FIELDS if k not in data]
    if missing:
        raise ResultRecordError(f"{p}: missing field(s) {', '.join(missing)}")
    unknown = sorted(set(data) - set(_FIELDS))
    if unknown:
        raise ResultRecordError(f"{p}: unknown field(s) {', '.join(unknown)}")
    expected = p.name.removesuffix(RECORD_SUFFIX)
    if data["name"] != expected:
        raise ResultRecordError(
            f"{p}: field 'name': expected {expected!r} (the file name), found {data['name']!r}"
        )
    return Record(**data, path=p)


def read_records(results_dir: str | os.PathLike[str]) -> list[Record]:
    """Every record in ``results_dir``, sorted by name (an absent directory has none)."""
    d = Path(results_dir)
    if not d.is_dir():
        return []
    return [read_record(p) for p in sorted(d.glob(f"*{RECORD_SUFFIX}"))]


def git_revision(repo: str | os.PathLike[str] = ".") -> tuple[str, bool]:
    """``(sha of HEAD, whether tracked files differ from it)`` of the git checkout at ``repo``."""
    try:
        sha = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise ResultRecordError(
            f"{repo}: not a git checkout, pass the revision the experiment ran at ({exc})"
        ) from None
    return sha, bool(status.strip())


def machine_info(note: str = "", under_load: bool | None = None) -> dict[str, Any]:
    """The machine this process runs on: CPU model, cores usable by this process, memory, GPU
    (``nvidia-smi``'s names, else None), load average, and whether it is under load (the
    15-minute load average above half the cores, unless ``under_load`` says)."""
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    memory_gib = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                memory_gib = round(int(line.split()[1]) / 2**20, 1)
                break
    except OSError:
        pass
    gpu = None
    try:
        names = subprocess.run(
            ["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.split("\n")
        gpu = ", ".join(n.strip() for n in names if n.strip()) or None
    except (OSError, subprocess.SubprocessError):
        pass
    load = [round(x, 2) for x in os.getloadavg()]
    if under_load is None:
        under_load = load[2] > 0.5 * (cores or 1)
    return {
        "cpu": cpu,
        "cores": cores,
        "memory_gib": memory_gib,
        "gpu": gpu,
        "load_avg": load,
        "under_load": under_load,
        "note": note,
    }


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def _mtime(path: Path) -> str:
    stamp = _dt.datetime.fromtimestamp(path.stat().st_mtime, _dt.UTC)
    return stamp.replace(microsecond=0).isoformat()


def make_record(
    name: str,
    *,
    command: str,
    source: str | os.PathLike[str],
    title: str = "",
    kind: str | None = None,
    revision: str | None = None,
    repo: str | os.PathLike[str] = ".",
    machine_note: str = "",
    under_load: bool | None = None,
    wall_s: float | None = None,
    notes: str = "",
) -> Record:
    """A record of the finished run whose output JSON is ``source``.

    ``revision`` is the commit the experiment ran at (default: HEAD of ``repo``, flagged dirty
    when tracked files differ from it); ``kind`` defaults to the one :func:`detect_kind` sees.
    """
    from xembody.results.views import KINDS, detect_kind

    src = Path(source)
    output = _json_object(src, "the run's output JSON")
    found = check_choice("kind", kind or detect_kind(output), sorted(KINDS))
    if revision is None:
        sha, dirty = git_revision(repo)
    else:
        sha, dirty = _full_sha(revision, repo), False
    return Record(
        name=name,
        title=title or name,
        kind=found,
        command=command.strip(),
        revision=sha,
        revision_dirty=dirty,
        date=_mtime(src),
        recorded=_now(),
        machine=machine_info(machine_note, under_load),
        output=output,
        wall_s=wall_s,
        source=str(source),
        notes=notes,
    )


def _full_sha(revision: str, repo: str | os.PathLike[str]) -> str:
    if _SHA.match(revision):
        return revision
    try:
        return subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--verify", f"{revision}^{{commit}}"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        raise ResultRecordError(f"revision: {revision!r} is not a commit of {repo}") from None


def write_record(
    record: Record, results_dir: str | os.PathLike[str] = "results", *, overwrite: bool = False
) -> Path:
    """Write ``record`` atomically to ``<results_dir>/<name>.record.json``; an existing record
    of that name is refused unless ``overwrite``."""
    target = record_path(results_dir, record.name)
    if target.exists() and not overwrite:
        raise ResultRecordError(
            f"{target}: a record of that name exists (pass overwrite to replace it)"
        )
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(target, record.to_json())
    return target


__all__ = [
    "NAME_PATTERN",
    "RECORD_SCHEMA",
    "RECORD_SUFFIX",
    "Record",
    "git_revision",
    "machine_info",
    "make_record",
    "read_record",
    "read_records",
    "record_path",
    "write_record",
]
