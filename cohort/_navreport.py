"""The navigation part of ``cohort_report.md``: tables, figures and the reading in words.

Everything here is computed from the result table (``nav_*`` columns, see
:mod:`cohort._navigate`) with the statistics of :mod:`cohort._stats`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ._navigate import TIP_KEYS
from ._stats import paired_rows, wilson
from ._study import REAL_MESH_MAX_PATHS

TIP_NAMES = {"planned": "RMS-planned (robot)", "navplan": "navigation-planned (robot)",
             "C": "C (robot)", "S": "S (robot)", "Angled": "Angled (robot)",
             "Hook": "Hook (robot)", "J": "J (hand)", "hand1": "free 1-bend (hand)",
             "hand2": "free 2-bend (hand)", "helix": "paper's helix (robot)",
             "straight": "straight", "std": "best standard (chosen before)",
             "stdbest": "best standard (after the fact)"}
OUTCOME_NAMES = {"+": "success", "w": "wrong branch", "f": "force limit", "s": "stalled",
                 "b": "buckled", "l": "left vessel", "n": "not reached", "t": "timeout",
                 "e": "simulation error"}
PATH_NAMES = {"pcom": "PComm", "mca": "MCA", "a1": "ACA (A1)", "aca": "ACA (A2)"}
STANDARD_KEYS = ("C", "S", "Angled", "Hook", "J")


def present_tips(df: Any) -> list[str]:
    return [k for k in TIP_KEYS if f"nav_{k}_success" in df and df[f"nav_{k}_success"]
            .notna().any()]


def _rate(s: Any) -> str:
    ok = s.dropna() >= 0.5
    n = len(ok)
    if not n:
        return "-"
    p, lo, hi = wilson(int(ok.sum()), n)
    return f"{int(ok.sum())}/{n} = {100 * p:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _q(s: Any, scale: float = 1.0, nd: int = 0) -> str:
    s = s.dropna() * scale
    if not len(s):
        return "-"
    return (f"{s.median():.{nd}f} [{s.quantile(0.25):.{nd}f}, "
            f"{s.quantile(0.75):.{nd}f}]")


def _p(p: float) -> str:
    return "-" if p is None or math.isnan(p) else (f"{p:.3f}" if p >= 0.001 else "< 0.001")


def success_table(df: Any, tips: list[str]) -> list[str]:
    """Success at the chosen torque per tip (rows) and path type (columns), Wilson 95 %."""
    groups = sorted(df["path_type"].unique())
    lines = ["| tip | " + " | ".join(PATH_NAMES.get(g, g) for g in groups) + " | all |",
             "|---|" + "---|" * (len(groups) + 1)]
    for k in tips + ["std", "stdbest"]:
        col = f"nav_{k}_success"
        if col not in df:
            continue
        cells = [_rate(df.loc[df["path_type"] == g, col]) for g in groups] + [_rate(df[col])]
        lines.append(f"| {TIP_NAMES.get(k, k)} | " + " | ".join(cells) + " |")
    return lines


def window_table(df: Any, tips: list[str]) -> list[str]:
    """Torque window (% of the rolls that enter) and reach per tip and path type."""
    groups = sorted(df["path_type"].unique())
    lines = ["| tip | " + " | ".join(f"{PATH_NAMES.get(g, g)} window %" for g in groups)
             + " | reach (any roll) | peak tip force on success, N | runs ended by the "
             "force limit |", "|---|" + "---|" * (len(groups) + 3)]
    for k in tips:
        cells = [_q(df.loc[df["path_type"] == g, f"nav_{k}_window"], 100) for g in groups]
        outcomes = "".join(str(x) for x in df[f"nav_{k}_outcomes"].dropna()).replace("|", "")
        frac_f = outcomes.count("f") / len(outcomes) if outcomes else math.nan
        lines.append(f"| {TIP_NAMES.get(k, k)} | " + " | ".join(cells)
                     + f" | {_rate(df[f'nav_{k}_reach'])} | "
                     f"{_q(df[f'nav_{k}_peak_tip_success_n'], 1, 2)} | "
                     f"{100 * frac_f:.0f} % |")
    return lines


def outcome_table(df: Any, tips: list[str]) -> list[str]:
    """How the runs of each tip ended (share of runs)."""
    marks = list(OUTCOME_NAMES)
    lines = ["| tip | runs | " + " | ".join(OUTCOME_NAMES[m] for m in marks) + " |",
             "|---|---|" + "---|" * len(marks)]
    for k in tips:
        text = "".join(str(x) for x in df[f"nav_{k}_outcomes"].dropna()).replace("|", "")
        if not text:
            continue
        lines.append(f"| {TIP_NAMES.get(k, k)} | {len(text)} | "
                     + " | ".join(f"{100 * text.count(m) / len(text):.0f} %" for m in marks)
                     + " |")
    return lines


def paired_table(df: Any, second: str, n_rolls: int) -> list[str]:
    """Planned vs ``second`` per path type and per path type and side."""
    lines = ["| group | cases | planned enters | comparator enters | planned only | "
             "comparator only | McNemar p | windows: planned wider / narrower / tied | sign "
             "test p | comparator as good |", "|---|---|---|---|---|---|---|---|---|---|"]
    rows = paired_rows(df, ["path_type"], "planned", second, n_rolls)
    rows += paired_rows(df, ["path_type", "side"], "planned", second, n_rolls)[1:]
    for r in rows:
        f, s, g = r["first"], r["second"], r["as_good"]
        st = r["sign"]
        lines.append(
            f"| {r['group']} | {r['n']} | {100 * f[0]:.0f} % [{100 * f[1]:.0f}, "
            f"{100 * f[2]:.0f}] | {100 * s[0]:.0f} % [{100 * s[1]:.0f}, {100 * s[2]:.0f}] | "
            f"{r['b']} | {r['c']} | {_p(r['mcnemar_p'])} | {st.plus} / {st.minus} / "
            f"{st.ties} | {_p(st.p)} | {100 * g[0]:.0f} % [{100 * g[1]:.0f}, "
            f"{100 * g[2]:.0f}] |")
    return lines


def best_comparator_columns(df: Any, tips: list[str]) -> Any:
    """Per case the best of every tip but the planned ones (after the fact): the widest
    window among those entering at their torque, else the widest window."""
    others = [k for k in tips if k not in ("planned", "navplan")]
    succ = np.column_stack([df[f"nav_{k}_success"].to_numpy(float) for k in others])
    win = np.column_stack([df[f"nav_{k}_window"].to_numpy(float) for k in others])
    key = np.nan_to_num(succ, nan=-1) * 10 + np.nan_to_num(win, nan=-1)
    pick = np.argmax(key, axis=1)
    out = df.copy()
    rows = np.arange(len(df))
    out["nav_any_family"] = [others[i] for i in pick]
    out["nav_any_success"] = succ[rows, pick]
    out["nav_any_window"] = win[rows, pick]
    return out


def reading(df: Any, n_rolls: int) -> list[str]:
    """The result in words: where the planned tip helps, where it does not, and why."""
    lines = []
    helps, not_helps, worse = [], [], []
    for r in paired_rows(df, ["path_type"], "planned", "std", n_rolls)[1:]:
        name = PATH_NAMES.get(r["group"], r["group"])
        f, s = r["first"], r["second"]
        text = (f"{name}: planned {100 * f[0]:.0f} % [{100 * f[1]:.0f}, {100 * f[2]:.0f}] vs "
                f"best standard {100 * s[0]:.0f} % [{100 * s[1]:.0f}, {100 * s[2]:.0f}] "
                f"(n = {r['n']}, McNemar p = {_p(r['mcnemar_p'])}; windows wider in "
                f"{r['sign'].plus}, narrower in {r['sign'].minus}, sign test p = "
                f"{_p(r['sign'].p)})")
        sig = r["mcnemar_p"] < 0.05 or r["sign"].p < 0.05
        better = r["b"] > r["c"] or (r["b"] == r["c"] and r["sign"].plus > r["sign"].minus)
        (helps if sig and better else worse if sig else not_helps).append(text)
    lines.append("**Where the planned tip helps** (significant at 5 %, McNemar on entering "
                 "at the chosen torque or the sign test on the torque windows): "
                 + ("; ".join(helps) if helps else "nowhere in this cohort") + ".")
    lines.append("")
    lines.append("**Where it does not** (no significant difference): "
                 + ("; ".join(not_helps) if not_helps else "none") + ".")
    if worse:
        lines += ["", "**Where the best standard tip is better**: " + "; ".join(worse) + "."]
    lines.append("")
    lines += _why(df)
    return lines


def _why(df: Any) -> list[str]:
    """The data behind the reading: does the shape fit predict the navigation, and how did
    the planned tip's runs fail."""
    from scipy.stats import spearmanr  # noqa: PLC0415

    text = "".join(str(x) for x in df["nav_planned_outcomes"].dropna()).replace("|", "")
    fails = {OUTCOME_NAMES[m]: text.count(m) for m in OUTCOME_NAMES if m != "+"}
    total = sum(fails.values())
    tips = [k for k in present_tips(df) if f"nav_{k}_rms_mm" in df and k != "straight"]
    rms = np.concatenate([df[f"nav_{k}_rms_mm"].to_numpy(float) for k in tips])
    win = np.concatenate([df[f"nav_{k}_window"].to_numpy(float) for k in tips])
    keep = ~(np.isnan(rms) | np.isnan(win))
    std_rms = np.nanmedian([df[f"nav_{f}_rms_mm"].median() for f in STANDARD_KEYS
                            if f"nav_{f}_rms_mm" in df])
    out = [f"**Why.** The planned tip matches the centerline window closely (median shape "
           f"RMS {df['nav_planned_rms_mm'].median():.2f} mm; the standard tips chosen by "
           f"navigation {std_rms:.2f} mm)."]
    if keep.sum() > 3 and np.ptp(win[keep]) > 0:
        rho, pval = spearmanr(rms[keep], win[keep])
        out.append(f"Across every tip and case ({int(keep.sum())} pairs) the shape RMS and "
                   f"the torque window have a Spearman correlation of {rho:.2f} (p = "
                   f"{_p(pval)}): a negative value would mean that a closer fit to the "
                   "centerline goes with a wider window.")
    if total:
        parts = ", ".join(f"{k} {100 * v / total:.0f} %" for k, v in
                          sorted(fails.items(), key=lambda kv: -kv[1]) if v)
        out.append(f"The planned tip's runs that did not enter ended as: {parts}.")
    if "nav_any_success" in df:
        k = int((df["nav_any_success"] >= 0.5).sum())
        p, lo, hi = wilson(k, len(df))
        out.append(f"Some comparator (the best of all standard, hand-shaped, straight and "
                   f"helix tips, picked after the fact) enters at its torque in "
                   f"{100 * p:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}] of the cases.")
    return [" ".join(out)]


