"""Certify a run held in memory (typed messages, e.g. a `MemoryRecorder`'s), for sweeps."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, MutableMapping, Sequence
from typing import Any

from oatrace.analysis.certificates import SUITES, family_of
from oatrace.record.reader import recording_from_messages
from oatrace.trace import EllipsoidSet, PolynomialSet

_SETS = (EllipsoidSet, PolynomialSet)


def certify_messages(meta: dict[str, str], messages: Sequence[Any], source: str,
                     shared_sets: MutableMapping[str, Any] | None = None,
                     skip: Iterable[str] = ("offline_sets", "family_sets")) -> dict[str, str]:
    """Certificate name -> verdict of the recording's suite on in-memory messages.

    shared_sets: the decoded sets of the design every run of a sweep shares. Empty: this
    run's sets are decoded and stored in it; filled: reused instead of decoding this run's
    set messages again (the number of set messages must match). skip: certificates that
    read only the design (run them once on it instead)."""
    if not shared_sets:
        rec = recording_from_messages(messages, meta, source)
        if shared_sets is not None:
            shared_sets.update(rec.sets)
    else:
        own = sum(isinstance(m, _SETS) for m in messages)
        if own != sum(len(v) for v in shared_sets.values()):
            raise ValueError("the run's sets are not those of the shared design")
        rec = recording_from_messages([m for m in messages if not isinstance(m, _SETS)],
                                      meta, source)
        rec = dataclasses.replace(rec, sets=dict(shared_sets))
    skip = set(skip)
    out = {}
    for cert in SUITES[family_of(rec)]:
        if cert.__name__ in skip:
            continue
        c = cert(rec)
        out[c.name] = c.verdict.value
    return out
