"""The collection manifest: which episodes are finished, so a re-run skips them.

``<out>/manifest.json`` maps each finished episode key to its outcome. It is rewritten atomically
after every finished episode, so a killed run loses at most the episodes in flight.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from xembody._atomic import atomic_write_text
from xembody.errors import RecordingError

MANIFEST_NAME = "manifest.json"
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class EpisodeRecord:
    key: str
    seed: int
    steps: int
    success: bool
    seconds: float


class Manifest:
    """Finished episodes of one raw directory (single writer: the collecting process)."""

    def __init__(self, out: Path, records: dict[str, EpisodeRecord] | None = None) -> None:
        self.path = Path(out) / MANIFEST_NAME
        self.records: dict[str, EpisodeRecord] = dict(records or {})

    @classmethod
    def load(cls, out: str | Path) -> Manifest:
        path = Path(out) / MANIFEST_NAME
        if not path.exists():
            return cls(Path(out))
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data.get("version") != MANIFEST_VERSION:
                raise RecordingError(
                    f"{path}, field 'version': expected {MANIFEST_VERSION}, found {data.get('version')!r}"
                )
            records = {k: EpisodeRecord(key=k, **v) for k, v in data["episodes"].items()}
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
            raise RecordingError(
                f"{path}: corrupt manifest ({exc}); remove it to re-collect"
            ) from None
        return cls(Path(out), records)

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def add(self, record: EpisodeRecord) -> None:
        self.records[record.key] = record
        self.save()

    def save(self) -> None:
        body = {
            "version": MANIFEST_VERSION,
            "episodes": {
                k: {f: v for f, v in asdict(r).items() if f != "key"}
                for k, r in sorted(self.records.items())
            },
        }
        atomic_write_text(self.path, json.dumps(body, indent=1) + "\n")


__all__ = ["MANIFEST_NAME", "EpisodeRecord", "Manifest"]
