"""The rod alone: exact derivatives, a cantilever against beam theory and the elastica."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_bvp

from navigation import DistanceField, SimSettings, WireInVessel, field_from_tubes, wire_model
from navigation._rod import assemble, energy
from plancore.mechanics import WireMechanics

EI = 47.0
L = 20.0


def _mech(ei_tip=EI, ei_shaft=EI, friction=0.0) -> WireMechanics:
    return WireMechanics(0.64, 20.0, ei_shaft, ei_tip, ei_shaft / 1.3, ei_tip / 1.3, friction,
                         5.0)


def _cantilever(load_n: float, piece_mm: float = 0.5) -> np.ndarray:
    """Distal end of a straight clamped wire of length L under a tip load along x."""
    model = wire_model(np.array([[0, 0, 0], [0, 0, L]], float), _mech(),
                       tip_piece_mm=piece_mm, shaft_piece_mm=piece_mm, length_mm=2 * L)
    w = WireInVessel(model, DistanceField.free_space(), np.zeros(3), np.eye(3), 0.0,
                     SimSettings(start_mm=L))
    for f in np.linspace(0, load_n, 6)[1:]:  # load in steps: Newton from near the answer
        w.loads[:] = 0.0
        w.loads[0] = [f, 0.0, 0.0]
        w.resolve()
    assert w.eq.converged
    return w.tip


@pytest.mark.parametrize("load_n", [0.001, 0.01])
def test_cantilever_small_load_matches_beam_theory(load_n):
    # Euler-Bernoulli: delta = P L^3 / (3 EI), within 1 %
    x = _cantilever(load_n)[0]
    assert x == pytest.approx(load_n * L ** 3 / (3 * EI), rel=0.01)


def _elastica_tip_x(load_n: float) -> float:
    """Large-deflection cantilever: EI theta'' = -P cos(theta) (theta from the axis,
    theta(0) = 0, theta'(L) = 0), solved as a boundary value problem; x = int sin(theta)."""
    def rhs(s, y):
        return np.vstack([y[1], -load_n / EI * np.cos(y[0]), np.sin(y[0])])

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2]])

    s = np.linspace(0, L, 201)
    guess = np.vstack([0.3 * s / L, np.full_like(s, 0.01), 0.15 * s ** 2 / L])
    sol = solve_bvp(rhs, bc, s, guess, tol=1e-8, max_nodes=20000)
    assert sol.success
    return float(sol.sol(L)[2])


def test_cantilever_large_load_matches_elastica():
    ref = _elastica_tip_x(0.1)
    assert ref < 0.1 * L ** 3 / (3 * EI) * 0.95  # really beyond linear theory
    assert _cantilever(0.1)[0] == pytest.approx(ref, rel=0.01)


def _random_chain(rng: np.random.Generator, J: int):
    from scipy.spatial.transform import Rotation

    rest = np.stack([Rotation.from_rotvec(rng.normal(0, 0.2, 3)).as_matrix() for _ in range(J)])
    rest[0] = np.eye(3)
    lengths = rng.uniform(0.3, 1.2, J)
    piece = np.repeat(np.arange(J), 2)
    offset = np.concatenate([[0.0, 0.5 * l] for l in lengths])
    return rest, lengths, piece.astype(np.int64), offset


_TUBE = None


def _tube() -> DistanceField:
    global _TUBE
    if _TUBE is None:
        z = np.linspace(-5, 30, 351)
        _TUBE = field_from_tubes(np.c_[0 * z, 0 * z, z], np.full(len(z), 1.2),
                                 [np.arange(len(z))], spacing_mm=0.2)
    return _TUBE


@settings(max_examples=15)
@given(seed=st.integers(0, 10_000), J=st.integers(2, 12))
def test_gradient_and_hessian_are_exact(seed, J):
    # central differences of the energy and of the gradient, in contact with a tube wall
    rng = np.random.default_rng(seed)
    rest, lengths, piece, offset = _random_chain(rng, J)
    fld = _tube()
    kb = rng.uniform(5, 80, J)
    f_ext = rng.normal(0, 0.05, (len(piece), 3))
    args = (rest, lengths, np.eye(3), np.zeros(3), kb, kb / 1.3, piece, offset, f_ext,
            fld.blocks, fld.table, fld.origin, fld.spacing_mm, fld.outside_mm, 0.32, 200.0,
            0.02)
    q = rng.normal(0, 0.15, 3 * J)
    E, g, H, *_ = assemble(q, *args)
    assert energy(q, *args) == pytest.approx(E, rel=1e-12, abs=1e-12)
    eps = 1e-6
    eye = np.eye(3 * J)
    g_fd = np.array([(energy(q + eps * e, *args) - energy(q - eps * e, *args)) / (2 * eps)
                     for e in eye])
    H_fd = np.array([(assemble(q + eps * e, *args)[1] - assemble(q - eps * e, *args)[1])
                     / (2 * eps) for e in eye])
    scale_g = max(1.0, float(np.abs(g).max()))
    scale_h = max(1.0, float(np.abs(H).max()))
    assert np.abs(g_fd - g).max() <= 1e-5 * scale_g
    assert np.abs(H_fd - H).max() <= 1e-4 * scale_h
    assert np.abs(H - H.T).max() <= 1e-9 * scale_h
