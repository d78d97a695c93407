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
            lines += _accepted_lines(p)
    lines += ["Each parameter is drawn per side (left and right differ) or per patient, "
              "from the table below; diameters are no wider than the vessel they leave or "
              "join (a fetal PComm excepted), by conditional truncation. Evidence: "
              "'published' = a primary source; 'weak' = a summary page or an unconfirmed "
              "primary paper; 'design choice' = no source.", "",
              "| parameter | applies | distribution | source | evidence |",
              "|---|---|---|---|---|"]
    lines += [f"| {r['parameter']} | {r['applies']} | {r['distribution']} | {r['source']} | "
              f"{r['evidence']} |" for r in distribution_table()]
    lines += ["", "A draw is rejected and redrawn (from the same patient's generator) when a "
              "fillet does not fit its leg, an A1 cannot reach the midline at its drawn "
              "takeoff, a derived quantity leaves its range, or the surface is not one "
              "piece of genus 1 with its 13 open ends at the port landmarks; the "
              "population is the table's distributions conditioned on a valid anatomy.", ""]
    return lines


def _accepted_lines(p: Any) -> list[str]:
    """What the accepted population looks like (rejection conditions the draws)."""
    import pandas as pd  # noqa: PLC0415

    def both(name: str) -> Any:
        return pd.concat([p[f"left_{name}"], p[f"right_{name}"]], ignore_index=True)

    if "left_aca_takeoff_deg" not in p:
        return []
    aca, p2 = both("aca_takeoff_deg"), both("p2_length_mm")
    m1_ok = (both("m1_diameter_mm") <= both("ica_terminus_diameter_mm")).mean()
    var = both("pcom_variant")
    normal = var != "fetal"
    pc_ok = (both("pcom_diameter_mm")[normal]
             <= pd.concat([both("p1_diameter_mm"), both("p2_diameter_mm")], axis=1)
             .min(axis=1)[normal]).mean()
    return [f"Accepted population ({len(aca)} sides): ACA takeoff {aca.mean():.1f} +- "
            f"{aca.std():.1f} deg (drawn from 100 +- 10.7 truncated at +- 2 SD, whose SD is "
            f"9.4), P2 length {p2.mean():.1f} mm (range {p2.min():.1f}-{p2.max():.1f}; "
            f"published 20.1, 11-26), M1 no wider than the ICA terminus in "
            f"{100 * m1_ok:.0f} %, a non-fetal PComm no wider than P1 and P2 in "
            f"{100 * pc_ok:.0f} % of sides.", ""]


def cost_per_case(out: str | Path) -> str:
    """One line: what a case costs (wall time on a worker; navigation CPU and runs)."""
    import pandas as pd  # noqa: PLC0415

    table = Path(out) / "results.parquet"
    if not table.exists():
        return ""
    df = pd.read_parquet(table)
    ok = df[df["status"] == "ok"]
    if not len(ok) or "time_total_s" not in ok:
        return ""
    parts = []
    for src, g in ok.groupby("source"):
        text = (f"{src}: {g['time_total_s'].mean():.1f} s per case on a worker "
                f"(median {g['time_total_s'].median():.1f}, n = {len(g)})")
        if "nav_cpu_s" in g and g["nav_cpu_s"].notna().any():
            text += (f", navigation {g['nav_cpu_s'].mean():.1f} CPU s in "
                     f"{g['nav_runs'].mean():.0f} runs")
        parts.append(text)
    return "; ".join(parts)


