"""The executed result as people read it, from the plan document's ``executed`` field.

Everything here reads the plain JSON of :meth:`RobustOutcome.document`, so a plan file
read back gives the same text. Percentages and degrees only here.
"""

from __future__ import annotations

from typing import Any

# a contact probability above this is flagged in the report (fraction)
FLAG_CONTACT = 0.05


def _pct(p: float) -> str:
    return f"{100 * p:.1f} %"


def _noise_text(doc: dict[str, Any]) -> str:
    nz = doc["noise"]
    return (f"wire {nz['wire_theta_sigma_deg']:.2f} deg, pinch {nz['pinch_theta_sigma_deg']:.2f} "
            f"deg, roll {nz['roll_sigma_deg']:.2f} deg, feed {nz['feed_sigma_mm']:.3f} mm; "
            f"{nz['source']}")


def _contact_text(d: dict[str, Any]) -> str:
    lo, hi = d["contact_probability_ci95"]
    return (f"touches the wall in {_pct(d['contact_probability'])} of wires (95 % interval "
            f"{100 * lo:.1f}-{_pct(hi)})")


def summary_lines(doc: dict[str, Any]) -> list[str]:
    """Lines of the CLI summary: the executed result, the choice, the closed loop."""
    lines = [f"executed open loop ({doc['samples']} simulated wires, seed {doc['seed']}): RMS "
             f"mean {doc['rms_mean_mm']:.3f} mm, p95 {doc['rms_p95_mm']:.3f} mm, tip error "
             f"mean {doc['tip_error_mean_mm']:.3f} mm; the planned RMS "
             f"{doc['planned_rms_mm']:.4f} mm is the model's fit"]
    if "contact_probability" in doc:
        lines.append(f"         min clearance along the wire p5 {doc['min_clearance_p5_mm']:.3f} "
                     f"mm, median {doc['min_clearance_median_mm']:.3f} mm; "
                     + _contact_text(doc))
    lines.append(f"         noise: {_noise_text(doc)}")
    ch = doc["choice"]
    n_cand = len(ch["candidates"])
    if ch["mode"] == "nominal":
        lines.append("robust   off (--nominal): the planner's best fit")
    elif "nominal_plan" in doc:
        nom = doc["nominal_plan"]["executed"]
        text = (f"robust   chose the {ch['chosen']} of {n_cand} candidate plans by the executed "
                f"result: RMS mean {doc['rms_mean_mm']:.3f} mm against the nominal plan's "
                f"{nom['rms_mean_mm']:.3f} mm")
        if "contact_probability" in nom:
            text += (f", wall contact {_pct(doc['contact_probability'])} against "
                     f"{_pct(nom['contact_probability'])}")
        lines.append(text + " (the nominal plan: plan.json executed.nominal_plan; "
                     "--nominal plans it)")
    elif n_cand == 1:
        lines.append("robust   the search held no other candidate plan: the nominal plan")
    else:
        lines.append(f"robust   the nominal plan is also the robust one ({n_cand} candidate "
                     "plans compared on the executed result)")
    lines.append(f"closed   {doc['closed_loop']}")
    return lines


def report_rows(doc: dict[str, Any] | None) -> list[tuple[str, str]]:
    """(label, value) rows for the report's sidebar; a value starting with ``!`` is a
    warning (see :func:`anatomy.report.write_report_html`)."""
    if not doc:
        return []
    rows = [("executed (open loop): RMS",
             f"{doc['rms_mean_mm']:.2f} mm mean, {doc['rms_p95_mm']:.2f} mm p95 "
             f"({doc['samples']} simulated wires)")]
    if "contact_probability" in doc:
        p = doc["contact_probability"]
        flag = "!" if p > FLAG_CONTACT else ""
        rows += [("executed: clearance p5", f"{doc['min_clearance_p5_mm']:.2f} mm"),
                 ("executed: touches the wall", f"{flag}{_pct(p)} of wires")]
    ch = doc["choice"]
    rows.append(("plan chosen", "robust (executed criterion)" if ch["mode"] == "robust"
                 else "nominal (best fit)")
                if "nominal_plan" not in doc else
                ("plan chosen", f"robust: {ch['chosen']}, not the best fit"))
    rows.append(("for the planned accuracy", "shape with --closed-loop (plan-tip send)"))
    return rows


def row_fields(doc: dict[str, Any] | None) -> dict[str, Any]:
    """Flat columns for a table row (the cohort): ``executed_*``; empty without a doc."""
    if not doc:
        return {}
    keys = ("rms_mean_mm", "rms_p95_mm", "tip_error_mean_mm", "min_clearance_p5_mm",
            "contact_probability")
    out = {f"executed_{k}": doc[k] for k in keys if k in doc}
    out["executed_samples"] = doc["samples"]
    out["executed_robust_changed"] = "nominal_plan" in doc
    return out
