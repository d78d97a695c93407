"""Plain-text tables in the paper's Table I format (for the benchmark and the CLI)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._errors import InvalidValueError
from ._fit import NoiseFit, table_rms
from ._reference import ErrorTable
from ._simulate import SimulatedTable

_CELL = 25


def _cells(source: ErrorTable | SimulatedTable, shape: str) -> str:
    table = source.expected_table() if isinstance(source, SimulatedTable) else source
    if shape not in table.rows:
        return "n/a".ljust(_CELL)
    lo, hi, mean = table.rows[shape]
    text = f"{lo:4.2f}-{hi:4.2f}   {mean:4.2f}"
    if isinstance(source, SimulatedTable):
        text += f"  {source.stats[shape].expected('rms'):4.2f}"
    return text.ljust(_CELL)


def format_table_i(columns: Sequence[tuple[str, ErrorTable | SimulatedTable]], *,
                   reference: ErrorTable | None = None) -> str:
    """Side-by-side tables: min-max and mean per shape (and RMS for simulations).

    Parameters
    ----------
    columns : (title, table) pairs; a SimulatedTable shows its expected per-wire
        statistics and expected RMS
    reference : if given, a last line with each column's RMS over the reference's
        3 x S numbers (simulated minus reference)
    """
    shapes: list[str] = []
    for _, t in columns:
        for s in (t.shapes if isinstance(t, ErrorTable) else t.shapes):
            if s not in shapes:
                shapes.append(s)
    head = "Shape".ljust(8) + "".join(f"| {title[:_CELL - 1]:<{_CELL - 1}}"
                                      for title, _ in columns)
    sub = " " * 8 + "".join(
        f"| {'min-max     mean' + ('  RMS' if isinstance(t, SimulatedTable) else ''):<{_CELL - 1}}"
        for _, t in columns)
    lines = [head, sub, "-" * len(head)]
    for s in shapes:
        lines.append(s.ljust(8) + "".join(f"| {_cells(t, s)[:_CELL - 1]}" for _, t in columns))
    avg = []
    for _, t in columns:
        table = t.expected_table() if isinstance(t, SimulatedTable) else t
        avg.append(f"| {'--          ' + f'{table.overall_mean:4.2f}':<{_CELL - 1}}")
    lines.append("-" * len(head))
    lines.append("Average".ljust(8) + "".join(avg))
    if reference is not None:
        cells = []
        for _, t in columns:
            if t is reference:
                cells.append(f"| {'--':<{_CELL - 1}}")
                continue
            try:
                cells.append(f"| {f'{table_rms(t, reference):4.2f}':<{_CELL - 1}}")
            except InvalidValueError:  # a column without the reference's rows
                cells.append(f"| {'n/a':<{_CELL - 1}}")
        lines.append("vs ref".ljust(8) + "".join(cells)
                     + "  <- RMS [mm] over the reference's 12 numbers")
    return "\n".join(lines)


def format_fit(fit: NoiseFit) -> str:
    """The fitted sigmas, residual, ordering verdict and the paper's percentiles."""
    lines = []
    for p, v, se, b in zip(fit.parameters, fit.values, fit.std_errors, fit.at_bound,
                           strict=True):
        unit, scale = ("deg", math.degrees) if p.endswith("_rad") else ("mm", float)
        label = p.removesuffix("_rad").removesuffix("_mm")  # the unit is printed after
        # a standard error larger than the value says the table does not pin it down
        se_txt = (" (s.e. n/a)" if not np.isfinite(se) else
                  f" +/- {scale(se):.3g} {unit}" if abs(se) <= abs(v) else
                  f" (not identifiable from the table: s.e. {scale(se):.3g} {unit})")
        lines.append(f"  {label:<20s} = {scale(v):7.3f} {unit}{se_txt}"
                     + ("  [at bound]" if b else ""))
    n = fit.noise
    if fit.jacobian_cosine is not None:
        lines.append(f"  (s.e. from the Jacobian, s^2 = RSS/(m-p); cosine between the two "
                     f"parameters' Jacobian columns {fit.jacobian_cosine:+.3f}: near +/-1 "
                     "means Table I cannot tell them apart)")
    lines.append(f"  fixed: wire_theta_sigma = {math.degrees(n.wire_theta_sigma_rad):.3f} deg, "
                 f"feed_sigma = {n.feed_sigma_mm:.3f} mm")
    lines.append(f"  residual RMS over {fit.residuals_mm.size} numbers = "
                 f"{fit.residual_rms_mm:.3f} mm  ({fit.n_evaluations} MC evaluations, "
                 f"{fit.table.n_wires} wires/shape; {fit.message})")
    order = fit.table.ordering()
    if order.get("available"):
        e, p = order["expected"], order["probability_one_wire_per_shape"]
        lines.append(f"  ordering (expected table): C lowest mean {e['C_lowest_mean']}, "
                     f"C lowest max {e['C_lowest_max']}, S highest max {e['S_highest_max']} "
                     f"(lowest mean: {e['lowest_mean_shape']}, highest max: "
                     f"{e['highest_max_shape']})")
        lines.append(f"  P(one wire per shape shows all three) = {p['all_three']:.3f}")
    pct = fit.table.percentiles_of(fit.target)
    lines.append("  paper's value as a percentile of the simulated per-wire statistic:")
    for shape in fit.target.shapes:
        vals = ", ".join(f"{stat} {100 * pct[f'{shape}.{stat}']:5.1f}%"
                         for stat in ("min", "max", "mean"))
        lines.append(f"    {shape:<7s} {vals}")
    return "\n".join(lines)
