"""rerun web viewer: seconds until a recording is fully loaded in headless Chromium.

Two measurements:

- ``--all`` (issue 15 target: <= 30 s each on a 2-core machine): every committed recording
  is served by ``oatrace view PATH --web --port 0`` (the CLI in a subprocess: it replays
  the MCAP into a .rrd, then serves it) and opened in a fresh Chromium context; printed
  per recording: the seconds until the CLI printed its URL (the replay), the seconds
  from opening the page until the viewer lists the recording and no source is loading
  (`tests/browser/_viewer.py`) and the CPU seconds chromium's processes spent meanwhile
  (from /proc: what the load costs whatever else runs), with the load average of the
  machine before and after.
- ``--recording PATH`` (default franze2015-lti): the sets drawn as one entity per family
  (what `RerunRecorder` writes) vs one entity per set (the layout before), measured in the
  same run on the same recording. Both .rrd files come from the same replay; the second
  one only logs each set of a family at its own entity path. Each is served by
  `oatrace.record._webserve.WebViewer` (as ``oatrace view --web`` does).

Usage: ``python benchmarks/bench_web_load.py --all [--only NAME ...]`` or
``python benchmarks/bench_web_load.py [--recording recordings/franze2015-lti.mcap]``
(needs the ``browser`` extra and Debian's chromium; run from the repository root).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from oatrace.record._webserve import WebViewer  # noqa: E402
from oatrace.record.rerun_views import _base  # noqa: E402
from oatrace.record.view import view  # noqa: E402
from tests.browser import _viewer as V  # noqa: E402


def _per_set(path: Path, rec: str) -> None:
    """The view of ``rec`` with each set of a family at ``map/sets/<family>/<i>``."""
    batched = _base.Canvas.static_strips

    def one_each(self, entity, strips, *, colors, width, labels=None, show_labels=False,
                 layer="sets"):
        for i, (s, c) in enumerate(zip(strips, colors, strict=True)):
            batched(self, f"{entity}/{i}", [s], colors=[c], width=width,
                    labels=None if labels is None else [labels[i]], show_labels=show_labels,
                    layer=layer)

    _base.Canvas.static_strips = one_each
    try:
        view(rec, rrd_out=str(path))
    finally:
        _base.Canvas.static_strips = batched


def _load_s(browser, rrd: Path) -> float:
    with WebViewer(rrd, port=0) as server:
        context = browser.new_context(viewport=V.VIEWPORT)
        try:
            return V.load(context.new_page(), server.url, timeout=900.0)
        finally:
            context.close()


def _load_avg() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _chromium_cpu_s() -> float:
    """CPU seconds (user + system) used so far by the chromium processes under this one."""
    from tests.browser._served import children

    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in children(os.getpid()) - {os.getpid()}:
        try:
            if b"chrom" not in Path(f"/proc/{pid}/cmdline").read_bytes():
                continue
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / tick


def _all(browser, names: list[str]) -> None:
    """Every committed recording through ``oatrace view --web``: replay and load seconds."""
    from tests.browser._served import Served

    print(f"load average before: {_load_avg()} (1, 5, 15 min; {os.cpu_count()} cores)")
    print(f"{'recording':<38} {'size MB':>8} {'replay s':>9} {'load s':>7} "
          f"{'chromium CPU s':>15}")
    for name in names:
        mcap = ROOT / "recordings" / f"{name}.mcap"
        t0 = time.monotonic()
        served = Served(str(mcap), "--web", "--port", "0", timeout=900.0)
        replay_s = time.monotonic() - t0
        context = browser.new_context(viewport=V.VIEWPORT)
        try:
            cpu0 = _chromium_cpu_s()
            load_s = V.load(context.new_page(), served.url, timeout=900.0)
            cpu_s = _chromium_cpu_s() - cpu0
        finally:
            context.close()
            served.stop()
            served.kill()
        size = mcap.stat().st_size / 1e6
        print(f"{name:<38} {size:>8.1f} {replay_s:>9.1f} {load_s:>7.1f} {cpu_s:>15.1f}",
              flush=True)
    print(f"load average after: {_load_avg()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recording", default=str(ROOT / "recordings" / "franze2015-lti.mcap"))
    ap.add_argument("--all", action="store_true", help="every committed recording")
    ap.add_argument("--only", nargs="*", default=None, help="with --all: these names only")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    exe = V.chromium_path()
    if exe is None:
        sys.exit("no chromium (apt-get install chromium, or set OATRACE_CHROMIUM)")
    if args.all:
        names = args.only or sorted(p.stem for p in (ROOT / "recordings").glob("*.mcap"))
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, headless=True,
                                        args=V.CHROMIUM_ARGS)
            try:
                _all(browser, names)
            finally:
                browser.close()
        return
    with tempfile.TemporaryDirectory() as tmp:
        family, each = Path(tmp) / "per_family.rrd", Path(tmp) / "per_set.rrd"
        view(args.recording, rrd_out=str(family))
        _per_set(each, args.recording)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, headless=True,
                                        args=V.CHROMIUM_ARGS)
            try:
                t_family = _load_s(browser, family)
                t_each = _load_s(browser, each)
            finally:
                browser.close()
    name = Path(args.recording).name
    print(f"{name}: fully loaded after {t_family:.1f} s (one entity per family) vs "
          f"{t_each:.1f} s (one entity per set): {t_each / t_family:.1f}x")


if __name__ == "__main__":
    main()
