"""Figures of a check summary: each certificate's margin against each swept parameter.

One PNG per numeric parameter that takes more than one value (``margins-vs-KEY.png``),
one panel per certificate with a finite margin: a point per recording, coloured by its
verdict (holds / violated / inconclusive), margin 0 drawn. Needs matplotlib (the
``report`` extra); the check itself (`oatrace.sweep._summary`) never imports it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pandas as pd

COLOURS = {"holds": "tab:green", "violated": "tab:red", "inconclusive": "tab:gray"}
NOT_PARAMS = {"run", "certificate", "verdict", "margin", "where", "damaged"}


def swept_parameters(runs: pd.DataFrame) -> list[str]:
    """Columns of ``runs`` that are numeric parameters with more than one value."""
    out = []
    for c in runs.columns:
        if c in NOT_PARAMS or not pd.api.types.is_numeric_dtype(runs[c]):
            continue
        if pd.api.types.is_bool_dtype(runs[c]) or runs[c].nunique() < 2:
            continue
        out.append(str(c))
    return out


def write_figures(runs: pd.DataFrame, folder: Path) -> list[Path]:
    """The margin figures of ``runs`` (`summary_tables`) into ``folder``; the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files: list[Path] = []
    if runs.empty:
        return files
    certs = [c for c, g in runs.groupby("certificate", sort=False)
             if g["margin"].map(math.isfinite).any()]
    for p in swept_parameters(runs):
        ncol = min(3, len(certs))
        nrow = math.ceil(len(certs) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.8 * nrow), squeeze=False)
        for ax, cert in zip(axes.flat, certs, strict=False):
            g = runs[(runs["certificate"] == cert) & runs["margin"].map(math.isfinite)]
            for verdict, colour in COLOURS.items():
                h = g[g["verdict"] == verdict]
                if len(h):
                    ax.scatter(h[p], h["margin"], s=12, c=colour, label=verdict)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_title(cert, fontsize=9)
            ax.set_xlabel(p, fontsize=8)
            ax.set_ylabel("margin", fontsize=8)
            ax.tick_params(labelsize=7)
        for ax in list(axes.flat)[len(certs):]:
            ax.set_visible(False)
        handles, labels = [], []
        for ax in axes.flat:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                if lab not in labels:
                    handles.append(h)
                    labels.append(lab)
        if handles:
            fig.legend(handles, labels, loc="upper right", fontsize=8)
        fig.suptitle(f"certificate margins against {p}", fontsize=10)
        fig.tight_layout()
        out = folder / f"margins-vs-{re.sub(r'[^A-Za-z0-9._=-]', '_', p)}.png"
        fig.savefig(out, dpi=110)
        plt.close(fig)
        files.append(out)
    return files


__all__ = ["swept_parameters", "write_figures"]
