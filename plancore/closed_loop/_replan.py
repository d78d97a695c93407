"""Re-planning the segments not yet bent, with the bent part fixed as measured.

Given the target joints, the bent part ``D`` (segments 1..j, in the straight wire's
frame), the current estimate of this wire (bend per pinch, spread) and the remaining
commands as a warm start, find rolls and counts of segments j+1..n that minimise the
**expected** squared joint error of the finished tip,

    E ||p - t||^2  ~  ||p(phi, m) - t||^2 + sigma_p^2 sum_i m_i ||dp/dtheta_i||^2
                                         + sigma_r^2 sum_i ||dp/dphi_i||^2,

the deterministic error plus the variance the future pinches and rolls will add
(linearised). That second part is what makes a pinch near the base, whose scatter
swings the whole tip, cost more than one near the tip.

Method: batched Levenberg-Marquardt over the continuous rolls (forward-difference
Jacobians, every candidate in one numpy batch), then a local search over the integer
counts (every +/-1 move, each polished from the current rolls, the best taken while it
helps), then rolls onto the hardware grid. Warm started from the remaining plan, it
needs a few LM iterations; no IPOPT model is built.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..paper_validation._batch import bend_matrices
from ._chain import compose

_FD_STEP = 1e-6


@dataclass(frozen=True)
class ReplanResult:
    """Remaining commands and what they are expected to give.

    Attributes
    ----------
    rolls_rad : (r,) float, rad, segments j+1..n (on the roll grid)
    counts : (r,) int
    predicted_mm : (n+1, 3) float, mm, the finished tip predicted with these commands
    cost_mm2 : float, mm^2, deterministic sum of squared joint errors
    variance_mm2 : float, mm^2, the future-noise part of the expected cost
    evaluations : int, chain evaluations (batched rows)
    wall_time_s : float, s
    cpu_time_s : float, s, process CPU time (what the re-plan costs on an idle machine)
    """

    rolls_rad: np.ndarray
    counts: np.ndarray
    predicted_mm: np.ndarray
    cost_mm2: float
    variance_mm2: float
    evaluations: int
    wall_time_s: float
    cpu_time_s: float = 0.0

    @property
    def expected_mm2(self) -> float:
        return self.cost_mm2 + self.variance_mm2


class _Problem:
    def __init__(self, target: np.ndarray, distal: np.ndarray, feeds: np.ndarray,
                 theta: float, sigma_p: float, sigma_r: float, last_only: bool = False) -> None:
        self.last_only = last_only
        self.target = target
        self.distal = distal
        self.feeds = feeds
        self.theta = theta
        self.sigma_p = sigma_p
        self.sigma_r = sigma_r
        self.evaluations = 0

    def residuals(self, rolls: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """(B, r), (B, r) -> (B, 3n) joint residuals, mm."""
        self.evaluations += rolls.shape[0]
        pts = compose(rolls, counts * self.theta, self.feeds, self.distal)
        return (pts[:, 1:] - self.target[None, 1:]).reshape(rolls.shape[0], -1)

    def jac_rolls(self, rolls: np.ndarray, counts: np.ndarray,
                  r0: np.ndarray) -> np.ndarray:
        """(B, 3n, r) forward-difference Jacobian in the rolls."""
        b, r = rolls.shape
        pert = rolls[:, None, :] + _FD_STEP * np.eye(r)[None]
        res = self.residuals(pert.reshape(b * r, r), np.repeat(counts, r, axis=0))
        return ((res.reshape(b, r, -1) - r0[:, None, :]) / _FD_STEP).transpose(0, 2, 1)

    def variance(self, rolls: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """(B,) mm^2: the future pinches' and rolls' variance of the joint positions."""
        b, r = rolls.shape
        if r == 0 or (self.sigma_p == 0 and self.sigma_r == 0):
            return np.zeros(b)
        r0 = self.residuals(rolls, counts)
        out = np.zeros(b)
        # last_only: the segment bent last (at the base) is the one no later segment
        # can correct; the others' scatter is mostly taken out by the loop
        keep = np.zeros(r) if self.last_only else np.ones(r)
        keep[-1] = 1.0
        if self.sigma_r > 0:
            jr = self.jac_rolls(rolls, counts, r0)
            out += self.sigma_r**2 * np.sum(jr**2 * keep[None, None, :], axis=(1, 2))
        if self.sigma_p > 0:
            bends = counts * self.theta
            pert = bends[:, None, :] + _FD_STEP * np.eye(r)[None]
            self.evaluations += b * r
            pts = compose(np.repeat(rolls, r, axis=0), pert.reshape(b * r, r), self.feeds,
                          self.distal)
            res = (pts[:, 1:] - self.target[None, 1:]).reshape(b, r, -1)
            jt = (res - r0[:, None, :]) / _FD_STEP  # (B, r, 3n)
            out += self.sigma_p**2 * np.sum(keep * counts * np.sum(jt**2, axis=2), axis=1)
        return out


def _polish(prob: _Problem, rolls: np.ndarray, counts: np.ndarray,
            iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Batched LM over the rolls: (B, r) start -> rolls (B, r), cost (B,) mm^2."""
    rolls = rolls.copy()
    b, r = rolls.shape
    res = prob.residuals(rolls, counts)
    cost = np.sum(res**2, axis=1)
    if r == 0:
        return rolls, cost
    lam = np.full(b, 1e-3)
    active = np.ones(b, dtype=bool)
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        jac = prob.jac_rolls(rolls[idx], counts[idx], res[idx])
        a = np.einsum("bki,bkj->bij", jac, jac)
        g = np.einsum("bki,bk->bi", jac, res[idx])
        diag = np.einsum("bii->bi", a)
        damp = a + (lam[idx, None] * diag + 1e-9)[:, :, None] * np.eye(r)[None]
        step = -np.linalg.solve(damp, g[..., None])[..., 0]
        trial = rolls[idx] + step
        res_t = prob.residuals(trial, counts[idx])
        cost_t = np.sum(res_t**2, axis=1)
        better = cost_t < cost[idx]
        good = idx[better]
        rolls[good], res[good], cost[good] = trial[better], res_t[better], cost_t[better]
        lam[good] = np.maximum(lam[good] / 3, 1e-9)
        lam[idx[~better]] *= 5
        small = np.max(np.abs(step), axis=1) < 1e-7
        active[idx[small | (lam[idx] > 1e6)]] = False
    return rolls, cost


