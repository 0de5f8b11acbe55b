"""A ``mujoco_urdf`` registry entry as a robosuite robot, registered at run time.

:func:`register_urdf_robot` compiles the entry's URDF (:func:`xembody.sim.urdf_mjcf.compile_arm`),
writes the MJCF to a per-process temporary directory and registers a
:class:`robosuite.models.robots.ManipulatorModel` subclass named ``simulator.robot`` (robosuite's
``REGISTERED_ROBOTS`` metaclass), mapped to robosuite's ``FixedBaseRobot``. From then on the robot
is a robosuite robot like the built-ins: the same task scenes (mounted on the ``RethinkMount``, at
UR5e's place in front of the table), the same OSC controller, the gripper ``simulator.gripper``
attached at ``right_hand`` (a robosuite gripper class, e.g. ``PandaGripper``; ``"urdf"``: the
URDF's own gripper joints, registered as the robosuite gripper ``<Robot>Gripper`` by
:func:`_register_own_gripper`). So
:class:`~xembody.envs.env.XEmbodyEnv`, the experts, the calibration, the check, collection and
the diagnostic serve it through their one code path. Bodies of the assembled robot (arm, mount,
gripper) that penetrate at every joint configuration stop colliding with each other
(:mod:`xembody.sim.overlaps`, :func:`_exclude_persistent_overlaps`).

``simulator.init_qpos`` (written at registration, :mod:`xembody.robots.register`) is robosuite's
initial joint configuration: the IK solution of the canonical start pose, or the nearest reachable
pose in front of the base.
"""

from __future__ import annotations

import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np

from xembody._atomic import atomic_write_text
from xembody.errors import ConfigError
from xembody.robots.config import RobotConfig

__all__ = ["orientation_gain", "own_gripper_jaws", "register_urdf_robot", "tcp_from_pads"]

_LOCK = threading.Lock()
#: robosuite robot name -> (the config it was registered from, its robosuite (robot, gripper), its
#: :func:`~xembody.sim.urdf_mjcf.armature_scale`); re-registered when the config changes
_REGISTERED: dict[str, tuple[RobotConfig, tuple[str, str], float]] = {}
_TMP: list[Path] = []


def _tmp_dir() -> Path:
    """This process's directory of generated MJCF files (removed when the process exits)."""
    if not _TMP:
        import atexit
        import shutil

        path = Path(tempfile.mkdtemp(prefix="xembody-mujoco-urdf-"))
        atexit.register(shutil.rmtree, path, ignore_errors=True)
        _TMP.append(path)
    return _TMP[0]


