"""Write recordings/lti-single-tampered.mcap: the reference run with three states moved.

A demonstration that the committed checks can fail: the states at t = 40.0 .. 41.0 s
are shifted 4 m in +y (into box1, and out of the set each step claimed). CI checks it
against expected verdicts that say which certificates must be violated.

    python recordings/make_tampered.py
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from oatrace.record import McapRecorder, iter_messages
from oatrace.trace import RunMeta, State

HERE = Path(__file__).resolve().parent


def main() -> None:
    src = iter_messages(str(HERE / "lti-single.mcap"))
    m = src.meta
    meta = RunMeta(
        experiment=m["experiment"] + "-tampered", seed=int(m["seed"]),
        config_toml=src.config_toml or "", config_hash=m["config_hash"],
        description="lti-single with states at t=40..41 s moved 4 m in +y (must fail)",
        extra={k: v for k, v in m.items() if k == "controller" or k.startswith("grid.")},
    )
    with McapRecorder(str(HERE / "lti-single-tampered.mcap")) as rec:
        rec.open(meta)
        for msg in src.messages:
            if isinstance(msg, State) and 40.0 <= msg.t_ns / 1e9 <= 41.0:
                msg = dataclasses.replace(msg, z=msg.z + np.array([0.0, 4.0, 0.0, 0.0]))
            rec.write(msg)


if __name__ == "__main__":
    main()
