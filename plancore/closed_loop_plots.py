"""Figures of the closed-loop benchmark (PNG): error along the wire, estimate converging.

matplotlib is imported inside the functions, drawn on an Agg canvas (see
:mod:`plancore._figures`); each function takes
:class:`~plancore.closed_loop.PairResult` objects, writes the PNG atomically and returns
its path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ._figures import new_figure, save_png
from .closed_loop import PairResult


def _grid(fig, count: int):
    cols = min(count, 3)
    rows = math.ceil(count / cols)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[count:]:
        ax.set_visible(False)
    return list(axes[:count])


def plot_error_along_wire(results: Sequence[PairResult], path: str | Path, *,
                          title: str = "") -> Path:
    """Per target: camera-plane e_k at the joints, open vs closed loop (mean, 5-95 %)."""
    fig = new_figure((4.2 * min(len(results), 3), 3.3 * math.ceil(len(results) / 3)))
    for ax, r in zip(_grid(fig, len(results)), results, strict=True):
        n = r.open_plane.shape[1]
        s = np.linspace(20.0 / n, 20.0, n) if n else np.zeros(0)
        seg = np.linalg.norm(np.diff(r.target_mm, axis=0), axis=1)
        s = np.cumsum(seg)
        for e, colour, name in ((r.open_plane, "tab:red", "open loop"),
                                (r.closed_plane, "tab:blue", "closed loop")):
            lo, hi = np.quantile(e, [0.05, 0.95], axis=0)
            ax.fill_between(s, lo, hi, color=colour, alpha=0.18, lw=0)
            ax.plot(s, e.mean(axis=0), color=colour, lw=1.8,
                    label=f"{name}: mean {e.mean():.3f} mm")
        ax.set_title(f"{r.label} ({r.n_wires} wires)", fontsize=9)
        ax.set_xlabel("arc length from the base [mm]")
        ax.set_ylabel("camera-plane error e_k [mm]")
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_png(fig, path)


def plot_estimate_convergence(results: Sequence[PairResult], path: str | Path, *,
                              title: str = "") -> Path:
    """Per target: estimate minus the wire's true bend per pinch after each segment."""
    fig = new_figure((4.2 * min(len(results), 3), 3.3 * math.ceil(len(results) / 3)))
    for ax, r in zip(_grid(fig, len(results)), results, strict=True):
        err = np.degrees(r.theta_trace_rad - r.true_theta_rad[:, None])
        k = np.arange(1, err.shape[1] + 1)
        lo, med, hi = np.quantile(err, [0.05, 0.5, 0.95], axis=0)
        ax.fill_between(k, lo, hi, color="tab:green", alpha=0.2, lw=0, label="5-95 % of wires")
        ax.plot(k, med, color="tab:green", lw=1.8, label="median")
        ax.plot(k, np.degrees(np.median(r.theta_sd_trace_rad, axis=0)), "k:", lw=1,
                label="posterior sd (median)")
        tol = math.degrees(r.prior_sd_rad / 3)
        ax.axhline(tol, color="grey", lw=0.8, ls="--")
        ax.axhline(-tol, color="grey", lw=0.8, ls="--", label="calibration half-width / 3")
        ax.axvline(err.shape[1] // 2, color="grey", lw=0.6)
        bound = ""
        if r.oracle_half_rad is not None:
            o_lo, o_hi = np.quantile(np.degrees(r.oracle_half_rad - r.true_theta_rad),
                                     [0.05, 0.95])
            ax.errorbar([err.shape[1] // 2 + 0.15], [0.5 * (o_lo + o_hi)],
                        yerr=[[0.5 * (o_hi - o_lo)]], color="tab:purple", capsize=3, lw=1.2,
                        label="bound: exact pinch bends, 5-95 %")
            bound = f" (bound {100 * r.oracle_converged_fraction():.0f} %)"
        ax.set_title(f"{r.label}: within tolerance at n/2 in "
                     f"{100 * r.converged_fraction():.0f} %{bound}", fontsize=9)
        ax.set_xlabel("segments bent")
        ax.set_ylabel("estimate - true bend per pinch [deg]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_png(fig, path)