def replan_remaining(target_mm: np.ndarray, distal_mm: np.ndarray, feeds_mm: np.ndarray,
                     rolls0_rad: np.ndarray, counts0: np.ndarray, *, theta_rad: float,
                     max_pinches: int, sigma_p_rad: float = 0.0, sigma_r_rad: float = 0.0,
                     roll_step_rad: float = 0.0, lm_iterations: int = 12,
                     max_rounds: int = 4, last_only: bool = False) -> ReplanResult:
    """Re-plan segments j+1..n with the bent part ``distal_mm`` fixed.

    Parameters
    ----------
    target_mm : (n+1, 3) float, mm, the target joints, base first
    distal_mm : (j+1, 3) float, mm, bent part in the straight wire's frame (row 0 = bend
        point); ``[[0, 0, 0]]`` before the first bend
    feeds_mm : (r,) float, mm, lengths of segments j+1..n (segment j+1 first)
    rolls0_rad, counts0 : (r,) warm start (the remaining plan)
    theta_rad : float, rad, this wire's estimated bend per pinch
    max_pinches : int, M
    sigma_p_rad, sigma_r_rad : float, rad, pinch and roll scatter for the variance term
    roll_step_rad : float, rad, roll grid (0 = continuous)
    lm_iterations, max_rounds : effort of the roll polish and of the count search
    last_only : charge the variance of the last (base) segment only

    Returns
    -------
    ReplanResult
    """
    t0, c0 = time.perf_counter(), time.process_time()
    target = np.asarray(target_mm, dtype=float)
    distal = np.asarray(distal_mm, dtype=float)
    feeds = np.asarray(feeds_mm, dtype=float)
    r = feeds.size
    prob = _Problem(target, distal, feeds, float(theta_rad), float(sigma_p_rad),
                    float(sigma_r_rad), last_only)
    rolls = np.asarray(rolls0_rad, dtype=float).reshape(1, r).copy()
    counts = np.clip(np.asarray(counts0, dtype=float).reshape(1, r), 0, max_pinches)
    rolls, cost = _polish(prob, rolls, counts, lm_iterations)
    best_exp = float(cost[0] + prob.variance(rolls, counts)[0])
    for _ in range(max_rounds if r else 0):
        cand_c, cand_r = [], []
        for i in range(r):
            for d in (-1, 1):
                c = counts[0].copy()
                c[i] += d
                if not 0 <= c[i] <= max_pinches:
                    continue
                starts = [rolls[0]]
                if counts[0, i] == 0:  # a new bend: its plane is free, try both halves
                    flipped = rolls[0].copy()
                    flipped[i] += math.pi
                    starts.append(flipped)
                for s in starts:
                    cand_c.append(c)
                    cand_r.append(s)
        if not cand_c:
            break
        cc, cr = np.array(cand_c), np.array(cand_r)
        # screen every move with a short polish, then polish the most promising fully
        pr, pc = _polish(prob, cr, cc, min(3, lm_iterations))
        exp = pc + prob.variance(pr, cc)
        top = np.argsort(exp)[:3]
        pr, pc = _polish(prob, pr[top], cc[top], lm_iterations)
        cc = cc[top]
        exp = pc + prob.variance(pr, cc)
        k = int(np.argmin(exp))
        if exp[k] >= best_exp - 1e-12:
            break
        best_exp, rolls, counts = float(exp[k]), pr[k:k + 1], cc[k:k + 1]
    if roll_step_rad > 0 and r:
        rolls = np.round(rolls / roll_step_rad) * roll_step_rad
    wrapped = np.remainder(rolls + math.pi, 2 * math.pi) - math.pi
    res = prob.residuals(wrapped, counts)
    var = float(prob.variance(wrapped, counts)[0])
    pred = compose(wrapped, counts * prob.theta, feeds, distal)[0]
    return ReplanResult(wrapped[0], counts[0].astype(int), pred, float(np.sum(res**2)), var,
                        prob.evaluations, time.perf_counter() - t0, time.process_time() - c0)


def pinch_once(distal_mm: np.ndarray, roll_rad: float, theta_rad: float) -> np.ndarray:
    """The bent part after one more pinch of ``theta_rad`` at roll ``roll_rad``.

    The pinch bends at the bend point (row 0 of ``distal_mm``) about the in-plane axis
    ``(cos roll, sin roll, 0)`` of the straight wire's frame.
    """
    b = bend_matrices(np.array(roll_rad), np.array(theta_rad))
    return np.asarray(distal_mm, dtype=float) @ b.T


def pinch_batch(distal_mm: np.ndarray, rolls_rad: np.ndarray,
                thetas_rad: np.ndarray) -> np.ndarray:
    """:func:`pinch_once` for B (roll, bend) pairs: (j+1, 3) -> (B, j+1, 3) float, mm."""
    b = bend_matrices(np.asarray(rolls_rad, dtype=float), np.asarray(thetas_rad, dtype=float))
    return np.einsum("bij,kj->bki", b, np.asarray(distal_mm, dtype=float))