def _design_lines(manifest: dict[str, Any]) -> list[str]:
    nav = manifest["navigation"]
    noise, mech = manifest["execution_noise"], nav["mechanics"] or {}
    return [
        "## Question and design", "",
        "Pushed from a guide catheter in the distal ICA and turned at its proximal end, does "
        "the robot-shaped, anatomy-specific (RMS-planned) tip enter the target branch and "
        "advance 5 mm into it more often, and over a wider range of torques, than the "
        "standard tips and hand-shaped tips a neurointerventionalist would use, each "
        "shaped with the same freedom and all navigated as executed?", "",
        f"- Navigation (`navigation` package, quasi-static rod): the catheter tip "
        f"{25:g} mm before the target branch leaves the path (`--from catheter`); lumen = "
        "the centerline-radius tube model for the virtual population (its meshes are exact "
        "tube unions), the mesh's signed distance for real meshes; wire "
        f"{mech.get('name', '')}: EI shaft {mech.get('ei_shaft_n_mm2', 0):g}, tip "
        f"{mech.get('ei_tip_n_mm2', 0):g} N mm^2, friction {mech.get('friction', 0):g}, "
        f"tip force limit {mech.get('tip_force_limit_n', 0):g} N (the profile's labelled "
        "estimates).",
        f"- Every tip is realised {nav['draws']} time(s) per case and pushed at "
        f"{nav['rolls']} proximal rolls, the first at its chosen torque: robot-shaped tips "
        "executed with the execution noise fitted to the paper's Table I (pinch "
        f"{math.degrees(noise['pinch_theta_sigma_rad']):.2f} deg, roll "
        f"{math.degrees(noise['roll_sigma_rad']):.1f} deg, wire "
        f"{math.degrees(noise['wire_theta_sigma_rad']):.2f} deg SD), hand-shaped tips with "
        "an ASSUMED hand-shaping scatter (10 deg per bend angle, 0.5 mm per bend position, "
        "10 deg for the plane of a second bend, 15 % of a J's radius; no published "
        "measurement was found), the straight wire exact.",
        "- Equal freedom: C, S, Angled, Hook (1-M pinches, over 2-10 distal segments), J "
        "(radius 1-3 mm), free one-bend (15-150 deg, 0.5-10 mm beyond) and two-bend hand "
        "shapes are screened by their shape fit with free insertion depth (0-6 mm) and "
        f"torque; the {nav['screen_candidates']} best of each standard family are pushed "
        f"as nominal shapes at {nav['screen_rolls']} rolls and the one entering at the most "
        "rolls is the family's tip (size and placement chosen by navigation), its torque "
        "the middle of its widest successful arc. The free hand shapes take the screening "
        "model's best shape and torque. The RMS-planned tip is the product's plan "
        f"(free feeds, lumen margin {manifest.get('lumen_margin_mm', 0):g} mm) at the "
        "plan's torque, with no selection by navigation. The best standard tip of a case "
        "is the family chosen by the screening pushes, before the evaluation; the one "
        "with the widest evaluated window (picked after the fact) is reported too.",
        "- Endpoints per case and tip: enters at its chosen torque (primary, binary), the "
        "torque window (share of the rolls that enter), reach (some roll enters), peak "
        "tip force against the wall; shape RMS and clearance are secondary (last "
        "sections). Statistics: Wilson 95 % intervals, McNemar's exact test on the paired "
        "binary outcome, the sign test on the windows. The best standard tip is 'as good' "
        "in a case when it enters at its torque whenever the planned tip does and its "
        "window is at most one roll step narrower.",
        f"- Paths: {', '.join(manifest.get('paths') or [])} on side(s) "
        f"'{manifest.get('sides')}' (alternate: even patients left, odd right); the A1 "
        "path ends inside the A1, so the window ends 5 mm into the A1 by plan-tip's own "
        "rule (last bifurcation + 5 mm), not past the ACoA.", ""]


def _shape_section(ok: Any, out: Path) -> tuple[list[str], dict[str, Path]]:
    """The shape endpoint (RMS to the window, wall clearance): the old study's measures."""
    wins = ok["planned_rms_mm"] < ok["std_best_rms_mm"]
    good = as_good_mask(ok)
    safe = ok["std_safe_rms_mm"]
    lines = ["## Shape endpoint (secondary): RMS to the window, wall clearance", "",
             "How every tip is scored here: base at the start of the target window, shaft "
             "along the vessel; RMS at equal arc length to the window; clearance = signed "
             "distance to the mesh wall minus the wire radius along the whole shaped wire. "
             "Standard tips (catalogue C, S, Angled, Hook; 45/90 deg; J) get their best "
             "torque and size by RMS, without insertion depth, as rigid shapes: a "
             "negative clearance here measures how far a rigid shape is from the vessel's "
             "curve, not a perforation (the navigation above bends the wire).", "",
             f"Over {len(ok)} cases the planned tip has a lower RMS than the best standard "
             f"tip in {100 * wins.mean():.1f} % of them; median RMS gain "
             f"{ok['rms_gain_mm'].median():.2f} mm (IQR "
             f"{ok['rms_gain_mm'].quantile(0.25):.2f}-"
             f"{ok['rms_gain_mm'].quantile(0.75):.2f}). It penetrates the wall in "
             f"{100 * ok['planned_penetrates'].mean():.1f} % of cases, the best standard tip "
             f"in {100 * ok['std_best_penetrates'].mean():.1f} %; the best standard tip that "
             f"stays inside (std_safe) exists in {100 * safe.notna().mean():.1f} % of cases "
             f"(median RMS {_fmt(safe.median())} mm); a standard tip is as good (RMS within "
             f"{AS_GOOD_RMS_MM} mm, no closer to the wall) in {100 * good.mean():.1f} %.", "",
             "### Per path type", "", *_group_table(ok, "path_type", "path"), ""]
    if (ok["siphon"] != "").any():
        sub = ok[ok["siphon"] != ""].copy()
        sub["path / siphon"] = sub["path_type"] + " / " + sub["siphon"]
        lines += ["### Per path type and siphon type (of the path's side)", "",
                  *_group_table(sub, "path / siphon", "path / siphon"), ""]
    pc = ok[(ok["pcom_variant"] != "") & (ok["path_type"] == "pcom")]
    if len(pc):
        lines += ["### PComm paths per PComm variant", "",
                  *_group_table(pc, "pcom_variant", "PComm"), ""]
    fam = ok["std_best_family"].value_counts()
    lines += ["Best standard family by RMS: " + ", ".join(f"{k} {v}" for k, v in fam.items())
              + ". Medians [IQR]; wins = share of cases where the planned tip has the lower "
              "RMS.", ""]
    figs = _figures(ok, out)
    lines += [f"![{k}]({p.relative_to(out).as_posix()})" for k, p in figs.items()] + [""]
    g = ok[good].sort_values("rms_gain_mm")
    lines += ["### Where a standard tip is as good (shape)", ""]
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
    return lines + [""], figs


