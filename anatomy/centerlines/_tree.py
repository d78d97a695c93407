"""Minimal paths on the Voronoi graph: one shortest-path tree per connected piece, the
paths to every port, the ring closures (the Circle of Willis is a ring), and the union
of it all split into chains between junctions and ends.

A shortest-path tree makes paths to different ports share their common part exactly,
so the branch points fall where the routes part. A ring shows up as a graph edge whose
two ends are reached around the ring from opposite sides: the tree path between them
(through their lowest common ancestor) is long compared with the vessel radius. Per
ring, the closing edge of least total cost gives the ring's centerline.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

# a non-tree edge closes a ring when the tree path between its ends is longer than
# this many times the largest sphere radius at its ends and their common ancestor
RING_LENGTH_FACTOR = 12.0


def shortest_path_tree(cost: sp.csr_matrix, source: int) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra from ``source``: cost to each node (inf if unreached) and predecessor (-1)."""
    dist, pred = dijkstra(cost, directed=False, indices=int(source), return_predecessors=True)
    pred = np.where(pred < 0, -1, pred).astype(np.int64)
    return dist, pred


def tree_path(pred: np.ndarray, target: int) -> np.ndarray:
    """Node ids from the tree's root to ``target``."""
    out = [int(target)]
    while pred[out[-1]] >= 0:
        out.append(int(pred[out[-1]]))
    return np.array(out[::-1], dtype=np.int64)


def _lifting(parent: np.ndarray, step: np.ndarray) -> tuple[list[np.ndarray], np.ndarray,
                                                              np.ndarray]:
    """Ancestor tables ``up[k]`` (2^k steps), path length to the root and depth."""
    up = [parent]
    acc_len = step.copy()
    acc_dep = (parent != np.arange(len(parent))).astype(np.int64)
    cur = parent
    for _ in range(64):
        nxt = cur[cur]
        acc_len = acc_len + acc_len[cur]
        acc_dep = acc_dep + acc_dep[cur]
        if np.array_equal(nxt, cur):
            break
        up.append(nxt)
        cur = nxt
    # after the loop cur maps every node to its root, and the accumulators hold the sums
    # over all ancestors: the first round adds one ancestor's value, round k adds 2^k
    return up, acc_len, acc_dep


def lowest_common_ancestors(up: list[np.ndarray], depth: np.ndarray, a: np.ndarray,
                            b: np.ndarray) -> np.ndarray:
    """Vectorized LCA by binary lifting; ``a`` and ``b`` must be in the same tree."""
    a, b = a.copy(), b.copy()
    swap = depth[a] < depth[b]
    a[swap], b[swap] = b[swap], a[swap]
    diff = depth[a] - depth[b]
    for k in range(len(up)):
        bit = ((diff >> k) & 1).astype(bool)
        a[bit] = up[k][a[bit]]
    for k in range(len(up) - 1, -1, -1):
        ua, ub = up[k][a], up[k][b]
        move = ua != ub
        a[move], b[move] = ua[move], ub[move]
    return np.where(a == b, a, up[0][a])


def ring_closures(cost: sp.csr_matrix, edges: np.ndarray, lengths: np.ndarray,
                  radii: np.ndarray, dist: np.ndarray, pred: np.ndarray) -> list[tuple[int, int]]:
    """Closing edges ``(u, v)`` of the rings of one shortest-path tree, best first.

    Parameters
    ----------
    cost : the graph's cost matrix (to cluster candidates by adjacency)
    edges : (e, 2) int; lengths : (e,) float, mm; radii : (n,) float, mm
    dist, pred : from :func:`shortest_path_tree`
    """
    n = len(radii)
    reached = np.isfinite(dist)
    idx = np.arange(n)
    parent = np.where(pred >= 0, pred, idx)
    parent = np.where(reached, parent, idx)
    pos_step = np.zeros(n)
    # geometric step length to the parent, from the edge list
    e_u, e_v = edges[:, 0], edges[:, 1]
    is_tree_uv = parent[e_u] == e_v
    is_tree_vu = parent[e_v] == e_u
    pos_step[e_u[is_tree_uv]] = lengths[is_tree_uv]
    pos_step[e_v[is_tree_vu]] = lengths[is_tree_vu]
    up, path_len, depth = _lifting(parent, pos_step)
    cand = reached[e_u] & reached[e_v] & ~is_tree_uv & ~is_tree_vu
    cu, cv, cl = e_u[cand], e_v[cand], lengths[cand]
    if len(cu) == 0:
        return []
    lca = lowest_common_ancestors(up, depth, cu, cv)
    tree_len = path_len[cu] + path_len[cv] - 2.0 * path_len[lca]
    scale = np.maximum(np.maximum(radii[cu], radii[cv]), radii[lca])
    ring = tree_len > RING_LENGTH_FACTOR * scale
    if not ring.any():
        return []
    cu, cv, cl = cu[ring], cv[ring], cl[ring]
    nodes = np.unique(np.concatenate([cu, cv]))
    # cluster candidate edges by adjacency of their end nodes in the Voronoi graph
    sub = cost[nodes][:, nodes]
    _, lab = connected_components(sub, directed=False)
    label_of = np.full(n, -1)
    label_of[nodes] = lab
    r_uv = np.sqrt(radii[cu] * radii[cv])
    total = dist[cu] + dist[cv] + cl / np.maximum(r_uv, 1e-12) ** 2
    best: dict[int, tuple[float, int, int]] = {}
    for t, u, v in zip(total.tolist(), cu.tolist(), cv.tolist(), strict=True):
        key = int(label_of[u])
        if key not in best or t < best[key][0]:
            best[key] = (t, u, v)
    return [(u, v) for _, u, v in sorted(best.values())]


def chains_of_union(paths: list[np.ndarray], terminals: set[int]) -> list[np.ndarray]:
    """Split the union of node paths into chains between junctions and terminals.

    Parameters
    ----------
    paths : node-id sequences (consecutive ids are adjacent)
    terminals : nodes that must end chains (ports), even where the degree is 2
    """
    adj: dict[int, set[int]] = {}
    for p in paths:
        for a, b in zip(p[:-1].tolist(), p[1:].tolist(), strict=True):
            if a == b:
                continue
            adj.setdefault(a, set()).add(b)
            adj.setdefault(b, set()).add(a)
    special = {v for v, nb in adj.items() if len(nb) != 2} | (set(terminals) & set(adj))
    seen: set[tuple[int, int]] = set()
    chains: list[np.ndarray] = []

    def walk(start: int, first: int) -> None:
        chain = [start, first]
        seen.add((start, first))
        seen.add((first, start))
        prev, cur = start, first
        while cur not in special:
            nxt = next(x for x in adj[cur] if x != prev)
            seen.add((cur, nxt))
            seen.add((nxt, cur))
            chain.append(nxt)
            prev, cur = cur, nxt
        chains.append(np.array(chain, dtype=np.int64))

    for s in sorted(special):
        for nb in sorted(adj[s]):
            if (s, nb) not in seen:
                walk(s, nb)
    # a ring with no junction or terminal on it (not expected): cut it anywhere
    for a in sorted(adj):
        for b in sorted(adj[a]):
            if (a, b) not in seen:
                special.add(a)
                walk(a, b)
    return chains
