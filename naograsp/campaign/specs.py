"""Trial specs and the flat rows the engine persists (no I/O here).

A trial is a :class:`TrialSpec`: a deterministic ``trial_id``, its parameters and the resolved
configuration with its fingerprint. Each finished trial becomes one flat row::

    trial_id, config_hash, <params, flattened>, <record fields, flattened>,
    trial_start_wall_s, trial_wall_s

Nested dicts are flattened with dots (``{"converge_time_s": {"visibility": 1.2}}`` →
``converge_time_s.visibility``).  A record field that collides with a param keeps the param
value in the column and moves the record's (different) value to ``result.<name>``.  If the
record has no ``outcome`` it gets ``"success"``/``"failure"`` from ``success``; if it has no
``success`` it gets ``outcome == "success"``; ``error`` is always present (None when none).
Columns ending in ``_wall_s`` are wall-clock quantities and differ between runs; everything
else is a deterministic function of the spec.  Fields starting with ``_`` (e.g. the
``_traceback`` of a ``sim_error``) stay in the JSON files only.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from . import store
from .sampling import trial_seeds
from .worker import DURATION_FIELD, START_FIELD

# --------------------------------------------------------------------------- specs


@dataclass(frozen=True)
class TrialSpec:
    """Everything a worker needs to run one trial (picklable, JSON-able fields).

    ``trial_id`` is deterministic from the campaign parameters (see :func:`make_trial_id`)
    and is used as a file name.  ``config`` is the resolved configuration as a plain dict
    and ``config_hash`` its fingerprint (see :func:`hash_config`).  Hashable by
    ``trial_id`` (the dict fields are not hashable).
    """

    trial_id: str
    params: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    config_hash: str = ""

    def __hash__(self) -> int:
        return hash(self.trial_id)


def make_trial_id(campaign: str, index: int, repeat: int = 0) -> str:
    return store.check_trial_id(f"{campaign}-{index:05d}-r{repeat:02d}")


def hash_config(config: Mapping[str, Any]) -> str:
    """First 16 hex digits of the SHA-256 of the canonical JSON of ``config``."""
    text = json.dumps(store.to_jsonable(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def make_specs(
    campaign: str,
    config: Mapping[str, Any],
    params: Sequence[Mapping[str, Any]],
    repeats: int = 1,
    seed: int | None = None,
) -> list[TrialSpec]:
    """One spec per (index, repeat): ``params[index]`` with ``repeat`` added.

    With ``seed`` given, every spec whose params lack a ``"seed"`` gets its own seed from
    ``sampling.trial_seeds(seed, len(params) * repeats)`` (in index-major order).
    """
    config = store.to_jsonable(dict(config))
    chash = hash_config(config)
    seeds = trial_seeds(seed, len(params) * repeats) if seed is not None else None
    specs = []
    for i, p in enumerate(params):
        for r in range(repeats):
            q = dict(store.to_jsonable(dict(p)))
            q.setdefault("repeat", r)
            if seeds is not None:
                q.setdefault("seed", seeds[i * repeats + r])
            specs.append(TrialSpec(make_trial_id(campaign, i, r), q, config, chash))
    return specs


# --------------------------------------------------------------------------- rows


def flatten(d: Mapping[str, Any], prefix: str = "", sep: str = ".") -> dict[str, Any]:
    """``{"a": {"b": 1}, "c": [1, 2]}`` → ``{"a.b": 1, "c": [1, 2]}`` (lists are kept)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{sep}{k}" if prefix else str(k)
        if isinstance(v, Mapping) and v:
            out.update(flatten(v, key, sep))
        else:
            out[key] = v
    return out


def flat_params(spec: TrialSpec) -> dict[str, Any]:
    # JSON round trip so that tuples/np types compare equal to what was stored on disk.
    return json.loads(json.dumps(store.to_jsonable(flatten(spec.params))))


def make_row(spec: TrialSpec, record: Mapping[str, Any]) -> dict[str, Any]:
    """The flat row persisted for one trial (see module docstring for the rules)."""
    rec = flatten(store.to_jsonable(dict(record)))
    if "success" not in rec:
        rec["success"] = rec.get("outcome") == "success"
    if "outcome" not in rec:
        rec["outcome"] = "success" if rec["success"] else "failure"
    rec.setdefault("error", None)
    row: dict[str, Any] = {
        "trial_id": spec.trial_id,
        "config_hash": spec.config_hash,
        "outcome": rec.pop("outcome"),
        "success": bool(rec.pop("success")),
        "error": rec.pop("error"),
    }
    row.update(flat_params(spec))
    wall = {k: rec.pop(k) for k in (START_FIELD, DURATION_FIELD) if k in rec}
    for k, v in rec.items():
        if k in row and row[k] != v:
            row[f"result.{k}"] = v
        else:
            row[k] = v
    row.update(wall)
    return row
