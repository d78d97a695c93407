"""The built-in centerline extraction (no VMTK needed), after VMTK's method.

Steps: cap the ports with centre-point fans; Delaunay-tetrahedralize the vertices;
keep the circumcentres inside by generalized winding number; join them through shared
tetrahedron faces; from the inlet's pole, Dijkstra with edge cost length / r^2 (r the
sphere radius), which keeps paths on the medial axis; take the tree paths to every
other port's pole and the ring closures; split the union into branches; resample, smooth
lightly (Gaussian, width a fraction of the branch's median radius, ends pinned) and
measure each point's distance to the wall (the maximum inscribed sphere radius).
"""

from __future__ import annotations

import sys

import numpy as np
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .._errors import CenterlineError
from ..mesh import VesselMesh
from ._network import Branch, CenterlineNetwork, Node
from ._smooth import drop_repeats, resample, smooth_pinned, surface_distance
from ._tree import chains_of_union, ring_closures, shortest_path_tree, tree_path
from ._voronoi import VoronoiGraph, interior_voronoi

DEFAULT_SPACING_MM = 0.2
# smoothing width as a fraction of the branch's median radius (light: bias ~ sigma^2/2R)
DEFAULT_SMOOTHING = 0.2
# a ring path whose new part runs this close (fraction of r) to known branches is a
# duplicate of a ring already found
_DUPLICATE_RING_FRACTION = 0.5


def central_node(graph: VoronoiGraph, point: np.ndarray, tree: cKDTree, k: int = 64) -> int:
    """The Voronoi node that best stands for a point in the lumen or on its wall.

    Among the nearest nodes, the one maximizing ``radius - 0.5 * distance``: a point on
    the axis wins over the many small spheres hugging the wall next to the point.
    """
    k = min(k, len(graph.centres))
    d, idx = tree.query(np.asarray(point, dtype=float), k=k)
    idx = np.atleast_1d(idx)
    d = np.atleast_1d(d)
    score = graph.radii[idx] - 0.5 * d
    return int(idx[int(np.argmax(score))])


def _prune_seed_stubs(paths: list[np.ndarray], seed_nodes: set[int], graph: VoronoiGraph
                      ) -> tuple[list[np.ndarray], set[int]]:
    """Drop the short spurs that seeds placed along a vessel (not at its end) grow.

    A landmark in the middle of a vessel (the PComm's on a closed surface) is a seed like
    the ones at the vessel ends, and its minimal path leaves the centerline for a stub
    shorter than the lumen's radius that would count as a bifurcation. A seed path whose
    part off every other path is shorter than the radius where it leaves them is cut
    there; the landmark then names the nearest centerline point, as on an open mesh.

    Returns the paths and the seed nodes that were cut off.
    """
    out = list(paths)
    passing: set[int] = set()
    for i, p in enumerate(out):
        if len(p) < 2 or int(p[-1]) not in seed_nodes:
            continue
        others = set().union(*(set(q.tolist()) for j, q in enumerate(out) if j != i))
        on = [k for k in range(len(p)) if int(p[k]) in others]
        if not on:
            continue
        j = on[-1]
        tail = graph.centres[p[j:]]
        length = float(np.linalg.norm(np.diff(tail, axis=0), axis=1).sum())
        if length < graph.radii[p[j]]:
            out[i] = p[:j + 1]
            passing.add(int(p[-1]))
    return out, passing


def _progress(enabled: bool, total: int):
    from tqdm import tqdm  # noqa: PLC0415 - only when progress is wanted

    # disable=None: tqdm shows the bar only when stderr is a terminal (not in a pipe/log)
    return tqdm(total=total, desc="centerlines", unit="step", file=sys.stderr,
                disable=None if enabled else True, leave=False)