def register_urdf_robot(config: RobotConfig) -> tuple[str, str]:
    """Register ``config`` (backend ``mujoco_urdf``) with robosuite; ``(robot, gripper)`` names."""
    sim = config.simulator
    if sim is None or sim.backend != "mujoco_urdf":
        raise ConfigError(
            f"entry {config.name!r}, field 'simulator.backend': expected 'mujoco_urdf', found "
            f"{None if sim is None else sim.backend!r}"
        )
    with _LOCK:
        done = _REGISTERED.get(sim.robot)
        if done is not None and done[0] == config:
            return done[1]
        from xembody.sim.runtime import import_robosuite

        import_robosuite()
        from robosuite.models.robots.manipulators.manipulator_model import ManipulatorModel
        from robosuite.robots import ROBOT_CLASS_MAPPING, FixedBaseRobot

        own = sim.gripper == OWN_GRIPPER
        arm = arm_mjcf(config, own=own, roll=sim.gripper_roll_deg)
        path = _tmp_dir() / f"{config.name}.xml"
        atomic_write_text(path, arm.robot_xml)
        gripper = sim.gripper
        if own:
            gripper = _register_own_gripper(config, arm)
        init_qpos = np.array(sim.init_qpos, dtype=np.float64)
        if init_qpos.shape != (config.dof,):
            raise ConfigError(
                f"entry {config.name!r}, field 'simulator.init_qpos': expected {config.dof} joint "
                f"positions, found {init_qpos.shape[0]}"
            )
        fname = str(path)

        def __init__(self: Any, idn: int | str = 0) -> None:
            ManipulatorModel.__init__(self, fname, idn=idn)

        def add_gripper(self: Any, gripper: Any, arm_name: str | None = None) -> None:
            ManipulatorModel.add_gripper(self, gripper, arm_name)
            _exclude_persistent_overlaps(self)

        def prop(value: Any) -> property:
            return property(lambda _self: value() if callable(value) else value)

        namespace: dict[str, Any] = {
            "__init__": __init__,
            "add_gripper": add_gripper,
            "__doc__": f"{config.name}: robosuite model generated from {config.urdf}",
            "__module__": __name__,
            "arms": ["right"],
            "default_base": prop("RethinkMount"),
            "default_gripper": prop(lambda: {"right": gripper}),
            "default_controller_config": prop(lambda: {"right": "default_ur5e"}),
            "init_qpos": prop(lambda: init_qpos.copy()),
            "base_xpos_offset": prop(
                lambda: {
                    "bins": (-0.5, -0.1, 0),
                    "empty": (-0.6, 0, 0),
                    "table": lambda table_length: (-0.16 - table_length / 2, 0, 0),
                }
            ),
            "top_offset": prop(lambda: np.array((0, 0, 1.0))),
            "_horizontal_radius": prop(0.5),
            "arm_type": prop("single"),
        }
        type(sim.robot, (ManipulatorModel,), namespace)  # the metaclass registers it
        ROBOT_CLASS_MAPPING[sim.robot] = FixedBaseRobot
        from xembody.sim.urdf_mjcf import armature_scale

        _REGISTERED[sim.robot] = (config, (sim.robot, gripper), armature_scale(arm.efforts))
        return sim.robot, gripper


def _exclude_persistent_overlaps(model: Any) -> None:
    """Exclude the contacts of the assembled robot ``model`` (arm, mount and gripper, a robosuite
    ``ManipulatorModel``) whose bodies penetrate at every joint configuration
    (:func:`xembody.sim.overlaps.persistent_overlaps`); they are kept as ``model.overlaps``."""
    import xml.etree.ElementTree as ET

    from xembody.sim.overlaps import persistent_overlaps

    found = persistent_overlaps(model.get_model(mode="mujoco"))
    for o in found:
        ET.SubElement(model.contact, "exclude", {"body1": o.body1, "body2": o.body2})
    model.overlaps = found


def orientation_gain(config: RobotConfig) -> float:
    """The factor on robosuite's OSC orientation stiffness ``kp`` for ``config``'s arm (registered
    by :func:`register_urdf_robot`): ``1 / armature_scale``.

    OSC's stiffness against an external torque is the joint-space inertia times ``kp``, and the
    armature that dominates that inertia is scaled down for small motors
    (:func:`~xembody.sim.urdf_mjcf.armature_scale`). An own gripper with one moving jaw presses
    the object against the table, and the table's reaction turns a soft wrist: z1's rolled 2.4 deg
    while its jaw closed, SO-101's yawed 2.1 deg (Panda's parallel fingers: 0.0); with this
    factor 0.4 and 0.05 deg. The position gains stay robosuite's, so the TCP follows the common
    action as the built-ins' does (``xembody robots calibrate``)."""
    sim = config.simulator
    done = _REGISTERED.get(sim.robot) if sim is not None else None
    if done is None or done[0] != config:
        raise ConfigError(f"robot {config.name!r} is not a registered mujoco_urdf robot")
    return 1.0 / done[2]


#: ``simulator.gripper`` of an arm that drives the URDF's own gripper joints.
OWN_GRIPPER = "urdf"


