"""A UR arm built with MuJoCo's MjSpec from its DH table, so that MuJoCo's joint frames are the DH
frames.

Body i sits in frame i-1 and turns about its z axis (joint i); its child is placed at
Tz(d_i) Tx(a_i) Rx(alpha_i). Centres of mass and inertias given in DH frame i are mapped into the
body frame the same way. Joints are driven by integrated-velocity servos (a position servo on the
integral of the commanded speed, as a UR joint follows speedj) with gravity compensation.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..kinematics.model import ArmModel
from ..spatial import matrix_to_quaternion, rot_x, rot_z
from .inertia import LinkInertia, inertia_for

_GEOM = mujoco.mjtGeom


@dataclass(frozen=True)
class ServoParams:
    """Joint servo model: natural frequency [Hz], damping ratio, rotor (armature) inertia [kg m^2],
    viscous joint damping [N m s/rad], an inertia estimate per joint [kg m^2] to set the stiffness."""

    bandwidth_hz: float = 12.0
    damping_ratio: float = 1.0
    armature: tuple[float, ...] = (0.3, 0.3, 0.3, 0.1, 0.1, 0.1)
    joint_damping: tuple[float, ...] = (0.5, 0.5, 0.5, 0.1, 0.1, 0.1)
    inertia_estimate: tuple[float, ...] = (3.0, 3.0, 1.0, 0.15, 0.15, 0.12)

    def stiffness(self) -> np.ndarray:
        """Servo stiffness kp_j = I_j (2 pi f)^2 [N m/rad]."""
        return np.asarray(self.inertia_estimate) * (2 * np.pi * self.bandwidth_hz) ** 2

    def damping(self) -> np.ndarray:
        """Servo damping kv_j = 2 zeta sqrt(kp_j I_j) [N m s/rad]."""
        return 2 * self.damping_ratio * np.sqrt(self.stiffness() * np.asarray(self.inertia_estimate))


def _radius(j: int) -> float:
    return 0.06 if j < 3 else 0.045


def add_arm_defaults(spec: mujoco.MjSpec) -> None:
    """Default classes shared by every arm of a scene: ``arm_joint`` and ``visual`` (no contacts)."""
    if spec.find_default("arm_joint") is not None:
        return
    joint = spec.add_default("arm_joint", spec.default)
    joint.joint.type = mujoco.mjtJoint.mjJNT_HINGE
    joint.joint.axis = [0, 0, 1]
    joint.joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    visual = spec.add_default("visual", spec.default)
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = 2
    visual.geom.rgba = [0.7, 0.72, 0.75, 1]


def add_arm(spec: mujoco.MjSpec, parent: mujoco.MjsBody, model: ArmModel, prefix: str,
            T_parent_base: np.ndarray, servo: ServoParams, *, inertias: list[LinkInertia] | None = None,
            speed_limited: bool = True) -> mujoco.MjsBody:
    """Add the arm's bodies, sites and servos under ``parent`` at ``T_parent_base``; returns the
    (joint-less) ``{prefix}tool`` body at the flange, where the caller mounts its tool.

    With ``speed_limited`` the servo saturates the commanded speed at the joint limit, as a real
    controller does; without it (the document's idealised V-REP joints) any speed is followed."""
    add_arm_defaults(spec)
    visual, arm_joint = spec.find_default("visual"), spec.find_default("arm_joint")
    inertias = inertia_for(model.name) if inertias is None else inertias
    T = np.asarray(T_parent_base, dtype=float)
    body = parent.add_body(name=f"{prefix}base", pos=T[:3, 3], quat=matrix_to_quaternion(T[:3, :3]))
    body.add_geom(name=f"{prefix}base_geom", default=visual, type=_GEOM.mjGEOM_CYLINDER,
                  size=[0.075, 0.04, 0], pos=[0, 0, 0.04])
    kp, kv = servo.stiffness(), servo.damping()
    for j in range(model.dof):
        # The body turns by the joint's DH offset about its axis, so joint angle q puts the link
        # where the DH chain's Rz(q + theta_offset) does.
        bpos = np.zeros(3) if j == 0 else np.array([model.a[j - 1], 0.0, model.d[j - 1]])
        R_parent = np.eye(3) if j == 0 else rot_x(model.alpha[j - 1])
        bquat = matrix_to_quaternion(R_parent @ rot_z(model.theta_offset[j]))
        Rk = rot_x(model.alpha[j])
        child = np.array([model.a[j], 0.0, model.d[j]])
        li = inertias[j]
        inertia = Rk @ li.inertia @ Rk.T
        body = body.add_body(name=f"{prefix}link{j + 1}", pos=bpos, quat=bquat, gravcomp=1.0,
                             explicitinertial=True, mass=li.mass, ipos=child + Rk @ li.com,
                             fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                          inertia[0, 1], inertia[0, 2], inertia[1, 2]])
        lo, hi = model.limits.q_min[j], model.limits.q_max[j]
        body.add_joint(name=f"{prefix}joint{j + 1}", default=arm_joint, range=[lo, hi],
                       armature=servo.armature[j], damping=servo.joint_damping[j])
        if np.linalg.norm(child) > 1e-9:
            body.add_geom(name=f"{prefix}link{j + 1}_geom", default=visual, type=_GEOM.mjGEOM_CAPSULE,
                          size=[_radius(j), 0, 0], fromto=[0, 0, 0, *child])
        else:
            body.add_geom(name=f"{prefix}link{j + 1}_geom", default=visual, type=_GEOM.mjGEOM_SPHERE,
                          size=[_radius(j), 0, 0])
        act = spec.add_actuator(name=f"{prefix}servo{j + 1}", target=f"{prefix}joint{j + 1}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_intvelocity(kp=float(kp[j]), kv=float(kv[j]))
        act.actrange = [lo, hi]
        act.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
        vmax = float(model.limits.qd_max[j])
        limited = mujoco.mjtLimited
        act.ctrllimited = limited.mjLIMITED_TRUE if speed_limited else limited.mjLIMITED_FALSE
        if speed_limited:
            act.ctrlrange = [-vmax, vmax]
    n = model.dof
    flange = np.array([model.a[n - 1], 0.0, model.d[n - 1]])
    R_flange = rot_x(model.alpha[n - 1])
    Tft = model.T_flange_tool
    body.add_site(name=f"{prefix}flange", pos=flange, quat=matrix_to_quaternion(R_flange), size=[0.005, 0, 0])
    body.add_site(name=f"{prefix}tcp", pos=flange + R_flange @ Tft[:3, 3],
                  quat=matrix_to_quaternion(R_flange @ Tft[:3, :3]), size=[0.01, 0, 0])
    return body.add_body(name=f"{prefix}tool", pos=flange, quat=matrix_to_quaternion(R_flange))


def new_spec(name: str, timestep: float = 0.002) -> mujoco.MjSpec:
    """An empty scene: radians, the given physics step [s], gravity, the implicit-fast integrator."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0, 0, -9.81]
    return spec


def single_arm_spec(model: ArmModel, timestep: float = 0.002, servo: ServoParams | None = None,
                    speed_limited: bool = True) -> mujoco.MjSpec:
    """A complete scene: floor, one arm at the origin, gravity, the given physics step [s]."""
    spec = new_spec(f"coopkin_{model.name}", timestep)
    w = spec.worldbody
    w.add_light(pos=[0, 0, 3], dir=[0, 0, -1])
    w.add_geom(name="floor", type=_GEOM.mjGEOM_PLANE, size=[3, 3, 0.1], rgba=[0.9, 0.9, 0.9, 1])
    add_arm(spec, w, model, "", np.eye(4), ServoParams() if servo is None else servo,
            speed_limited=speed_limited)
    return spec
