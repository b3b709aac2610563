"""`oatrace report`: the paper's figures from a recording, and a Markdown summary.

Figures depend only on the recorded data (never on the controller): path with the
obstacles and the ellipsoids used (seed 000 Fig. 3), inputs against their bounds
(Fig. 5), the set-membership index over time (Fig. 6), speed (Fig. 4).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from oatrace.analysis.check import check_recording
from oatrace.analysis.report_vpc import vpc_figures
from oatrace.core import RecordingError
from oatrace.record._geometry import ellipse_2d, polygon_2d

FIGURES: dict = {}
"""Controller name (metadata ``controller``) -> ``figures(rec, out_dir, path) -> [png names]``;
recordings of other controllers get `settheoretic_figures`. Filled below, explicitly."""


def write_report(path: str, out_dir: str) -> str:
    """Write the figures of the recorded controller (PNG) and report.md with the verdicts."""
    import matplotlib

    matplotlib.use("Agg")

    from oatrace.record.reader import load

    rec = load(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = FIGURES.get(rec.meta.get("controller", ""), settheoretic_figures)
    try:
        names = figures(rec, out, path)
    except (KeyError, ValueError, IndexError) as e:
        why = str(rec.problems[0]) if rec.problems else f"{type(e).__name__}: {e}"
        raise RecordingError(f"{path}: cannot draw the figures ({why})") from None
    return _summary(rec, out, path, names)


def settheoretic_figures(rec, out: Path, path: str) -> list[str]:  # noqa: ANN001
    """Seed 000 Figs. 3-6: path with obstacles and ellipsoids, speed, inputs, k(t)."""
    import matplotlib.pyplot as plt

    ((robot, model),) = list(rec.models.items())[:1]
    st, inp, steps = rec.states(robot), rec.inputs(robot), rec.steps(robot)
    px, py = (model.state_names[i] for i in model.position_index)
    pidx = tuple(model.position_index)
    world = rec.world

    # Fig. 3: path, obstacles, ellipsoids used.
    fig, ax = plt.subplots(figsize=(6.4, 7.2))
    if world is not None:
        lo, hi = world.lower, world.upper
        ax.plot(
            [lo[0], hi[0], hi[0], lo[0], lo[0]], [lo[1], lo[1], hi[1], hi[1], lo[1]], "k-", lw=1
        )
        styles = ["-", "--", ":", "-."]
        for o in world.obstacles:
            v = polygon_2d(o.H, o.g, world.lower, world.upper)
            if v is None:
                continue
            v = np.vstack([v, v[:1]])
            ls = (
                styles[list(world.scenarios).index(o.scenario) % 4]
                if o.scenario in world.scenarios
                else "-"
            )
            ax.fill(v[:, 0], v[:, 1], color="tab:red", alpha=0.25)
            ax.plot(v[:, 0], v[:, 1], color="tab:red", ls=ls, lw=1.5)
            ax.text(
                *v[:-1].mean(axis=0),
                f"{o.name}\n(O{o.scenario})",
                ha="center",
                va="center",
                fontsize=8,
            )
        ax.plot(*world.start[:2], "ko", ms=6, label="start")
        ax.plot(*world.goal[:2], "k*", ms=12, label="goal")
    used = set(zip(steps["family"], steps["k"], strict=True)) if len(steps) else set()
    first = True
    for fam, sets in rec.sets.items():
        for s in sets:
            b = ellipse_2d(s.center, s.P, pidx, n=96)
            if (fam, s.index) in used:
                ax.plot(
                    b[:, 0],
                    b[:, 1],
                    color="tab:blue",
                    lw=0.6,
                    alpha=0.7,
                    label="sets used" if first else None,
                )
                first = False
            else:
                ax.plot(b[:, 0], b[:, 1], color="tab:gray", lw=0.3, alpha=0.3)
    ax.plot(st[px], st[py], "k.-", ms=2, lw=1, label="trajectory")
    ax.set_aspect("equal")
    ax.set_xlabel(f"{px} [m]")
    ax.set_ylabel(f"{py} [m]")
    ax.set_title(f"{rec.meta.get('experiment', Path(path).stem)}: path, obstacles, ellipsoids")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig_path.png", dpi=130)
    plt.close(fig)

    # Fig. 5: inputs against bounds.
    names = model.input_names
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.2 * len(names)), sharex=True)
    for a, nm in zip(np.atleast_1d(axes), names, strict=True):
        a.step(inp["t"], inp[nm], where="post", lw=1, label=nm)
        a.plot(inp["t"], inp[f"{nm}_lo"], "r--", lw=0.8)
        a.plot(inp["t"], inp[f"{nm}_hi"], "r--", lw=0.8, label="bounds")
        a.set_ylabel(nm)
        a.legend(loc="upper right", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.suptitle("inputs against their bounds")
    fig.tight_layout()
    fig.savefig(out / "fig_inputs.png", dpi=130)
    plt.close(fig)

    # Fig. 6: the set-membership signal.
    fig, ax = plt.subplots(figsize=(7, 3))
    for fam in sorted(set(steps["family"])) if len(steps) else []:
        s = steps[steps["family"] == fam]
        ax.plot(s["t"], s["k"], ".", ms=3, label=fam or "(none)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("k(t)")
    ax.set_title("set-membership index k(t) = min{k : z(t) in T_k}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig_membership.png", dpi=130)
    plt.close(fig)

    # Fig. 4: speed.
    fig, ax = plt.subplots(figsize=(7, 2.6))
    vel = [n for n in model.state_names if n.startswith("v")]
    if vel:
        ax.plot(st["t"], np.sqrt(sum(st[n] ** 2 for n in vel)), lw=1, label="||v||")
        for n in vel:
            ax.plot(st["t"], st[n], lw=0.7, label=n)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[m/s]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig_speed.png", dpi=130)
    plt.close(fig)
    return ["fig_path.png", "fig_inputs.png", "fig_membership.png", "fig_speed.png"]


def _summary(rec, out: Path, path: str, figures: list[str]) -> str:  # noqa: ANN001
    (robot, _model), = list(rec.models.items())[:1]
    st, steps = rec.states(robot), rec.steps(robot)
    res = check_recording(rec)
    lines = [
        f"# Report: {Path(path).name}",
        "",
        f"- experiment: `{rec.meta.get('experiment', '?')}`, seed {rec.meta.get('seed', '?')}, "
        f"config hash `{rec.meta.get('config_hash', '?')}`",
        f"- {len(st)} state samples, {len(steps)} controller steps, "
        f"{sum(len(v) for v in rec.sets.values())} sets in {len(rec.sets)} families",
        f"- modes: {steps['mode'].value_counts().to_dict() if len(steps) else {}}",
        "",
        "| certificate | verdict | margin | where | reason |",
        "|---|---|---|---|---|",
    ]
    for c in res.certificates:
        lines.append(
            f"| {c.name} | {c.verdict.value} | {c.margin:.3g} | {c.where or ''} | {c.reason} |"
        )
    if res.problems:
        lines += ["", "Problems:", *[f"- {p}" for p in res.problems]]
    lines += ["", *[f"![{Path(f).stem}]({f})" for f in figures], ""]
    md = out / "report.md"
    md.write_text("\n".join(lines))
    return str(md)


_KIND_STYLE = {0: ("tab:blue", "-"), 1: ("tab:orange", ":"), 2: ("tab:green", "--")}
_KIND_NAME = {0: "scenario sequence", 1: "obstacle family", 2: "switching family"}


def _family_kinds(model) -> dict[str, int]:  # noqa: ANN001
    out = {}
    for k, v in (model.extra or {}).items():
        if k.startswith("controller.family."):
            out[k[len("controller.family."):]] = int(np.ravel(v)[0])
    return out


def _scenario_periods(rec, t_end: float) -> list[tuple[float, float, int]]:  # noqa: ANN001
    sc = rec.scenarios()
    first = int(rec.world.scenarios[0]) if rec.world is not None else 0
    ts = [0.0] + [float(t) for t in sc["t"]] if len(sc) else [0.0]
    ss = [first] + [int(x) for x in sc["scenario"]] if len(sc) else [first]
    out = []
    for i, (t, s_) in enumerate(zip(ts, ss, strict=True)):
        out.append((t, ts[i + 1] if i + 1 < len(ts) else t_end, s_))
    return [p for p in out if p[1] > p[0]]


def switching_figures(rec, out: Path, path: str) -> list[str]:  # noqa: ANN001
    """Seed 000 Figs. 3, 5, 6 for the switching scheme: path with the obstacles of every
    scenario and the ellipsoids used (coloured by family kind), inputs, k(t) per family with
    the scenario in force shaded, speed."""
    import matplotlib.pyplot as plt

    names = settheoretic_figures(rec, out, path)  # inputs and speed as for one scenario
    ((robot, model),) = list(rec.models.items())[:1]
    st, steps = rec.states(robot), rec.steps(robot)
    pidx = tuple(model.position_index)
    px, py = (model.state_names[i] for i in pidx)
    world = rec.world
    kinds = _family_kinds(model)
    t_end = float(st["t"].max()) if len(st) else 0.0

    fig, ax = plt.subplots(figsize=(6.6, 7.6))
    lo, hi = world.lower, world.upper
    ax.plot([lo[0], hi[0], hi[0], lo[0], lo[0]], [lo[1], lo[1], hi[1], hi[1], lo[1]], "k-", lw=1)
    colors = ["tab:red", "tab:purple", "tab:brown", "tab:olive"]
    for o in world.obstacles:
        v = polygon_2d(o.H, o.g, world.lower, world.upper)
        if v is None:
            continue
        v = np.vstack([v, v[:1]])
        c = colors[list(world.scenarios).index(o.scenario) % 4]
        ax.fill(v[:, 0], v[:, 1], color=c, alpha=0.18)
        ax.plot(v[:, 0], v[:, 1], color=c, lw=1.2,
                ls="-" if o.scenario == world.scenarios[0] else "--")
        ax.text(*v[:-1].mean(axis=0), o.name, ha="center", va="center", fontsize=7, color=c)
    used = {}
    for f, k in zip(steps["family"], steps["k"], strict=True):
        used.setdefault(f, set()).add(int(k))
    seen = set()
    for fam, sets in rec.sets.items():
        kc = kinds.get(fam, 0)
        col, ls = _KIND_STYLE.get(kc, ("tab:gray", "-"))
        for s in sets:
            if s.index in used.get(fam, ()):
                b = ellipse_2d(s.center, s.P, pidx, n=96)
                lab = _KIND_NAME[kc] + " (used)" if kc not in seen else None
                seen.add(kc)
                ax.plot(b[:, 0], b[:, 1], color=col, ls=ls, lw=0.6, alpha=0.8, label=lab)
    p = st[[px, py]].to_numpy()
    sc_at = np.zeros(len(st), dtype=int)
    for a, b, s_ in _scenario_periods(rec, t_end + 1):
        sc_at[(st["t"] >= a) & (st["t"] < b)] = s_
    for s_ in sorted(set(sc_at)):
        m = sc_at == s_
        ax.plot(np.where(m, p[:, 0], np.nan), np.where(m, p[:, 1], np.nan), ".-", ms=2, lw=1,
                color=colors[list(world.scenarios).index(s_) % 4] if s_ in world.scenarios
                else "k", label=f"path under O{s_}")
    sc = rec.scenarios()
    for t in (sc["t"] if len(sc) else []):
        if t > 0:
            j = int(np.argmin(np.abs(st["t"].to_numpy() - t)))
            ax.annotate(f"t={t:g} s", p[j], fontsize=7, xytext=(6, -10),
                        textcoords="offset points")
    ax.plot(*world.start[:2], "ko", ms=6, label="start")
    ax.plot(*world.goal[:2], "k*", ms=12, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel(f"{px} [m]")
    ax.set_ylabel(f"{py} [m]")
    ax.set_title("path under time-varying obstacles (solid: O1 boxes, dashed: O2)")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig_path.png", dpi=130)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    for a, b, s_ in _scenario_periods(rec, t_end):
        if s_ != world.scenarios[0]:
            ax.axvspan(a, b, color="0.85", zorder=0)
            ax.text(a, 0.98, f" O{s_}", transform=ax.get_xaxis_transform(), fontsize=8,
                    va="top")
    markers = {0: "s", 1: "^", 2: "o"}
    for fam in sorted(set(steps["family"])):
        s_ = steps[steps["family"] == fam]
        kc = kinds.get(fam, 0)
        ax.plot(s_["t"], s_["k"], markers.get(kc, "."), ms=3, ls="none",
                label=f"{fam} ({_KIND_NAME.get(kc, '?')})" if fam else "(none)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("k(t)")
    ax.set_title("set-membership signal: k(t) in the family in use (shaded: O2 in force)")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(out / "fig_membership.png", dpi=130)
    plt.close(fig)
    return names


FIGURES["settheoretic-lti"] = settheoretic_figures
FIGURES["settheoretic-switching"] = switching_figures
FIGURES["vpc"] = vpc_figures
