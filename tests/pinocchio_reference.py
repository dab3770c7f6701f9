"""Pinocchio as the independent reference of an imported robot: its own URDF parser, its own
merging of fixed joints and its own rigid-body algorithms (CRBA for Mbar, RNEA for the Coriolis
and gravity terms).

The platform's motion is the model's root joint, a composite of translations along x, y, z and a
rotation about z (the yaw-only platform of Remark 1), so its configuration and velocity vectors
are amgen's ``q`` and ``q_dot``. Used by ``tests/test_urdf.py`` (the bundled URDF robots) and by
``benchmarks/urdf_arms.py --check`` (example-robot-data's arms).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

QUANTITIES = ("Mbar", "Cbar_qdot", "gbar", "ee")


def value(term, values) -> float:
    """A description term (coefficient times factors) at the parameter ``values``."""
    v = float(term.coefficient)
    for f in term.factors:
        v *= math.pi if f == "pi" else values[f]
    return v


def rpy_matrix(pin, rpy, values) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*[value(t, values) for t in rpy])


def platform_model(pin, urdf: Path, dropped: frozenset[str] = frozenset()):
    """Pinocchio's model of ``urdf`` on the platform's root joint. ``dropped``: the links the
    import dropped (its warning names them), left out here too: the URDF is read by yourdfpy,
    those links and the joints to them removed, and written again for Pinocchio's parser."""
    root = pin.JointModelComposite()
    for joint in (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelPZ(), pin.JointModelRZ()):
        root.addJoint(joint)
    if not dropped:
        return pin.buildModelFromUrdf(str(urdf), root)
    import yourdfpy

    robot = yourdfpy.URDF.load(
        str(urdf), build_scene_graph=False, load_meshes=False, build_collision_scene_graph=False
    ).robot
    robot.links = [link for link in robot.links if link.name not in dropped]
    robot.joints = [j for j in robot.joints if j.child not in dropped]
    for link in robot.links:  # meshes play no part in the dynamics; their files need not exist
        link.visuals, link.collisions = [], []
    xml = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False).write_xml_string()
    return pin.buildModelFromXML(xml if isinstance(xml, str) else xml.decode(), root)


def set_parameters(pin, model, desc, values):
    """Pinocchio's model with amgen's parameter values: each body's inertia (Pinocchio keeps one
    per joint, fixed links merged into it, in the joint's frame: amgen's link frame) and each
    joint placement (translation: amgen's mount / next; rotation: the description's rpy)."""
    bodies = [desc.base_body] + [j.body for j in desc.joints]
    for i, body in enumerate(bodies, start=1):
        xx, yy, zz, xy, xz, yz = (value(t, values) for t in body.inertia)
        tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        com = np.array([value(t, values) for t in body.com])
        model.inertias[i] = pin.Inertia(values[body.mass], com, tensor)
    offsets = [desc.mount] + [j.next for j in desc.joints[:-1]]
    for i, (joint, offset) in enumerate(zip(desc.joints, offsets), start=2):
        placement = model.jointPlacements[i]
        placement.translation = np.array([value(t, values) for t in offset])
        placement.rotation = rpy_matrix(pin, joint.rpy, values)
        model.jointPlacements[i] = placement
    model.gravity.linear = np.array([0.0, 0.0, -values[desc.gravity]])
    return model


def configuration(model, q) -> np.ndarray:
    """Pinocchio's configuration vector at amgen's coordinates ``q``: a continuous joint's angle
    becomes its (cos, sin) pair (Pinocchio's unbounded revolute joints have nq = 2, nv = 1)."""
    out: list[float] = []
    for joint in model.joints[1:]:
        v = q[joint.idx_v : joint.idx_v + joint.nv]
        out.extend(v if joint.nq == joint.nv else (math.cos(v[0]), math.sin(v[0])))
    return np.array(out)


def relative(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


def compare(pin, model, desc, mod, values, rng, states: int) -> dict[str, float]:
    """Worst relative difference of each of :data:`QUANTITIES` between the generated Python
    module ``mod`` and Pinocchio's ``model`` at ``states`` random states."""
    pp = mod.prepare(values)
    data = model.createData()
    ee = np.array([value(t, values) for t in desc.end_effector])
    worst = dict.fromkeys(QUANTITIES, 0.0)
    n = desc.n
    for _ in range(states):
        q = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-math.pi, math.pi, n - 3)])
        qdot = rng.normal(0, 1, n)
        q_pin = configuration(model, q)
        M = pin.crba(model, data, q_pin)
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(model, data, q_pin)
        # RNEA without gravity: C(q, q_dot) q_dot itself (not nle - g, which would cancel)
        gravity = model.gravity.linear.copy()
        model.gravity.linear = np.zeros(3)
        c = pin.rnea(model, data, q_pin, qdot, np.zeros(n))
        model.gravity.linear = gravity
        pin.forwardKinematics(model, data, q_pin)
        p_ee = data.oMi[model.njoints - 1].act(ee)
        ours = {
            "Mbar": np.asarray(mod.mass_matrix_bar(q, pp)).reshape(n, n),
            "Cbar_qdot": mod.coriolis_bar_qdot(q, qdot, pp),
            "gbar": mod.gravity_bar(q, pp),
            "ee": mod.task_pose(q, pp)[:3],
        }
        for key, theirs in (("Mbar", M), ("Cbar_qdot", c), ("gbar", g), ("ee", p_ee)):
            worst[key] = max(worst[key], relative(ours[key], theirs))
    return worst


# Snapped angles move by < ANGLE_TOLERANCE = 1e-4 rad (rotations by as much, relatively),
# snapped lengths and products of inertia by < 1e-6 (relative to the link's trace): 1e-3
# relative bounds both with margin; any modelling error (a lost body, a wrong frame) is O(1).
DEFAULTS_LIMIT = 1e-3


def defaults_difference(pin, desc, mod, urdf: Path, tip: str, dropped=frozenset()) -> dict:
    """The description at its defaults against Pinocchio's model of the unmodified URDF (less
    the ``dropped`` links): the joint rotations, 200 random states, and the end-effector against
    Pinocchio's frame of the ``tip`` link at 50 more. Worst relative difference per quantity;
    "rpy" is the largest entry of a joint rotation's difference."""
    model = platform_model(pin, urdf, dropped)
    if model.nv != desc.n:
        raise ValueError(f"Pinocchio's model has nv = {model.nv}, the description n = {desc.n}")
    values = desc.defaults()
    worst = {"rpy": 0.0}
    for i, joint in enumerate(desc.joints, start=2):
        difference = np.max(
            np.abs(rpy_matrix(pin, joint.rpy, values) - model.jointPlacements[i].rotation)
        )
        worst["rpy"] = max(worst["rpy"], float(difference))
    model.gravity.linear = np.array([0.0, 0.0, -values[desc.gravity]])
    worst.update(compare(pin, model, desc, mod, values, np.random.default_rng(3), 200))
    pp = mod.prepare(values)
    data = model.createData()
    frame = model.getFrameId(tip)
    for q in np.random.default_rng(4).uniform(-math.pi, math.pi, (50, desc.n)):
        pin.framesForwardKinematics(model, data, configuration(model, q))
        error = relative(mod.task_pose(q, pp)[:3], data.oMf[frame].translation)
        worst["ee"] = max(worst["ee"], error)
    return worst