def _register_own_gripper(config: RobotConfig, arm: Any) -> str:
    """Register the URDF's own gripper (``arm.gripper_xml``) as a robosuite gripper; its name.

    One command drives every gripper joint (robosuite's sign integrator, full travel in 10 steps
    as its grippers): -1 opens to ``gripper.qpos_open``, +1 closes to ``gripper.qpos_closed``.
    """
    from robosuite.models.grippers import GRIPPER_MAPPING
    from robosuite.models.grippers.gripper_model import GripperModel

    name = f"{config.simulator.robot}Gripper" if config.simulator else f"{config.name}Gripper"
    path = _tmp_dir() / f"{config.name}_gripper.xml"
    atomic_write_text(path, str(arm.gripper_xml))
    fname = str(path)
    g = config.gripper
    pairs = dict(zip(g.joint_names, g.qpos_pairs, strict=True))
    import xml.etree.ElementTree as ET

    servos = [str(a.get("joint")) for a in ET.fromstring(str(arm.gripper_xml)).iter("position")]
    # robosuite maps -1 / +1 onto the low / high end of each actuator's ctrlrange: -1 opens the
    # servos whose open end is their low end
    flip = np.array([1.0 if pairs[j][1] < pairs[j][0] else -1.0 for j in servos])
    left, right = arm.gripper_pads
    left_jaw, right_jaw = arm.gripper_jaws

    def __init__(self: Any, idn: int | str = 0) -> None:
        GripperModel.__init__(self, fname, idn=idn)

    def format_action(self: Any, action: np.ndarray) -> np.ndarray:
        self.current_action = np.clip(
            self.current_action + self.speed * np.sign(np.asarray(action)), -1.0, 1.0
        )
        return float(self.current_action[0]) * flip

    namespace: dict[str, Any] = {
        "__init__": __init__,
        "__doc__": f"{config.name}'s own gripper ({', '.join(g.joint_names)}) from {config.urdf}",
        "__module__": __name__,
        "format_action": format_action,
        "speed": property(lambda _self: 0.2),
        "dof": property(lambda _self: 1),
        "init_qpos": property(lambda _self: np.array([o for _, o in g.qpos_pairs])),
        "_important_geoms": property(
            lambda _self: {
                "left_finger": list(left_jaw),
                "right_finger": list(right_jaw),
                "left_fingerpad": list(left),
                "right_fingerpad": list(right),
            }
        ),
    }
    GRIPPER_MAPPING[name] = type(name, (GripperModel,), namespace)
    return name


# ---------------------------------------------------------------------------- registration
#: The robosuite gripper attached at ``ee_link`` of an arm registered with ``--gripper parallel``.
PARALLEL_GRIPPER = "PandaGripper"
#: Turns of the attached gripper about its approach axis tried, in order (deg).
GRIPPER_ROLLS_DEG: tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)
#: Random IK seeds tried for the initial joints (the highest arm, elbow up, wins).
IK_SEEDS = 64
#: Start positions tried, in order, for the initial joints (canonical frame, gripper down): the
#: tasks' start pose, then nearer ones for short arms.
HOME_POSITIONS: tuple[tuple[float, float, float], ...] = (
    (0.45, 0.0, 0.10),
    (0.40, 0.0, 0.15),
    (0.35, 0.0, 0.15),
    (0.30, 0.0, 0.15),
    (0.25, 0.0, 0.15),
    (0.30, 0.0, 0.05),
    (0.25, 0.0, 0.05),
    (0.20, 0.0, 0.05),
    (0.25, 0.0, -0.05),
    (0.20, 0.0, -0.05),
)


def robosuite_name(name: str) -> str:
    """The robosuite robot (and Gymnasium id) name of registry key ``name``: ``so_101`` -> ``So101``."""
    return "".join(part[:1].upper() + part[1:] for part in name.split("_"))


def _snap(v: np.ndarray, exclude: int = -1) -> np.ndarray:
    """The signed basis axis nearest the unit vector ``v`` (skipping axis ``exclude``)."""
    scores = np.abs(v)
    if exclude >= 0:
        scores[exclude] = -1.0
    i = int(np.argmax(scores))
    out = np.zeros(3)
    out[i] = np.sign(v[i]) or 1.0
    return out


