"""The cross-check engine: the same wire pushed through the same tubes in MuJoCo (flex rod).

An independent engine installed from PyPI (``mujoco`` >= 4.1, a test extra, never a runtime
dependency: it is imported inside the functions here) simulates what
:func:`navigation.push_run` does, by other means:

- **The wire** is a 1D elastic flex (MuJoCo's discrete elastic rod: bending and torsion per
  interior vertex, ``k = EI / (l0 + l1)`` and ``GJ / (l0 + l1)``), vertices every
  ``edge_mm``, its reference shape the tip's rest shape (rest curvature held in the
  material frame). MuJoCo takes one Young's modulus per flex, so the shaft's ``EI`` is
  set through ``young`` and the tip's (and the torsion ``GJ`` of both) by rescaling the
  compiled per-vertex stiffness (``mjModel.flex_bending``). Edges are held at their
  length by the flex edge equality.
- **The catheter** is a straight frictionless square channel (clearance
  ``catheter_clearance_mm``) ending at the scene's clamp point; the wire starts straight
  inside it with ``start_mm`` out, as the production engine starts.
- **The push**: the wire's first edge is pinned to a base body driven along the clamp
  frame's z by a position servo (slide) and about it by another (hinge); the servo target
  advances at ``push_speed_mm_s`` and the wire is let settle for ``settle_s`` at the end.
  The roll is applied by building the rest shape turned to it (the base servo then holds
  the wire's material frame there).
- **The vessel** is a wall of convex ring pieces around the scene's centerline branches
  (:func:`navigation.crosscheck._walls.ring_pieces`), pieces reaching into another
  branch's lumen cut down and dropped at junctions; contact friction ``mechanics.friction``.

Units mm, N, s (mass in N s^2 / mm = 1000 kg); angles rad.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from plancore.mechanics import WireMechanics

from .._scene import NavigationScene
from .._wire import check_tip_points
from ._walls import WallPieces, lumen_depth, ring_pieces

# layout of one interior vertex's record in mjModel.flex_bending (MuJoCo 4.1, 1D elastic
# flex): vertex ids (prev, centre, next), pair, bending k, rest curvature (2), twist dof,
# twist k, rest twist
_BEND_RECORD = 10
_BEND_K = 4
_TWIST_K = 8


@dataclass(frozen=True)
class FlexSettings:
    """Settings of the MuJoCo model (mm, N, s).

    timestep_s : integrator step (``discrete`` integrator, Newton solver)
    push_speed_mm_s : how fast the base's servo target advances
    settle_s : time held still at the end of the push
    edge_mm : wire edge length (the tip's polyline vertices are kept as vertices)
    vertex_mass : mass of each wire vertex, N s^2 / mm (1e-9 = 1 mg)
    damping_s : Rayleigh damping of the rod's elasticity, s
    contact_solimp : contact impedance (the last value a width in mm)
    servo_kp_n_per_mm, servo_kv_n_s_per_mm, servo_force_n : the base's servos (the hinge
        servo uses the same numbers in N mm / rad)
    sectors, ring_mm, wall_mm : ring pieces around the lumen, along it, and their thickness
    min_piece_mm : smallest piece at junctions (pieces reaching into another lumen are cut
        down to this size, then dropped)
    catheter_clearance_mm : gap between the wire and the catheter channel
    start_mm : wire out of the catheter at the start (the production engine's start)
    sample_mm : tip trajectory sampling, mm of base travel
    """

    timestep_s: float = 2e-4
    push_speed_mm_s: float = 40.0
    settle_s: float = 0.1
    edge_mm: float = 1.0
    vertex_mass: float = 1e-9
    damping_s: float = 0.01
    contact_solimp: tuple[float, float, float] = (0.95, 0.99, 0.01)
    edge_solimp: tuple[float, float, float] = (0.999, 0.9999, 0.001)
    edge_timeconst_steps: float = 2.0
    servo_kp_n_per_mm: float = 2000.0
    servo_kv_n_s_per_mm: float = 9.0
    servo_force_n: float = 50.0
    sectors: int = 24
    ring_mm: float = 1.0
    wall_mm: float = 1.0
    min_piece_mm: float = 0.25
    catheter_clearance_mm: float = 0.01
    start_mm: float = 1.0
    sample_mm: float = 0.5


@dataclass
class FlexRun:
    """One MuJoCo push.

    wire : (k, 3) mm, the final wire from the base to the distal end (distal end last)
    tip : (3,) mm, the distal end at the end; inserted_mm : wire beyond the clamp point
    trajectory : (m, 4) [inserted mm, x, y, z] of the distal end during the push
    status, branch : ``scene.route.status`` of the final distal end and its branch name
    first_status : the first ``success`` or ``wrong_branch`` on the way (status, branch,
        inserted mm), or None
    max_outside_mm : deepest any wire vertex beyond the clamp went into the wall of the
        scene's tubes at the samples (the wire radius minus the vertex's depth inside the
        lumen; a leak check against the exact tubes, not the ring pieces the engine saw)
    peak_contact_n : largest wall contact normal force seen at the samples, N
    cpu_s, wall_s : process and wall time of the simulation (model build included)
    stats : model size and step count
    """

    wire: np.ndarray
    tip: np.ndarray
    inserted_mm: float
    trajectory: np.ndarray
    status: str
    branch: str
    first_status: tuple[str, str, float] | None
    max_outside_mm: float
    peak_contact_n: float
    cpu_s: float
    wall_s: float
    stats: dict = field(default_factory=dict)


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rest_polyline(tip_points: np.ndarray, total_mm: float, edge_mm: float) -> np.ndarray:
    """The wire's rest shape in the base frame, base (proximal) end first, (n, 3) mm.

    A straight shaft along +z of ``total_mm`` minus the tip length, then the tip polyline
    (its base at the shaft's end), every edge split into pieces of at most ``edge_mm``
    (the tip's vertices are kept, so its bends stay where they are).
    """
    tip = check_tip_points(tip_points)
    tip_len = float(np.sum(np.linalg.norm(np.diff(tip, axis=0), axis=1)))
    shaft = total_mm - tip_len
    if shaft < 2 * edge_mm:
        raise ValueError(f"wire of {total_mm:g} mm is shorter than its tip ({tip_len:g} mm)")
    n_shaft = int(np.ceil(shaft / edge_mm - 1e-9))
    pts = [np.array([0.0, 0.0, z]) for z in np.linspace(-shaft, 0.0, n_shaft + 1)[:-1]]
    for a, b in zip(tip[:-1], tip[1:], strict=True):
        k = max(int(np.ceil(np.linalg.norm(b - a) / edge_mm - 1e-9)), 1)
        pts.extend(a + (b - a) * (i / k) for i in range(k))
    pts.append(tip[-1])
    return np.asarray(pts)


def _fmt(values: np.ndarray) -> str:
    return " ".join(f"{v:.9g}" for v in np.asarray(values, float).ravel())


def _axes(R: np.ndarray) -> str:
    """MJCF ``xyaxes`` of a rotation (3, 3): its first two columns."""
    return _fmt(np.concatenate([R[:, 0], R[:, 1]]))


def scene_lines(scene: NavigationScene) -> list[tuple[np.ndarray, np.ndarray]]:
    """The scene's centerline branches as (points (m, 3) mm, radii (m,) mm)."""
    return [(np.asarray(b.points, float), np.asarray(b.radii, float))
            for b in scene.route.network.branches]


def scene_walls(scene: NavigationScene, settings: FlexSettings | None = None) -> WallPieces:
    """Ring pieces walling every branch of the scene's network."""
    st = settings or FlexSettings()
    return ring_pieces(scene_lines(scene), st.sectors, st.ring_mm, st.wall_mm,
                       min_piece_mm=st.min_piece_mm)


def _box_geoms(centers: np.ndarray, rotations: np.ndarray, halves: np.ndarray, extra: str
               ) -> list[str]:
    return [f'<geom type="box" pos="{_fmt(c)}" xyaxes="{_axes(R)}" size="{_fmt(h)}" '
            f'{extra}/>' for c, R, h in zip(centers, rotations, halves, strict=True)]


def _catheter(clamp_point: np.ndarray, frame: np.ndarray, length_mm: float, radius_mm: float,
              clearance_mm: float) -> list[str]:
    """Four boxes forming a square channel along the frame's z, ending at the clamp."""
    half_in = radius_mm + clearance_mm
    t = 0.25
    geoms = []
    for k in range(4):
        a = 0.5 * np.pi * k
        u = frame @ np.array([np.cos(a), np.sin(a), 0.0])
        w = np.cross(frame[:, 2], u)
        c = clamp_point - 0.5 * length_mm * frame[:, 2] + (half_in + t) * u
        R = np.stack([u, w, frame[:, 2]], axis=1)
        h = np.array([t, half_in + 2 * t, 0.5 * length_mm])
        geoms += _box_geoms(c[None], R[None], h[None],
                            'contype="0" conaffinity="1" friction="0 0 0" priority="1" '
                            'rgba=".3 .3 .8 .3"')
    return geoms


def _flexcomp_xml(points: np.ndarray, mechanics: WireMechanics, st: FlexSettings) -> str:
    """The wire as a 1D elastic flex, its first edge pinned to the enclosing body.

    ``young`` gives the shaft's EI with a circular section of the wire's radius
    (``I = pi r^4 / 4``); the tip's EI and both GJ are set after compiling
    (:func:`_set_stiffness`). Contacts: the wire's friction, ``solref`` of two steps.
    """
    r = mechanics.radius_mm
    young = mechanics.ei_shaft_n_mm2 / (np.pi * r**4 / 4.0)
    dt = st.timestep_s
    mu = mechanics.friction
    return f"""<flexcomp name="wire" type="direct" dim="1" point="{_fmt(points)}"
                radius="{r:.9g}" mass="{st.vertex_mass * len(points):.9g}">
        <pin id="0 1"/>
        <edge equality="true" solref="{st.edge_timeconst_steps * dt:.6g} 1"
              solimp="{_fmt(st.edge_solimp)}"/>
        <elasticity young="{young:.9g}" poisson="0" damping="{st.damping_s:g}"
                    section="circle"/>
        <contact selfcollide="none" contype="1" conaffinity="0" condim="3"
                 friction="{mu:g} 0 0" solref="{2 * dt:.6g} 1"
                 solimp="{_fmt(st.contact_solimp)}"/>
      </flexcomp>"""


def build_model_xml(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
                    roll_rad: float, insert_mm: float, settings: FlexSettings,
                    walls: WallPieces) -> tuple[str, np.ndarray, np.ndarray]:
    """The MJCF text, the rest polyline in the world (n, 3) and the start polyline (n, 3).

    The start shape is straight along the clamp's z with ``start_mm`` out of the clamp
    point; the rest shape is the wire's shape turned by the roll, its proximal edge on the
    start shape's (where the base holds it).
    """
    st = settings
    total = insert_mm + st.start_mm + 4.0 * st.edge_mm + 2.0
    local = rest_polyline(tip_points, total, st.edge_mm)
    frame = np.asarray(scene.clamp_frame, float) @ _rz(roll_rad)
    clamp = np.asarray(scene.clamp_point, float)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(local, axis=0), axis=1))]
    z_start = arc - arc[-1] + st.start_mm
    start = clamp + z_start[:, None] * frame[:, 2]
    base_pos = start[0]
    rest = base_pos + (local - local[0]) @ frame.T
    # points in the base body's frame (base at the start pose, axes = roll-turned frame)
    pts_base = (rest - base_pos) @ frame
    r = mechanics.radius_mm
    # the catheter reaches from behind the base's start to the clamp
    cath_len = float(arc[-1]) + 2.0
    mu = mechanics.friction
    dt = st.timestep_s
    solref = f"{2 * dt:.6g} 1"
    solimp = _fmt(st.contact_solimp)
    wall_geoms = _box_geoms(walls.centers, walls.rotations, walls.half_sizes,
                            f'contype="0" conaffinity="1" friction="{mu:g} 0 0" '
                            'rgba=".8 .3 .3 .25"')
    cath = _catheter(clamp, frame, cath_len, r, st.catheter_clearance_mm)
    servo = (f'kp="{st.servo_kp_n_per_mm:g}" kv="{st.servo_kv_n_s_per_mm:g}" '
             f'forcerange="{-st.servo_force_n:g} {st.servo_force_n:g}"')
    xml = f"""<mujoco model="crosscheck">
  <compiler autolimits="true"/>
  <option timestep="{dt:.6g}" integrator="discrete" solver="Newton" gravity="0 0 0"
          tolerance="1e-10" iterations="100"/>
  <size memory="64M"/>
  <default><geom solref="{solref}" solimp="{solimp}" condim="3"/></default>
  <worldbody>
    {chr(10).join(wall_geoms)}
    {chr(10).join(cath)}
    <body name="base" pos="{_fmt(base_pos)}" xyaxes="{_axes(frame)}">
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-6 1e-6 1e-6"/>
      <joint name="feed" type="slide" axis="0 0 1"/>
      <joint name="roll" type="hinge" axis="0 0 1"/>
      {_flexcomp_xml(pts_base, mechanics, st)}
    </body>
  </worldbody>
  <actuator>
    <position name="feed" joint="feed" {servo}/>
    <position name="roll" joint="roll" {servo}/>
  </actuator>
</mujoco>"""
    return xml, rest, start