def extract_voronoi(vessel: VesselMesh, *, inlet: int | None = None,
                    seeds: list[np.ndarray] | None = None,
                    spacing_mm: float = DEFAULT_SPACING_MM,
                    smoothing: float = DEFAULT_SMOOTHING,
                    progress: bool = False) -> CenterlineNetwork:
    """Centerlines of ``vessel`` between all its ports (and extra seed points).

    Parameters
    ----------
    vessel : VesselMesh
    inlet : port index to start from (default: port0, the largest)
    seeds : extra end points (3,) mm, e.g. landmarks on a capped mesh without ports
    spacing_mm : output point spacing along each branch, mm
    smoothing : Gaussian width as a fraction of each branch's median radius

    Returns
    -------
    CenterlineNetwork (backend "voronoi")

    Raises
    ------
    CenterlineError
        When the mesh has fewer than two ends (ports plus seeds), or no interior.
    """
    seeds = [np.asarray(s, dtype=float) for s in (seeds or [])]
    if len(vessel.ports) + len(seeds) < 2:
        raise CenterlineError(f"{vessel.source}: {len(vessel.ports)} open vessel end(s) found; "
                              "centerlines need at least two ends: open the cut ends of the "
                              "mesh, or give landmarks at the vessel ends (--landmarks)")
    if inlet is not None and not 0 <= inlet < len(vessel.ports):
        raise CenterlineError(f"inlet port{inlet} does not exist; the mesh has ports "
                              f"port0..port{len(vessel.ports) - 1}")
    bar = _progress(progress, 4)
    vc, fc, caps = vessel.capped()
    graph = interior_voronoi(vc, fc)
    bar.update(2)
    cost = graph.cost_matrix()
    tree = cKDTree(graph.centres)
    ends: list[tuple[int, int | None]] = []  # (node, port index)
    for i, port in enumerate(vessel.ports):
        node = graph.pole_of_point(int(caps[i]))
        if node < 0:
            node = central_node(graph, port.centre - port.radius * port.normal, tree)
        ends.append((node, port.index))
    for s in seeds:
        ends.append((central_node(graph, s, tree), None))
    _, comp = connected_components(cost, directed=False)
    paths: list[np.ndarray] = []
    start_port = 0 if inlet is None else inlet
    roots = []
    order = sorted(range(len(ends)), key=lambda i: (ends[i][1] != start_port, i))
    done_comp: set[int] = set()
    for i in order:
        root, _ = ends[i]
        if comp[root] in done_comp:
            continue
        done_comp.add(int(comp[root]))
        roots.append(root)
        dist, pred = shortest_path_tree(cost, root)
        members = [n for n, _ in ends if comp[n] == comp[root] and n != root]
        for n in members:
            paths.append(tree_path(pred, n))
        known = set(np.concatenate(paths).tolist()) if paths else {root}
        for u, v in ring_closures(cost, graph.edges, graph.lengths, graph.radii, dist, pred):
            ring = np.concatenate([tree_path(pred, u), tree_path(pred, v)[::-1]])
            new = np.array([n for n in ring.tolist() if n not in known], dtype=np.int64)
            if len(new) == 0:
                continue
            old = np.array(sorted(known), dtype=np.int64)
            d_old, j = cKDTree(graph.centres[old]).query(graph.centres[new])
            rel = d_old / np.maximum(graph.radii[old[j]], 1e-12)
            if rel.max() < 1.0 or np.mean(rel < _DUPLICATE_RING_FRACTION) > 0.5:
                # the new part runs along known branches: a duplicate, not a ring
                continue
            paths.append(ring)
            known |= set(new.tolist())
    seed_nodes = {n for n, port in ends if port is None} - set(roots)
    paths, passing = _prune_seed_stubs(paths, seed_nodes, graph)
    bar.update(1)
    terminals = ({n for n, _ in ends} | set(roots)) - passing
    chains = chains_of_union(paths, terminals)
    node_ids: dict[int, int] = {}
    nodes: list[Node] = []
    port_of = {n: p for n, p in ends if p is not None}

    def node_for(v: int) -> int:
        if v not in node_ids:
            node_ids[v] = len(nodes)
            nodes.append(Node(len(nodes), graph.centres[v].copy(), port_of.get(v)))
        return node_ids[v]

    shaped: list[tuple[int, int, np.ndarray]] = []
    for chain in chains:
        raw = drop_repeats(graph.centres[chain])
        if len(raw) < 2:
            continue
        total = float(np.linalg.norm(np.diff(raw, axis=0), axis=1).sum())
        sigma = min(smoothing * float(np.median(graph.radii[chain])), total / 6.0)
        pts, _ = resample(smooth_pinned(raw, sigma), spacing_mm)
        pts[0], pts[-1] = raw[0], raw[-1]
        shaped.append((node_for(int(chain[0])), node_for(int(chain[-1])), pts))
    # one distance query for all points: building the surface's search tree dominates
    all_rad, _ = surface_distance(np.vstack([p for _, _, p in shaped]), vessel.vertices,
                                  vessel.faces) if shaped else (np.empty(0), None)
    branches: list[Branch] = []
    k = 0
    for a, b, pts in shaped:
        branches.append(Branch(len(branches), a, b, pts, all_rad[k:k + len(pts)]))
        k += len(pts)
    bar.update(1)
    bar.close()
    if not branches:
        raise CenterlineError(f"{vessel.source}: no centerline found between the vessel ends")
    return CenterlineNetwork(nodes, branches, list(vessel.ports), start_port, "voronoi")