def gripper_tcp(gripper: str) -> np.ndarray:
    """``T_hand_tcp  # (4, 4)``: the TCP of robosuite ``gripper`` in its mounting frame.

    The origin is the gripper's grip site; the axes are the site axes nearest the approach
    direction (mount -> finger-pad midpoint: z) and the closing direction (left -> right pads:
    y), as :func:`xembody.sim.reference.tcp_axes_from_geometry` derives them in the full
    scene, with the sign that keeps TCP x nearest the mount's x.
    """
    import mujoco
    from robosuite.models.grippers import GRIPPER_MAPPING

    if gripper not in GRIPPER_MAPPING:
        from xembody.errors import closest

        raise ConfigError(
            f"--gripper: robosuite has no gripper {gripper!r}{closest(gripper, GRIPPER_MAPPING)}"
        )
    gm = GRIPPER_MAPPING[gripper](idn=0)
    model = gm.get_model(mode="mujoco")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    pads = gm.important_geoms
    return tcp_from_pads(model, data, pads["left_fingerpad"], pads["right_fingerpad"])


def tcp_from_pads(model: Any, data: Any, left_pads: Any, right_pads: Any) -> np.ndarray:
    """``T_mount_tcp  # (4, 4)`` of a posed gripper model (see :func:`gripper_tcp`)."""
    sid = next(i for i in range(model.nsite) if model.site(i).name.endswith("grip_site"))
    R_site = data.site_xmat[sid].reshape(3, 3)

    def centre(names: Any) -> np.ndarray:
        return np.mean([data.geom_xpos[model.geom(n).id] for n in names], axis=0)

    left, right = centre(left_pads), centre(right_pads)
    a = 0.5 * (left + right)
    a = a / np.linalg.norm(a)
    c = right - left
    c = c - (c @ a) * a
    z = _snap(R_site.T @ a)
    y = _snap(R_site.T @ (c / np.linalg.norm(c)), exclude=int(np.argmax(np.abs(z))))
    x = np.cross(y, z)
    R_site_tcp = np.stack([x, y, z], axis=1)
    if (R_site @ R_site_tcp)[0, 0] < 0:  # keep TCP x nearest the mount's x
        R_site_tcp = R_site_tcp @ np.diag([-1.0, -1.0, 1.0])
    T = np.eye(4)
    T[:3, :3] = R_site @ R_site_tcp
    T[:3, 3] = data.site_xpos[sid]
    return T