def _navigation_section(ok: Any, manifest: dict[str, Any], out: Path
                        ) -> tuple[list[str], dict[str, Path]]:
    from . import _navreport as nr  # noqa: PLC0415

    pop = ok[ok["source"] == "population"]
    df = pop if len(pop) else ok
    df = df.dropna(subset=["nav_planned_success"])
    if not len(df):
        return [], {}
    tips = nr.present_tips(df)
    df = nr.best_comparator_columns(df, tips)
    n_rolls = int(manifest["navigation"]["rolls"])
    figs = nr.figures(df, out / FIG_DIR, int(manifest["seed"]))
    label = "virtual population" if len(pop) else "real meshes"
    lines = ["## Result in words", "", f"{len(df)} cases of the {label}.", "",
             *nr.reading(df, n_rolls), "",
             "## Navigation endpoint", "",
             "### Enters the target at its chosen torque (executed tips; % of cases, 95 % "
             "Wilson interval)", "", *nr.success_table(df, tips), "",
             "### Torque windows, reach and wall force", "",
             "Window = share of the proximal rolls whose run enters the target (median "
             "[IQR] over cases, %); reach = some roll enters; peak tip force = the distal "
             "1 mm against the wall over the successful runs (median [IQR], N).", "",
             *nr.window_table(df, tips), "",
             "### Planned vs the best standard tip (chosen before the evaluation), paired",
             "", *nr.paired_table(df, "std", n_rolls), "",
             "### Planned vs the best standard tip picked after the fact (optimistic for "
             "the standard tips)", "", *nr.paired_table(df, "stdbest", n_rolls), "",
             "### Planned vs the free two-bend hand shape", "",
             *nr.paired_table(df, "hand2", n_rolls), "",
             "### How the runs ended", "", *nr.outcome_table(df, tips), "",
             "## Figures", "",
             *[f"![{k}]({p.relative_to(out).as_posix()})" for k, p in figs.items()], ""]
    return lines, figs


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
    nav = manifest.get("navigation") is not None and "nav_planned_success" in ok
    lines = ["# Cohort study: " + ("does the shaped wire get there? Planned vs standard and "
                                   "hand-shaped tips" if nav else
                                   "anatomy-specific tip vs best standard tip"), ""]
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
                f"radius along the whole wire, "
                f"{'free' if manifest.get('free_feeds', False) else 'uniform'} feeds); the "
                f"planner found no plan keeping it in {infeasible} of {len(ok)} cases (it "
                "then returns its least-violating plan)")
    lines += [f"Planner lumen constraint: {used}.", ""]
    if run_info:
        lines += [f"Last invocation: {run_info['cases_run']} cases computed in "
                  f"{run_info['wall_s']:.1f} s on {run_info['workers']} Dask worker(s) "
                  f"({run_info['scheduler']}), {run_info['cases_per_minute']:.2f} cases/min; "
                  f"{run_info['cases_before']} were already done.", ""]
    cost = cost_per_case(out)
    lines += [f"Cases: {len(df_all)} ({len(ok)} ok, {len(failed)} failed)."
              + (f" Cost: {cost}." if cost else ""), ""]
    figs: dict[str, Path] = {}
    if nav:
        lines += _design_lines(manifest)
        nav_lines, nav_figs = _navigation_section(ok, manifest, out)
        lines += nav_lines
        figs.update(nav_figs)
        if manifest["source"] == "population":
            from ._navreport import real_mesh_lines  # noqa: PLC0415

            lines += real_mesh_lines(ok, manifest)
    shape_ok = ok[ok["source"] == "population"] if nav and manifest["source"] == \
        "population" else ok
    if len(shape_ok):
        shape_lines, shape_figs = _shape_section(shape_ok, out)
        lines += shape_lines
        figs.update(shape_figs)
    if len(failed):
        lines += ["## Failed cases", "", "| case | error |", "|---|---|"]
        lines += [f"| {r['case_id']} | {str(r['error']).replace('|', '/')} |"
                  for _, r in failed.iterrows()]
        lines.append("")
    if manifest["source"] == "population":
        lines += _population_section(out)
    lines += ["## Files", "", "`results.parquet` / `results.csv`: one row per case (every "
              "tip's navigation columns `nav_*`, every standard family's best RMS and "
              "clearance too); `patients.parquet` / `patients.csv`: the drawn parameters; "
              "`cases.jsonl`: the journal a rerun resumes from.", ""]
    report = write_atomic(out / "cohort_report.md", "\n".join(lines))
    return {"report": report, **figs}
