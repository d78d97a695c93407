"""Many noisy executions of one command sequence at once, with common random numbers.

The implementation lives in :mod:`plancore.execution` (beside the noise model, so that
the executed-result prediction of :mod:`plancore.robust` needs nothing of the paper
validation); this module keeps the names where the paper validation imports them.
"""

from ..execution import (
    StandardDraws,
    bend_matrices,
    chain_points_batch,
    execute_batch,
    realise,
)

__all__ = ["StandardDraws", "bend_matrices", "chain_points_batch", "execute_batch", "realise"]