def _own_tcp(config: RobotConfig, arm: Any) -> np.ndarray:
    """``T_ee_tcp  # (4, 4)`` of the URDF's own gripper: ``config.T_ee_tcp``'s origin, the axes
    from its pads with the jaws open (:func:`tcp_from_pads`, in the grip-site frame)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(str(arm.gripper_xml))
    data = mujoco.MjData(model)
    g = config.gripper
    for name, (_, opened) in zip(g.joint_names, g.qpos_pairs, strict=True):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = opened
    mujoco.mj_kinematics(model, data)
    T_hand_tcp = tcp_from_pads(model, data, *arm.gripper_pads)
    sid = model.site("grip_site").id
    T_hand_site = np.eye(4)
    T_hand_site[:3, :3] = data.site_xmat[sid].reshape(3, 3)
    T_hand_site[:3, 3] = data.site_xpos[sid]
    T_ee_site = np.asarray(config.T_ee_tcp.matrix)  # the site sits at the given TCP
    return T_ee_site @ np.linalg.inv(T_hand_site) @ T_hand_tcp


def arm_mjcf(config: RobotConfig, *, own: bool, roll: float = 0.0) -> Any:
    """:func:`~xembody.sim.urdf_mjcf.compile_arm` of ``config``: with the URDF's own gripper
    (its servos over the registry's closed-open range) or, turned ``roll`` deg, an attached one."""
    from xembody.sim.urdf_mjcf import compile_arm

    g = config.gripper
    return compile_arm(
        config.urdf_path,
        base_link=config.base_link,
        ee_link=config.ee_link,
        joint_names=config.joint_names,
        gripper_roll_deg=roll,
        own_gripper=g.joint_names if own else (),
        T_ee_tcp=config.T_ee_tcp.matrix,
        gripper_qpos=(g.qpos_closed, g.qpos_open) if own else None,
    )


def own_gripper_jaws(config: RobotConfig) -> str:
    """Which URDF collision geometry the own gripper of ``config`` takes as its jaws (for errors):
    ``"fixed jaw: link 'L' <collision> 2; moving jaw: link 'M' <collision> 1 (joint 'J')"``."""
    from xembody.sim.urdf_mjcf import collision_label

    left, right = arm_mjcf(config, own=True).gripper_pads
    joints = ", ".join(repr(j) for j in config.gripper.joint_names)
    return (
        f"fixed jaw: {collision_label(left)}; moving jaw: {collision_label(right)} (joint {joints})"
    )


def _builtin_gripper(gripper: str) -> Any:
    """The built-in registry's gripper block of the arm that carries robosuite ``gripper``."""
    from xembody.robots.registry import BUILTIN_REGISTRY, read_registry_file

    for cfg in read_registry_file(BUILTIN_REGISTRY).values():
        if cfg.simulator is not None and cfg.simulator.gripper == gripper:
            return cfg.gripper
    raise ConfigError(f"--gripper: no built-in arm carries {gripper!r}, its width map is unknown")


def _arm_height(xml: str, config: RobotConfig, q: np.ndarray) -> np.ndarray:
    """Mean body height (m, base frame) of the arm ``xml`` at each row of ``q  # (N, dof)``.

    The mean, not the lowest: with the TCP fixed, the lowest body is the gripper in every
    solution, and the choice was arbitrary (UR3: the upper arm pointing back and down, onto its
    pedestal); the mean is highest for the elbow-up solution.
    """
    import mujoco

    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[model.joint(n).id] for n in config.joint_names]
    out = np.empty(len(q))
    for i, row in enumerate(q):
        data.qpos[adr] = row
        mujoco.mj_kinematics(model, data)
        out[i] = data.xpos[2:, 2].mean()  # skip the world and the base
    return out


#: Largest difference (m) between a given width range of an own gripper and the measured one.
WIDTH_TOL = 0.003


def _measured_width(config: RobotConfig, given: tuple[float, float] | None) -> RobotConfig:
    """``config`` with its own gripper's gap curve and ``width_range`` (the curve's ends)
    measured at the TCP (:func:`xembody.sim.jaw_gap.measure_jaw_gap`); a ``given`` range more
    than :data:`WIDTH_TOL` off it is a :class:`ConfigError` that gives the measurement."""
    import dataclasses

    from xembody.sim.jaw_gap import measure_jaw_gap

    g = config.gripper
    gap = measure_jaw_gap(str(arm_mjcf(config, own=True).gripper_xml), g.joint_names, g.qpos_pairs)
    curve = tuple(round(v, 6) for v in gap.curve)
    measured = (curve[0], curve[-1])
    if (
        given is not None
        and max(abs(a - b) for a, b in zip(given, measured, strict=True)) > WIDTH_TOL
    ):
        raise ConfigError(
            f"--gripper-width {given[0]:g} {given[1]:g}: the jaws measure "
            f"{measured[0] * 1e3:.1f}-{measured[1] * 1e3:.1f} mm apart at the TCP from "
            f"{g.qpos_closed:g} to {g.qpos_open:g}; "
            "the width is the physical gap (docs/conventions.md, 'Gripper'): give that range, or "
            "leave --gripper-width out to take it; nothing written"
        )
    return dataclasses.replace(
        config, gripper=dataclasses.replace(g, width_range=measured, gap_curve=curve)
    )


