"""The planned joint motion replayed in Exudyn, a geometrically exact flexible multibody model.

Independent of the planner's model (docs/verify.md): rigid links are rigid bodies; a flexible
link is a chain of ANCF Cable2D elements (absolute nodal coordinates: the beam's large rotations
and its foreshortening are exact, nothing is linearised), clamped at its driving joint; a payload
is a rigid body clamped to the tip. Each joint is a planar generic joint (the positions of the
two frames coincide) whose relative rotation is prescribed as the planned angle ``theta_i(t)``;
after ``t_final`` the joints hold their final angles, and the arm's residual vibration is what
remains.

Exudyn is imported here only, and only when a replay is asked for (the ``verify`` extra).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.geometry import link_points

#: The default number of ANCF elements per flexible link: 8 to 16 put the first two clamped
#: frequencies within 0.1 % of the beam's (docs/verify.md).
DEFAULT_ELEMENTS = 12
# Newton's absolute tolerance, relative to the model's largest stiffness force (EA): Exudyn's
# default (1e-10, absolute) is below the round-off of the axial forces of a stiff cable, so its
# Newton iteration could never meet it
_NEWTON_RELATIVE = 1e-12
# time steps: at least this many per period of the highest planned frequency, and per t_final
_STEPS_PER_PERIOD = 40
_MIN_STEPS = 500
# a clamped hub has no rotary inertia of its own in the planner's model; the replay's payload
# body needs one, this fraction of the payload's m L^2 is negligible
_TINY_INERTIA = 1e-9
# generalised-alpha's damping of the highest frequencies: the start-up transient of the joints'
# reaction torques is gone after two steps at 0.6 (at Exudyn's 0.9, after 0.1 s), while the
# algorithmic damping of the planned frequencies (omega h < 0.2) stays below O((omega h)^3)
_SPECTRAL_RADIUS = 0.6
_COMPLEX_STEP = 1e-20
_SLOPE_STEP = 1e-6  # central differences along the link, relative to its length


@dataclass(frozen=True)
class Replay:
    """What the replay recorded.

    Attributes
    ----------
    t : ndarray, shape (m,)
    tip : ndarray, shape (2, m)
        The tip position (the end of the last link) in the base frame.
    torque : ndarray, shape (n, m)
        The torque each joint applies to its link (from the prescribed-angle constraint); NaN at
        ``t = 0``, where the solver reports none.
    elements, time_step, newton_tolerance : int, float, float
        The replay's discretisation and Newton's absolute tolerance (N).
    """

    t: np.ndarray
    tip: np.ndarray
    torque: np.ndarray
    elements: int
    time_step: float
    newton_tolerance: float


def axial_stiffness(link) -> float:
    """``E A`` of a flexible link; without an area, that of a square section with its ``I``."""
    area = link.area if link.area is not None else np.sqrt(12.0 * link.second_moment)
    return float(link.youngs_modulus) * float(area)


def time_step(arm, t_final: float) -> float:
    """At least :data:`_STEPS_PER_PERIOD` steps per period of the highest planned frequency."""
    highest = max([float(p.natural_frequencies[-1]) for p in arm.properties if p.flexible] or [0.0])
    step = t_final / _MIN_STEPS
    if highest > 0:
        step = min(step, 2.0 * np.pi / highest / _STEPS_PER_PERIOD)
    return step


def _initial_frames(arm, q0, qd0, elements: int):
    """Positions, slopes and their rates at the nodes of every link at ``t = 0``.

    From the planner's own kinematics (``flexbvp.model.geometry``) at the plan's initial state, so
    the replay starts where the plan starts; complex-step in ``q`` gives the rates, central
    differences along the link the slopes.
    """
    out = []
    q = np.asarray(q0, dtype=complex) + 1j * _COMPLEX_STEP * np.asarray(qd0, dtype=float)
    for props in arm.properties:
        count = elements if props.flexible else 2
        xi = np.linspace(0.0, props.length, count + 1)
        delta = _SLOPE_STEP * props.length
        out.append((xi, delta))
    stations = []
    for xi, delta in out:
        stations.append(np.concatenate([xi, xi + delta, xi - delta]))
    points = link_points(arm, q, stations)
    frames = []
    for (xi, delta), p in zip(out, points, strict=True):
        size = xi.size
        here, ahead, behind = p[:, :size], p[:, size : 2 * size], p[:, 2 * size :]
        slope = (ahead - behind) / (2.0 * delta)
        frames.append(
            {
                "position": here.real,
                "velocity": here.imag / _COMPLEX_STEP,
                "slope": slope.real,
                "slope_rate": slope.imag / _COMPLEX_STEP,
            }
        )
    return frames


def _rigid_body(items, mass: float, inertia: float, node):
    """A planar rigid body, under the parameter names of the installed Exudyn (``mass`` and
    ``inertia`` since 1.12, ``physicsMass`` and ``physicsInertia`` before)."""
    import inspect

    parameters = inspect.signature(items.ObjectRigidBody2D).parameters
    if "mass" in parameters:
        return items.ObjectRigidBody2D(mass=mass, inertia=inertia, nodeNumber=node)
    return items.ObjectRigidBody2D(physicsMass=mass, physicsInertia=inertia, nodeNumber=node)


class _LastTime:
    """``motion(t)``'s angles and rates as floats, kept for the last ``t``: the solver asks for
    them dozens of times per step (every joint, every Newton iteration), always at one time."""

    def __init__(self, motion):
        self.motion = motion
        self.t = None
        self.values = None

    def __call__(self, t: float):
        if t != self.t:
            theta, theta_dot, _ = self.motion(t)
            self.t, self.values = t, (theta.tolist(), theta_dot.tolist())
        return self.values


def _setting(settings, new: str, old: str, value) -> None:
    """Set an Exudyn simulation setting under its current name, or its older one."""
    for path in (new, old):
        target = settings
        parts = path.split(".")
        try:
            for part in parts[:-1]:
                target = getattr(target, part)
            if hasattr(target, parts[-1]):
                setattr(target, parts[-1], value)
                return
        except AttributeError:
            continue
    raise AttributeError(f"Exudyn has no setting {new}")


def replay(arm, motion, q0, qd0, hold: float, elements: int = DEFAULT_ELEMENTS) -> Replay:
    """Simulate the arm with its joints driven by ``motion`` over ``[0, t_final + hold]``.

    Parameters
    ----------
    arm : flexbvp.model.arm.Arm
        The planned arm (its configuration, and its kinematics for the initial state).
    motion : flexbvp.model.prescribed.JointMotion
        The planned joint angles; held after ``motion.t_final``.
    q0, qd0 : ndarray, shape (n + r,)
        The plan's initial state.
    hold : float
        How long to simulate after ``t_final`` (s).
    elements : int
        ANCF elements per flexible link.
    """
    import exudyn as exu
    from exudyn import itemInterface as items

    robot = arm.robot
    frames = _initial_frames(arm, q0, qd0, elements)
    prescribed = _LastTime(motion)
    system = exu.SystemContainer()
    mbs = system.AddSystem()
    ground = mbs.AddObject(items.ObjectGround())
    previous_end = mbs.AddMarker(items.MarkerBodyRigid(bodyNumber=ground, localPosition=[0, 0, 0]))
    gravity = float(robot.gravity)
    joints, force_scale = [], 0.0
    for index, (link, props, frame) in enumerate(
        zip(robot.links, arm.properties, frames, strict=True)
    ):
        length, mu = props.length, float(link.mass_per_length)
        force_scale = max(force_scale, props.mass * max(gravity, 1.0) * length)
        if props.flexible:
            stiffness = axial_stiffness(link)
            force_scale = max(force_scale, stiffness)
            flexural = float(link.youngs_modulus) * float(link.second_moment)
            # stiffness-proportional damping with the planned ratio on the first mode
            first = float(props.natural_frequencies[0])
            damping = 2.0 * float(link.damping_ratio) * flexural / first
            nodes = [
                mbs.AddNode(
                    items.NodePoint2DSlope1(
                        referenceCoordinates=[*frame["position"][:, k], *frame["slope"][:, k]],
                        initialVelocities=[*frame["velocity"][:, k], *frame["slope_rate"][:, k]],
                    )
                )
                for k in range(elements + 1)
            ]
            bodies = [
                mbs.AddObject(
                    items.ObjectANCFCable2D(
                        nodeNumbers=[nodes[k], nodes[k + 1]],
                        length=length / elements,
                        massPerLength=mu,
                        bendingStiffness=flexural,
                        axialStiffness=stiffness,
                        bendingDamping=damping,
                    )
                )
                for k in range(elements)
            ]
            start = mbs.AddMarker(
                items.MarkerBodyRigid(bodyNumber=bodies[0], localPosition=[0, 0, 0])
            )
            end_body, end_local = bodies[-1], [length / elements, 0, 0]
            if gravity:
                for body in bodies:
                    mass = mbs.AddMarker(items.MarkerBodyMass(bodyNumber=body))
                    mbs.AddLoad(
                        items.LoadMassProportional(markerNumber=mass, loadVector=[0, -gravity, 0])
                    )
        else:
            position, velocity = frame["position"], frame["velocity"]
            chord, chord_rate = position[:, -1] - position[:, 0], velocity[:, -1] - velocity[:, 0]
            angle = float(np.arctan2(chord[1], chord[0]))
            rate = float((chord[0] * chord_rate[1] - chord[1] * chord_rate[0]) / (chord @ chord))
            node = mbs.AddNode(
                items.NodeRigidBody2D(
                    referenceCoordinates=[*position[:, 1], angle],
                    initialVelocities=[*velocity[:, 1], rate],
                )
            )
            body = mbs.AddObject(
                _rigid_body(items, props.mass, props.mass * length**2 / 12.0, node)
            )
            start = mbs.AddMarker(
                items.MarkerBodyRigid(bodyNumber=body, localPosition=[-length / 2, 0, 0])
            )
            end_body, end_local = body, [length / 2, 0, 0]
            if gravity:
                centre = mbs.AddMarker(
                    items.MarkerBodyPosition(bodyNumber=body, localPosition=[0, 0, 0])
                )
                mbs.AddLoad(
                    items.LoadForceVector(
                        markerNumber=centre, loadVector=[0, -props.mass * gravity, 0]
                    )
                )

        def offset(mbs, t, item, parameters, joint=index):
            return [0, 0, 0, 0, 0, prescribed(t)[0][joint]]

        def offset_rate(mbs, t, item, parameters, joint=index):
            return [0, 0, 0, 0, 0, prescribed(t)[1][joint]]

        joints.append(
            mbs.AddObject(
                items.ObjectJointGeneric(
                    markerNumbers=[previous_end, start],
                    constrainedAxes=[1, 1, 0, 0, 0, 1],
                    offsetUserFunction=offset,
                    offsetUserFunction_t=offset_rate,
                )
            )
        )
        previous_end = mbs.AddMarker(
            items.MarkerBodyRigid(bodyNumber=end_body, localPosition=end_local)
        )

    tip_marker = mbs.AddMarker(
        items.MarkerBodyPosition(bodyNumber=end_body, localPosition=end_local)
    )
    payload = robot.payload
    if payload.mass or payload.inertia:
        tip = frames[-1]
        inertia = max(float(payload.inertia), _TINY_INERTIA * float(payload.mass) * props.length**2)
        node = mbs.AddNode(
            items.NodeRigidBody2D(
                referenceCoordinates=[
                    *tip["position"][:, -1],
                    float(np.arctan2(*tip["slope"][::-1, -1])),
                ],
                initialVelocities=[*tip["velocity"][:, -1], 0.0],
            )
        )
        body = mbs.AddObject(_rigid_body(items, float(payload.mass), inertia, node))
        held = mbs.AddMarker(items.MarkerBodyRigid(bodyNumber=body, localPosition=[0, 0, 0]))
        mbs.AddObject(
            items.ObjectJointGeneric(
                markerNumbers=[previous_end, held], constrainedAxes=[1, 1, 0, 0, 0, 1]
            )
        )
        if gravity:
            centre = mbs.AddMarker(
                items.MarkerBodyPosition(bodyNumber=body, localPosition=[0, 0, 0])
            )
            mbs.AddLoad(
                items.LoadForceVector(
                    markerNumber=centre, loadVector=[0, -float(payload.mass) * gravity, 0]
                )
            )

    def stored(sensor, **where):
        return mbs.AddSensor(sensor(**where, storeInternal=True, writeToFile=False))

    at_position, torque_local = exu.OutputVariableType.Position, exu.OutputVariableType.TorqueLocal
    sensors = [
        stored(items.SensorMarker, markerNumber=tip_marker, outputVariableType=at_position)
    ] + [
        stored(items.SensorObject, objectNumber=joint, outputVariableType=torque_local)
        for joint in joints
    ]
    mbs.Assemble()

    # t_final is a step: the comparison ends there, and the joints stop there
    during = int(np.ceil(motion.t_final / time_step(arm, motion.t_final)))
    step = motion.t_final / during
    steps = during + int(np.ceil(hold / step))
    end_time = steps * step
    tolerance = _NEWTON_RELATIVE * force_scale
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = steps
    settings.timeIntegration.endTime = end_time
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.newton.absoluteTolerance = tolerance
    settings.timeIntegration.generalizedAlpha.spectralRadius = _SPECTRAL_RADIUS
    _setting(settings, "solution.file.write", "solutionSettings.writeSolutionToFile", False)
    _setting(settings, "solution.sensors.writePeriod", "solutionSettings.sensorsWritePeriod", step)
    _setting(settings, "show.computationTime", "displayComputationTime", False)
    if not mbs.SolveDynamic(settings):
        raise RuntimeError("the Exudyn replay did not converge")

    tip_data = mbs.GetSensorStoredData(sensors[0])
    # the constraint's reaction acts on the link's marker as the joint's drive torque; the solver
    # reports none at t = 0 (before its first step), so that sample is left out
    torque = np.vstack([mbs.GetSensorStoredData(s)[:, 3] for s in sensors[1:]])
    torque[:, 0] = np.nan
    joint_damping = np.array([float(link.joint_damping) for link in robot.links])
    t = tip_data[:, 0]
    # a damped joint's torque also overcomes its damper, which the replay's constraint does not see
    torque = torque + joint_damping[:, None] * motion(t)[1]
    return Replay(
        t=t,
        tip=tip_data[:, 1:3].T,
        torque=torque,
        elements=elements,
        time_step=step,
        newton_tolerance=tolerance,
    )