def _figure_success(df: Any, tips: list[str], path: Path) -> Path:
    from plancore._figures import new_figure, save_png  # noqa: PLC0415

    groups = sorted(df["path_type"].unique())
    fig = new_figure((10.0, 4.8))
    ax = fig.subplots()
    width = 0.8 / max(len(groups), 1)
    for j, g in enumerate(groups):
        d = df[df["path_type"] == g]
        rates = [wilson(int((d[f"nav_{k}_success"].dropna() >= 0.5).sum()),
                        int(d[f"nav_{k}_success"].notna().sum())) for k in tips]
        x = np.arange(len(tips)) + (j - (len(groups) - 1) / 2) * width
        p = np.array([r[0] for r in rates])
        err = np.array([[r[0] - r[1] for r in rates], [r[2] - r[0] for r in rates]])
        ax.bar(x, 100 * p, width * 0.9, label=f"{PATH_NAMES.get(g, g)} (n = {len(d)})",
               alpha=0.75)
        ax.errorbar(x, 100 * p, 100 * err, fmt="none", ecolor="k", capsize=2, lw=0.8)
    ax.set_xticks(np.arange(len(tips)), [TIP_NAMES.get(k, k) for k in tips], rotation=30,
                  ha="right", fontsize=8)
    ax.set_ylabel("enters the target at its torque, % of cases")
    ax.set_ylim(0, 100)
    ax.set_title("Success per tip and path type (executed tips; 95 % Wilson intervals)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return save_png(fig, path)


def _figure_windows(df: Any, tips: list[str], path: Path) -> Path:
    from plancore._figures import new_figure, save_png  # noqa: PLC0415

    groups = sorted(df["path_type"].unique())
    fig = new_figure((10.0, 2.6 * len(groups) + 0.6))
    axes = np.atleast_1d(fig.subplots(len(groups), 1, sharex=True))
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, g in zip(axes, groups, strict=True):
        d = df[df["path_type"] == g]
        data = [100 * d[f"nav_{k}_window"].dropna().to_numpy() for k in tips]
        ax.boxplot(data, positions=np.arange(len(tips)), widths=0.5, showfliers=False,
                   manage_ticks=False)
        for i, v in enumerate(data):
            ax.scatter(i + rng.uniform(-0.15, 0.15, len(v)), v, s=8, alpha=0.5)
        ax.set_ylabel(f"{PATH_NAMES.get(g, g)}\nwindow, % of rolls")
        ax.set_ylim(-5, 105)
        ax.grid(axis="y", alpha=0.3)
    axes[-1].set_xticks(np.arange(len(tips)), [TIP_NAMES.get(k, k) for k in tips],
                        rotation=30, ha="right", fontsize=8)
    axes[0].set_title("Torque windows of the executed tips (share of the proximal rolls "
                      "that enter the target)")
    return save_png(fig, path)


def figures(df: Any, out: Path, seed: int) -> dict[str, Path]:
    from ._render import render_patients  # noqa: PLC0415

    tips = present_tips(df)
    figs = {"nav_success": _figure_success(df, tips, out / "nav_success.png"),
            "nav_windows": _figure_windows(df, tips, out / "nav_windows.png")}
    patients = render_patients(seed, df, out / "patients.png")
    if patients is not None:
        figs["patients"] = patients
    return figs


def real_mesh_lines(df: Any, manifest: dict[str, Any]) -> list[str]:
    """The real-anatomy section: every real-mesh case beside the population."""
    lines = ["## Real anatomy", ""]
    real = manifest.get("real_meshes") or manifest.get("meshes")
    rows = df[df["source"] == "meshes"]
    if not len(rows):
        why = ("no real-mesh folder was part of this study (give --real-meshes DIR, or "
               "../shared/data/meshes must exist beside the repository)") if not real else \
            "no real-mesh case finished"
        return lines + [f"Skipped: {why}.", ""]
    lines += [f"Meshes from {real}, up to {REAL_MESH_MAX_PATHS} paths each (landmark paths "
              "where a landmark file is beside the mesh, else from the widest open end to "
              "the next widest ones), lumen = the mesh's signed distance. Same tips and "
              "design as the population.", "",
              "| case | target | planned: enters / window | best standard | enters / window "
              "| free 2-bend: enters / window | straight |", "|---|---|---|---|---|---|---|"]
    for _, r in rows.sort_values("case_id").iterrows():
        if "nav_planned_success" not in r or np.isnan(r["nav_planned_success"]):
            continue
        lines.append(f"| {r['case_id']} | {r['nav_target']} | "
                     f"{'yes' if r['nav_planned_success'] >= 0.5 else 'no'} / "
                     f"{100 * r['nav_planned_window']:.0f} % | {r['nav_std_family']} "
                     f"{r['nav_std_label']} | "
                     f"{'yes' if r['nav_std_success'] >= 0.5 else 'no'} / "
                     f"{100 * r['nav_std_window']:.0f} % | "
                     f"{'yes' if r['nav_hand2_success'] >= 0.5 else 'no'} / "
                     f"{100 * r['nav_hand2_window']:.0f} % | "
                     f"{'yes' if r['nav_straight_success'] >= 0.5 else 'no'} |")
    ok = rows.dropna(subset=["nav_planned_success"])
    lines += ["", f"Over the {len(ok)} real-mesh cases: planned enters at its torque "
              f"{_rate(ok['nav_planned_success'])}, best standard "
              f"{_rate(ok['nav_std_success'])} (too few cases for a test).", ""]
    return lines