def simulated_config(
    config: RobotConfig, *, gripper: str = "parallel", width: tuple[float, float] | None = None
) -> RobotConfig:
    """``config`` made a ``mujoco_urdf`` robot: compiled, gripper attached, initial joints chosen.

    ``gripper="urdf"`` keeps the URDF's own gripper (``config.gripper``'s joints and closed and
    open positions) with the TCP at ``config.T_ee_tcp``'s origin and its axes from the jaws
    (:func:`_own_tcp`); its width range is measured at the TCP (:func:`_measured_width`; ``width``,
    the range the user gave, if any, must agree with it). ``gripper="parallel"`` attaches :data:`PARALLEL_GRIPPER` at ``ee_link`` (pointing along
    :func:`xembody.sim.urdf_mjcf.approach_axis`; the URDF's own gripper links are dropped): the gripper block is that gripper's (the built-in arm's that carries it) and ``T_ee_tcp``
    its grip site. ``simulator.init_qpos`` is the IK solution, over :data:`IK_SEEDS` seeds, of the
    first of :data:`HOME_POSITIONS` the arm reaches with the gripper down, the elbow-up one (the
    highest mean body height, :func:`_arm_height`). Raises :class:`ConfigError` / :class:`~xembody.errors.URDFError`.
    """
    import dataclasses

    from xembody.robots.config import SimulatorSpec
    from xembody.robots.kinematics import Kinematics
    from xembody.robots.transforms import Transform
    from xembody.sim.runtime import import_robosuite

    if gripper not in ("parallel", OWN_GRIPPER):
        raise ConfigError(f"--gripper: expected 'parallel' or 'urdf', found {gripper!r}")
    import_robosuite()
    from robosuite.models.robots.robot_model import REGISTERED_ROBOTS

    from xembody.robots.transforms import quat_xyzw_to_matrix

    robot = robosuite_name(config.name)
    if robot in REGISTERED_ROBOTS and robot not in _REGISTERED:
        raise ConfigError(
            f"name: {config.name!r} would be robosuite robot {robot!r}, which robosuite already "
            "has; choose another name"
        )
    own = gripper == OWN_GRIPPER
    T_hand_tcp = np.eye(4) if own else gripper_tcp(PARALLEL_GRIPPER)
    rng = np.random.default_rng(0)
    init_qpos = None
    for roll in (0.0,) if own else GRIPPER_ROLLS_DEG:  # the wrist may allow only some turns
        arm = arm_mjcf(config, own=own, roll=roll)
        if own:
            T_ee_tcp = Transform.from_matrix(_own_tcp(config, arm))
            provisional = _measured_width(dataclasses.replace(config, T_ee_tcp=T_ee_tcp), width)
        else:
            w, x, y, z = arm.mount_quat_wxyz
            T_ee_hand = np.eye(4)
            T_ee_hand[:3, :3] = quat_xyzw_to_matrix(np.array([x, y, z, w]))
            T_ee_tcp = Transform.from_matrix(T_ee_hand @ T_hand_tcp)
            provisional = dataclasses.replace(
                config, gripper=_builtin_gripper(PARALLEL_GRIPPER), T_ee_tcp=T_ee_tcp
            )
        kin = Kinematics(provisional)
        lo = np.maximum(kin.lower, -np.pi)
        hi = np.minimum(kin.upper, np.pi)
        seeds = rng.uniform(lo, hi, size=(IK_SEEDS, config.dof))
        for position in HOME_POSITIONS:
            T = np.diag([1.0, -1.0, -1.0, 1.0])
            T[:3, 3] = position
            result = kin.ik(np.repeat(T[None], IK_SEEDS, axis=0), seeds, max_iters=300)
            ok = np.asarray(result.converged)
            if ok.any():
                q = np.asarray(result.q)[ok]
                init_qpos = q[int(np.argmax(_arm_height(arm.robot_xml, config, q)))]
                break
        if init_qpos is not None:
            break
    if init_qpos is None:
        raise ConfigError(
            f"robot {config.name!r}: no initial pose: the arm reaches none of "
            f"{[list(p) for p in HOME_POSITIONS]} (canonical frame, m) with the gripper pointing "
            f"down, the gripper turned by any of {list(GRIPPER_ROLLS_DEG)} deg"
        )
    sim = SimulatorSpec(
        backend="mujoco_urdf",
        robot=robot,
        gripper=OWN_GRIPPER if own else PARALLEL_GRIPPER,
        init_qpos=tuple(float(v) for v in np.round(init_qpos, 6)),
        gripper_roll_deg=roll,
    )
    return dataclasses.replace(provisional, simulator=sim)
