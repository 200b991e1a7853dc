"""Which platform a run was made on: its name and a hash of its complete geometry."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping

__all__ = ["platform_hash", "run_platform"]


def platform_hash(d: Mapping) -> str:
    """A short stable hash of a platform as :func:`~.geometry.platform_to_dict` gives it
    (16 hex digits of SHA-256 over its sorted JSON, as ``params_hash``)."""
    return hashlib.sha256(json.dumps(dict(d), sort_keys=True).encode()).hexdigest()[:16]


def run_platform(run: Mapping[str, str]) -> dict | None:
    """``{"name", "hash"}`` of the platform of a recording's ``run`` metadata (its
    ``platform.<key>`` records, JSON-encoded), or None if it has none."""
    d = {k.removeprefix("platform."): json.loads(v) for k, v in run.items()
         if k.startswith("platform.")}  # fmt: skip
    if not d:
        return None
    return {"name": str(d.get("name", "")), "hash": platform_hash(d)}