def _set_stiffness(model, local: np.ndarray, mechanics: WireMechanics) -> None:
    """Per-vertex bending and twist stiffness: shaft or tip EI, GJ over (l0 + l1)."""
    bend = model.flex_bending
    count = int(round(bend[0])) if len(bend) else 0
    if len(bend) != 1 + _BEND_RECORD * count:
        raise RuntimeError("unexpected flex_bending layout: the cross-check was written for "
                           "MuJoCo 4.1's 1D elastic flex")
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(local, axis=0), axis=1))]
    sigma = arc[-1] - arc  # from the distal end
    for i in range(count):
        rec = 1 + _BEND_RECORD * i
        v0, v, v1 = (int(round(bend[rec + k])) for k in range(3))
        span = arc[v1] - arc[v0]
        tip = sigma[v] <= mechanics.tip_length_mm + 1e-9
        ei = mechanics.ei_tip_n_mm2 if tip else mechanics.ei_shaft_n_mm2
        gj = mechanics.gj_tip_n_mm2 if tip else mechanics.gj_shaft_n_mm2
        bend[rec + _BEND_K] = ei / span
        bend[rec + _TWIST_K] = gj / span


def mujoco_push_run(scene: NavigationScene, tip_points: np.ndarray, mechanics: WireMechanics,
                    roll_rad: float, insert_mm: float, settings: FlexSettings | None = None,
                    walls: WallPieces | None = None) -> FlexRun:
    """Push the wire ``insert_mm`` into the scene at proximal roll ``roll_rad`` in MuJoCo.

    Parameters
    ----------
    scene : the tubes (their centerline branches and radii become ring-piece walls; the
        clamp point and frame the catheter exit)
    tip_points : (m, 3) mm, the tip's rest shape in the base frame (base first, +z shaft)
    mechanics : stiffness, diameter, friction
    roll_rad : proximal roll (the tip then bends towards ``clamp_frame @ Rz(roll) @ -y``
        for a tip bending towards -y at roll 0)
    insert_mm : wire fed beyond the clamp point at the end (the production engine's
        inserted length), mm
    settings : numerical settings; walls : ring pieces (built from the scene if None)

    Returns
    -------
    FlexRun
    """
    import mujoco  # noqa: PLC0415  (test extra, not a runtime dependency)

    st = settings or FlexSettings()
    t_cpu, t_wall = time.process_time(), time.perf_counter()
    walls = walls if walls is not None else scene_walls(scene, st)
    feed_total = insert_mm - st.start_mm
    xml, rest, start = build_model_xml(scene, tip_points, mechanics, roll_rad, insert_mm, st,
                                       walls)
    model = mujoco.MjModel.from_xml_string(xml)
    frame = np.asarray(scene.clamp_frame, float) @ _rz(roll_rad)
    _set_stiffness(model, (rest - rest[0]) @ frame, mechanics)
    data = mujoco.MjData(model)
    _place(model, data, rest, start, frame)
    mujoco.mj_forward(model, data)
    clamp, z = np.asarray(scene.clamp_point, float), frame[:, 2]
    feed = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "feed")
    steps_push = int(np.ceil(feed_total / (st.push_speed_mm_s * st.timestep_s)))
    n_steps = steps_push + int(np.ceil(st.settle_s / st.timestep_s))
    sample_every = max(int(round(st.sample_mm / (st.push_speed_mm_s * st.timestep_s))), 1)
    lines = scene_lines(scene)
    traj: list[list[float]] = []
    first: tuple[str, str, float] | None = None
    peak, outside = 0.0, -np.inf
    leak_at = (0, 0.0)
    for step in range(n_steps):
        data.ctrl[feed] = min(step + 1, steps_push) / steps_push * feed_total
        mujoco.mj_step(model, data)
        if step % sample_every and step != n_steps - 1:
            continue
        p = data.flexvert_xpos.copy()
        if not np.all(np.isfinite(p)):
            raise RuntimeError(f"the MuJoCo run diverged at t = {data.time:.4f} s")
        s_in = _inserted(p, clamp, z)
        traj.append([s_in, *p[-1]])
        status, where = scene.route.status(p[-1])
        if first is None and status != "en_route":
            first = (status, where["branch_name"], s_in)
        free = np.nonzero((p - clamp) @ z > 0.0)[0]
        leak = mechanics.radius_mm - lumen_depth(p[free], lines)
        if len(free) and leak.max() > outside:
            outside = float(leak.max())
            leak_at = (int(len(p) - 1 - free[int(np.argmax(leak))]), s_in)
        peak = max(peak, _wall_force(model, data, len(walls)))
    wire = data.flexvert_xpos.copy()
    status, where = scene.route.status(wire[-1])
    edges = np.linalg.norm(np.diff(wire, axis=0), axis=1)
    rest_edges = np.linalg.norm(np.diff(rest, axis=0), axis=1)
    return FlexRun(wire, wire[-1].copy(), _inserted(wire, clamp, z), np.asarray(traj), status,
                   where["branch_name"], first, outside, peak,
                   time.process_time() - t_cpu, time.perf_counter() - t_wall,
                   {"vertices": len(wire), "wall_pieces": len(walls),
                    "dropped_pieces": walls.dropped, "steps": n_steps, "nv": int(model.nv),
                    "edge_strain_max": float(np.abs(edges / rest_edges - 1.0).max()),
                    "leak_vertex_from_distal": leak_at[0], "leak_inserted_mm": leak_at[1]})


