"""``cohort_report.md`` and its figures, from the study folder's result tables.

What a reader needs: how the planned (anatomy-specific) tip compares with the best
standard tip placed by torque and size, per path type and per siphon type, in shape
error (RMS to the target window) and in wall clearance along the whole shaped wire; how
often and by how much the planned tip wins; and the cases where a standard tip is as
good (where shaping a custom tip is not worth it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from plancore.fileio import write_atomic

# a standard tip is "as good" when its RMS is within this of the planned tip's (mm) and
# it does not come closer to the wall than the planned tip (or 0, if that penetrates)
AS_GOOD_RMS_MM = 0.25
FIG_DIR = "figures"


def _fmt(x: float, nd: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def _q(s: Any) -> str:
    """median [IQR] of a pandas Series."""
    s = s.dropna()
    if not len(s):
        return "-"
    return f"{s.median():.2f} [{s.quantile(0.25):.2f}, {s.quantile(0.75):.2f}]"


def as_good_mask(df: Any) -> Any:
    """Cases where the best standard tip is as good as the planned one (see module)."""
    floor = df["planned_min_clearance_mm"].clip(upper=0.0)
    return ((df["std_best_rms_mm"] <= df["planned_rms_mm"] + AS_GOOD_RMS_MM)
            & (df["std_best_min_clearance_mm"] >= floor))


def _group_table(df: Any, by: str, label: str) -> list[str]:
    lines = [f"| {label} | cases | planned RMS, mm | best standard RMS, mm | planned wins "
             "(RMS) | RMS gain, mm | planned clearance, mm | standard clearance, mm | "
             "planned penetrates | standard penetrates | standard as good |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, g in df.groupby(by, sort=True):
        wins = (g["planned_rms_mm"] < g["std_best_rms_mm"]).mean()
        lines.append(
            f"| {key} | {len(g)} | {_q(g['planned_rms_mm'])} | {_q(g['std_best_rms_mm'])} | "
            f"{100 * wins:.0f} % | {_q(g['rms_gain_mm'])} | "
            f"{_q(g['planned_min_clearance_mm'])} | {_q(g['std_best_min_clearance_mm'])} | "
            f"{100 * g['planned_penetrates'].mean():.0f} % | "
            f"{100 * g['std_best_penetrates'].mean():.0f} % | "
            f"{100 * as_good_mask(g).mean():.0f} % |")
    return lines


def _boxes(ax: Any, groups: list[str], planned: list[Any], standard: list[Any],
           ylabel: str) -> None:
    import numpy as np  # noqa: PLC0415

    pos = np.arange(len(groups))
    for data, off, colour, name in ((planned, -0.18, "tab:blue", "planned"),
                                    (standard, 0.18, "tab:orange", "best standard")):
        vals = [np.asarray(d.dropna()) for d in data]
        keep = [i for i, v in enumerate(vals) if len(v)]
        if not keep:
            continue
        bp = ax.boxplot([vals[i] for i in keep], positions=pos[keep] + off, widths=0.3,
                        patch_artist=True, showfliers=True, manage_ticks=False)
        for b in bp["boxes"]:
            b.set_facecolor(colour)
            b.set_alpha(0.6)
        ax.plot([], [], color=colour, lw=6, alpha=0.6, label=name)
    ax.set_xticks(pos, groups)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def _figures(df: Any, out: Path) -> dict[str, Path]:
    from plancore._figures import new_figure, save_png  # noqa: PLC0415

    figs: dict[str, Path] = {}
    fdir = out / FIG_DIR
    for by, label in (("path_type", "path type"), ("siphon", "siphon type")):
        groups = sorted(g for g in df[by].dropna().unique() if g != "")
        if not groups:
            continue
        fig = new_figure((9.0, 7.0))
        ax1, ax2 = fig.subplots(2, 1)
        _boxes(ax1, groups, [df.loc[df[by] == g, "planned_rms_mm"] for g in groups],
               [df.loc[df[by] == g, "std_best_rms_mm"] for g in groups],
               "RMS to the target window, mm")
        ax1.set_title(f"Shape error per {label}: planned tip vs best standard tip")
        _boxes(ax2, groups, [df.loc[df[by] == g, "planned_min_clearance_mm"] for g in groups],
               [df.loc[df[by] == g, "std_best_min_clearance_mm"] for g in groups],
               "min clearance along the wire, mm")
        ax2.axhline(0.0, color="k", lw=0.8, ls="--")
        ax2.set_title(f"Wall clearance per {label} (< 0: the tip penetrates the wall)")
        figs[f"by_{by}"] = save_png(fig, fdir / f"cohort_by_{by}.png")
    fig = new_figure((9.0, 4.2))
    ax1, ax2 = fig.subplots(1, 2)
    for g in sorted(df["path_type"].unique()):
        d = df[df["path_type"] == g]
        ax1.scatter(d["std_best_rms_mm"], d["planned_rms_mm"], s=10, alpha=0.6, label=g)
        ax2.hist(d["rms_gain_mm"].dropna(), bins=30, alpha=0.5, label=g)
    lim = float(max(df["std_best_rms_mm"].max(), df["planned_rms_mm"].max(), 1e-3)) * 1.05
    ax1.plot([0, lim], [0, lim], "k--", lw=0.8)
    ax1.fill_between([0, lim], [0, lim], [AS_GOOD_RMS_MM, lim + AS_GOOD_RMS_MM],
                     color="grey", alpha=0.15, label=f"standard within {AS_GOOD_RMS_MM} mm")
    ax1.set_xlim(0, lim)
    ax1.set_ylim(0, lim)
    ax1.set_xlabel("best standard tip RMS, mm")
    ax1.set_ylabel("planned tip RMS, mm")
    ax1.set_title("Each case (below the diagonal: planned wins)")
    ax1.legend(fontsize=8)
    ax2.set_xlabel("RMS gain = best standard - planned, mm")
    ax2.set_ylabel("cases")
    ax2.set_title("How much the planned tip wins by")
    ax2.legend(fontsize=8)
    figs["wins"] = save_png(fig, fdir / "cohort_wins.png")
    return figs


def _population_section(out: Path) -> list[str]:
    from anatomy.population import distribution_table  # noqa: PLC0415

    lines = ["## Population", ""]
    pfile = out / "patients.parquet"
    if pfile.exists():
        import pandas as pd  # noqa: PLC0415

        p = pd.read_parquet(pfile)
        if "left_siphon" in p:
            sip = pd.concat([p["left_siphon"], p["right_siphon"]]).value_counts()
            pv = pd.concat([p["left_pcom_variant"], p["right_pcom_variant"]]).value_counts()
            lines += [f"{len(p)} patients built; siphon types over both sides: "
                      + ", ".join(f"{k} {v}" for k, v in sip.items())
                      + "; PComm variants: " + ", ".join(f"{k} {v}" for k, v in pv.items())
                      + f". Draws per accepted patient: mean {p['attempts'].mean():.2f}, "
                      f"max {int(p['attempts'].max())} (a draw is redrawn when its anatomy "
                      "is invalid, see below).", ""]
    lines += ["Each parameter is drawn independently per side (left and right differ) or per "
              "patient, from:", "", "| parameter | applies | distribution | source |",
              "|---|---|---|---|"]
    lines += [f"| {r['parameter']} | {r['applies']} | {r['distribution']} | {r['source']} |"
              for r in distribution_table()]
    lines += ["", "A draw is rejected and redrawn (from the same patient's generator) when a "
              "fillet does not fit its leg, a derived quantity leaves its range, or the "
              "surface is not one piece of genus 1 with its 13 open ends at the port "
              "landmarks; the population is the table's distributions conditioned on a "
              "valid anatomy.", ""]
    return lines


def write_report(out: str | Path, run: Any = None) -> dict[str, Path]:
    """Write ``OUT/cohort_report.md`` and ``OUT/figures/*.png``; returns name -> path.

    ``run``: the :class:`~cohort.StudyRun` of this invocation (timing), or None to use
    ``last_run.json``.
    """
    import pandas as pd  # noqa: PLC0415

    out = Path(out)
    table = out / "results.parquet"
    if not table.exists():
        return {}
    df_all = pd.read_parquet(table)
    ok = df_all[df_all["status"] == "ok"].copy()
    failed = df_all[df_all["status"] != "ok"]
    manifest = json.loads((out / "study.json").read_text(encoding="utf-8"))
    run_info = run.to_dict() if run is not None else (
        json.loads((out / "last_run.json").read_text(encoding="utf-8"))
        if (out / "last_run.json").exists() else {})
    lines = ["# Cohort study: anatomy-specific tip vs best standard tip", ""]
    lines += [f"Source: {manifest['source']}"
              + (f" ({manifest['meshes']})" if manifest.get("meshes") else "")
              + f"; seed {manifest['seed']}; paths "
              + ", ".join(manifest.get("paths") or ["from the landmarks"])
              + f"; wire {manifest['wire']['tip_length_mm']:g} mm shapeable, "
              f"{manifest['wire']['diameter_mm']:g} mm diameter, "
              f"{manifest['wire']['n_segments']} x {manifest['wire']['segment_length_mm']:g} mm; "
              f"theta* {math.degrees(manifest['theta_per_pinch_rad']):.3f} deg/pinch, "
              f"M = {manifest['max_pinches']}.", ""]
    lumen = bool(len(ok)) and bool(ok["planner_lumen"].all())
    used = "not used (--no-lumen)"
    if lumen:
        infeasible = int((~ok["planner_lumen_feasible"].astype(bool)).sum())
        used = (f"used (clearance >= {manifest.get('lumen_margin_mm', 0):g} mm beyond the wire "
                f"radius along the whole wire); the planner found no plan keeping it in "
                f"{infeasible} of {len(ok)} cases (it then returns its least-violating plan)")
    lines += [f"Planner lumen constraint: {used}.", ""]
    if run_info:
        lines += [f"Last invocation: {run_info['cases_run']} cases computed in "
                  f"{run_info['wall_s']:.1f} s on {run_info['workers']} Dask worker(s) "
                  f"({run_info['scheduler']}), {run_info['cases_per_minute']:.2f} cases/min; "
                  f"{run_info['cases_before']} were already done.", ""]
    lines += [f"Cases: {len(df_all)} ({len(ok)} ok, {len(failed)} failed).", ""]
    lines += ["How every tip is scored: base at the start of the target window, shaft along "
              "the vessel (the target's base frame); RMS at equal arc length over the joints "
              "(base left out) to the target window; clearance = signed distance to the mesh "
              "wall minus the wire radius, every 0.5 mm along the whole shaped wire; "
              "penetration = negative clearance. Standard tips get their best torque "
              "(closed-form rotation about the shaft) and their best size from the "
              "catalogue (C, S, Angled, Hook by the robot's model with 1-M pinches; 45 and 90 "
              "deg bends with 2-8 mm distal length; J of radius 1-3 mm); the best standard "
              "tip is the one of lowest RMS.", ""]
    figs: dict[str, Path] = {}
    if len(ok):
        wins = ok["planned_rms_mm"] < ok["std_best_rms_mm"]
        good = as_good_mask(ok)
        lines += ["## Result", "",
                  f"Over {len(ok)} cases the planned tip has a lower RMS than the best standard "
                  f"tip in {100 * wins.mean():.1f} % of them; median RMS gain "
                  f"{ok['rms_gain_mm'].median():.2f} mm (IQR "
                  f"{ok['rms_gain_mm'].quantile(0.25):.2f}-"
                  f"{ok['rms_gain_mm'].quantile(0.75):.2f}), median ratio standard/planned "
                  f"{(ok['std_best_rms_mm'] / ok['planned_rms_mm']).median():.1f}. "
                  f"Its minimum clearance is larger in "
                  f"{100 * (ok['clearance_gain_mm'] > 0).mean():.1f} % (median clearance gain "
                  f"{ok['clearance_gain_mm'].median():.2f} mm). It penetrates the wall in "
                  f"{100 * ok['planned_penetrates'].mean():.1f} % of cases, the best standard "
                  f"tip in {100 * ok['std_best_penetrates'].mean():.1f} %; "
                  f"a standard tip is as good (RMS within {AS_GOOD_RMS_MM} mm, no closer to the "
                  f"wall) in {100 * good.mean():.1f} %.", "",
                  "### Per path type", "", *_group_table(ok, "path_type", "path"), ""]
        if (ok["siphon"] != "").any():
            lines += ["### Per siphon type (of the path's side)", "",
                      *_group_table(ok[ok["siphon"] != ""], "siphon", "siphon"), ""]
        if (ok["pcom_variant"] != "").any():
            lines += ["### Per PComm variant (of the path's side)", "",
                      *_group_table(ok[ok["pcom_variant"] != ""], "pcom_variant", "PComm"), ""]
        fam = ok["std_best_family"].value_counts()
        lines += ["Best standard family: " + ", ".join(f"{k} {v}" for k, v in fam.items())
                  + ". Medians [IQR] above; wins = share of cases where the planned tip has "
                  "the lower RMS.", ""]
        figs = _figures(ok, out)
        lines += ["## Figures", ""] + [f"![{k}]({p.relative_to(out).as_posix()})"
                                       for k, p in figs.items()] + [""]
        lines += ["## Where a standard tip is as good", ""]
        g = ok[good].sort_values("rms_gain_mm")
        if len(g):
            lines += [f"{len(g)} cases (RMS within {AS_GOOD_RMS_MM} mm of the planned tip and "
                      "no closer to the wall):", "",
                      "| case | siphon | PComm | best standard | torque, deg | standard RMS | "
                      "planned RMS | standard clearance | planned clearance |",
                      "|---|---|---|---|---|---|---|---|---|"]
            for _, r in g.head(40).iterrows():
                lines.append(f"| {r['case_id']} | {r['siphon']} | {r['pcom_variant']} | "
                             f"{r['std_best_name']} | {_fmt(r['std_best_torque_deg'], 0)} | "
                             f"{_fmt(r['std_best_rms_mm'])} | {_fmt(r['planned_rms_mm'])} | "
                             f"{_fmt(r['std_best_min_clearance_mm'])} | "
                             f"{_fmt(r['planned_min_clearance_mm'])} |")
            if len(g) > 40:
                lines.append(f"| ... {len(g) - 40} more in results.csv | | | | | | | | |")
        else:
            lines.append("None: in every case the best standard tip is more than "
                         f"{AS_GOOD_RMS_MM} mm RMS worse or comes closer to the wall.")
        lines.append("")
    if len(failed):
        lines += ["## Failed cases", "", "| case | error |", "|---|---|"]
        lines += [f"| {r['case_id']} | {str(r['error']).replace('|', '/')} |"
                  for _, r in failed.iterrows()]
        lines.append("")
    if manifest["source"] == "population":
        lines += _population_section(out)
    lines += ["## Files", "", "`results.parquet` / `results.csv`: one row per case (every "
              "standard family's best RMS and clearance too); `patients.parquet` / "
              "`patients.csv`: the drawn parameters; `cases.jsonl`: the journal a rerun "
              "resumes from.", ""]
    report = write_atomic(out / "cohort_report.md", "\n".join(lines))
    return {"report": report, **figs}