def _place(model, data, rest: np.ndarray, start: np.ndarray, frame: np.ndarray) -> None:
    """Set the vertices' slides so the wire lies on ``start`` (its reference is ``rest``).

    The vertex bodies are children of the base, so their slides run along its axes (the
    columns of ``frame``); the pinned vertices sit on the base itself.
    """
    f = 0
    lo = model.flex_vertadr[f]
    bodies = model.flex_vertbodyid[lo:lo + model.flex_vertnum[f]]
    for i, b in enumerate(bodies):
        if model.body_jntnum[b] != 3:  # pinned to the base
            continue
        adr = model.jnt_qposadr[model.body_jntadr[b]]
        data.qpos[adr:adr + 3] = frame.T @ (start[i] - rest[i])


def _inserted(p: np.ndarray, clamp: np.ndarray, z: np.ndarray) -> float:
    """Wire length beyond the clamp plane (mm) of polyline ``p`` (base first)."""
    beyond = (p - clamp) @ z > 0.0
    if not beyond.any():
        return 0.0
    k = int(np.argmax(beyond))
    back = p[k - 1] if k > 0 else p[k]
    a, b = (back - clamp) @ z, (p[k] - clamp) @ z
    t = a / (a - b) if a < 0.0 < b else 0.0
    crossing = back + t * (p[k] - back)
    return float(np.linalg.norm(p[k] - crossing)
                 + np.linalg.norm(np.diff(p[k:], axis=0), axis=1).sum())


def _wall_force(model, data, n_wall_geoms: int) -> float:
    """Largest normal force (N) of a contact with a wall piece (geoms 0 .. n - 1)."""
    import mujoco  # noqa: PLC0415

    best = 0.0
    f6 = np.zeros(6)
    for c in range(data.ncon):
        con = data.contact[c]
        if not any(0 <= g < n_wall_geoms for g in con.geom):
            continue
        mujoco.mj_contactForce(model, data, c, f6)
        best = max(best, float(f6[0]))
    return best


def cantilever_deflection_mm(mechanics: WireMechanics, length_mm: float, load_n: float,
                             settings: FlexSettings | None = None,
                             settle_s: float = 0.3) -> float:
    """Tip deflection (mm) of the MuJoCo rod clamped at one end, loaded at the other.

    A straight wire along +z from the clamp (z = 0) to ``length_mm``, its distal
    ``mechanics.tip_length_mm`` with the tip's stiffness, a transverse force ``load_n``
    (N, along +x) on the distal vertex, no gravity, no walls; the deflection after
    ``settle_s`` s. The pinned first edge straddles the clamp (its midpoint at z = 0,
    where a pinned DER edge clamps), so the clamp is where beam theory puts it.
    """
    import mujoco  # noqa: PLC0415

    st = settings or FlexSettings()
    h = st.edge_mm
    z = np.r_[np.arange(-0.5 * h, length_mm - 1e-9, h), length_mm]
    pts = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
    xml = f"""<mujoco model="cantilever">
  <option timestep="{st.timestep_s:.6g}" integrator="discrete" solver="Newton"
          gravity="0 0 0" tolerance="1e-10"/>
  <worldbody>
    <body name="clamp">
      {_flexcomp_xml(pts, mechanics, st)}
    </body>
  </worldbody>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    _set_stiffness(model, pts, mechanics)
    data = mujoco.MjData(model)
    distal = model.flex_vertbodyid[model.flex_vertadr[0] + len(pts) - 1]
    data.xfrc_applied[distal, 0] = load_n
    for _ in range(int(np.ceil(settle_s / st.timestep_s))):
        mujoco.mj_step(model, data)
    return float(data.flexvert_xpos[len(pts) - 1, 0])
