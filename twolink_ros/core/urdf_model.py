"""
Rigid-body model of any fixed-base serial arm from its URDF, through Pinocchio.

The n-joint counterpart of ``TwoLinkModel``: the same method names and conventions
(``q, v (= dq), a (= ddq), tau``; arrays of shape (n,) or (n, n), SI units), computed by
Pinocchio's recursive algorithms -- CRBA for B(q), RNEA for the torques, ABA for forward
dynamics, frame kinematics for the tip. On urdf/twolink.urdf with gravity (9.81, 0, 0)
every method equals ``TwoLinkModel`` (test/test_urdf_model.py).

The model keeps a ``pin.Data`` (and one of a gravity-free copy) as scratch space. Every
algorithm used here fills from q (and v) alone the parts of it that it reads, so each
method is a pure function of its arguments.
"""

import os
from pathlib import Path
import sys
import tempfile
from typing import Dict, NamedTuple, Optional
import xml.etree.ElementTree as ElementTree

import numpy as np

from twolink_ros.core.errors import ConfigError, InputError

try:
    import pinocchio as pin
except ImportError:  # only an arm of a URDF needs it (model.py imports this module then)
    raise ConfigError('an arm of a URDF needs Pinocchio, which is not installed: pip '
                      'install pin (or sudo apt install ros-jazzy-pinocchio)') from None
from twolink_ros.core.model import URDF_GRAVITY, UrdfArm
from twolink_ros.core.validate import bounds_of, vector


# Bounds on what is read of a URDF, checked before Pinocchio parses it: its parser
# recurses once per joint (a fixed chain about 3,750 deep overflows an 8 MB stack:
# SIGSEGV) and its time grows with the square of the links (10,000: 1.8 s, 20,000: 8 s;
# BENCHMARKS.md). Real arms are far inside: the Panda has 11 links, 7 joints deep.
MAX_URDF_BYTES = 10 * 2 ** 20
MAX_URDF_LINKS = 1000
MAX_URDF_DEPTH = 256     # joints from the root to the deepest link
MAX_XML_NESTING = 100    # element depth (<robot><link><visual>... is 5)

MOVING_TYPES = ('revolute', 'continuous', 'prismatic', 'floating', 'planar')
AXIS_TYPES = ('revolute', 'continuous', 'prismatic')  # the ones <axis> acts on


class JointFriction(NamedTuple):
    """
    Per-joint friction coefficients of a URDF's ``<dynamics>``, arrays of shape (n,).

    ``viscous`` F_v [N m s/rad] is ``damping``, ``coulomb`` F_s [N m] is ``friction``; the
    torque is the one of ``model.Friction``, F_v dq + F_s sgn(dq).
    """

    viscous: np.ndarray
    coulomb: np.ndarray


class UrdfModel:
    """
    B(q), C(q, v), g(q), dynamics, the tip Jacobian and limits of a serial arm's URDF.

    Attributes ``joint_names``, ``n``, and per joint (arrays of shape (n,), from the URDF's
    ``<limit>`` and ``<dynamics damping friction>``, zeros where absent): ``effort_limit``
    [N m], ``velocity_limit`` [rad/s], ``position_lower``, ``position_upper`` [rad], and
    ``friction`` (``JointFriction``: viscous [N m s/rad], Coulomb [N m]). Prismatic joints
    read N and m where revolute ones read N m and rad; a continuous joint is one angle,
    its position limits -inf, inf (Pinocchio's (cos, sin) of it stay inside). ``model``
    and ``data`` are Pinocchio's, fixed at construction (a changed ``model`` would leave
    its gravity-free copy behind). The file is checked first (``read_urdf``); a moving
    link without mass, a singular B(q), a ``<mimic>`` joint on the chain and a tip frame
    off it are ConfigErrors naming the link or joint.

    Parameters
    ----------
    urdf : str or Path
        The URDF file.
    joints : list of str, optional
        The joints to model, in chain order; default the URDF's movable joints from the
        root to ``tip_frame``, in that order. Joints left out are locked at 0
        (``pin.buildReducedModel``).
    tip_frame : str, optional
        Link or frame that ``tip_position`` and ``jacobian`` are of, moved by every
        modelled joint; default the URDF's last link (with ``joints``, the last link the
        last of them moves).
    gravity : 3 floats
        Gravity in the base frame [m/s^2]; the paper arm's frame has it along base +x,
        (9.81, 0, 0) for urdf/twolink.urdf.
    mass_scale : float
        Every link's mass and inertia times this (1 = the URDF's), as the paper arm's
        ``ArmParameters.with_mass_scale``: a controller's model that is off by a factor.

    """

    def __init__(self, urdf, joints=None, tip_frame=None, gravity=URDF_GRAVITY,
                 mass_scale: float = 1.0):
        self.urdf = Path(urdf)
        tree, full = _load(self.urdf)
        if joints is None:
            joints = chain_joints(full, _tip_frame(full, tip_frame, self.urdf))
        self.model = _reduced(full, joints, self.urdf)
        self.joint_names = list(self.model.names)[1:]
        _check_mimic(tree, self.joint_names, self.urdf)
        self.tip_frame = _tip_frame(full, tip_frame, self.urdf, self.joint_names)
        self.model.gravity.linear = np.array(vector('model.gravity', gravity, size=3))
        scale = bounds_of(UrdfArm, 'mass_scale').check_finite('model.mass_scale', mass_scale)
        for body in range(1, self.model.njoints):
            link = self.model.inertias[body]
            self.model.inertias[body] = pin.Inertia(link.mass * scale, link.lever,
                                                    link.inertia * scale)
        self.data = self.model.createData()
        # The same arm without gravity: RNEA on it at a = 0 is C(q, v) v in one pass.
        self._no_gravity = self.model.copy()
        self._no_gravity.gravity.linear = np.zeros(3)
        self._no_gravity_data = self._no_gravity.createData()

        self.n = self.model.nv
        # The URDF's root link: the frame the arm is fixed to (rviz's fixed frame).
        self.root_frame = tree.root
        self._tip_id = self.model.getFrameId(self.tip_frame)
        self._zero = np.zeros(self.n)
        self._below_diagonal = np.tril(np.ones((self.n, self.n), dtype=bool), -1)
        self._continuous = _ContinuousJoints(self.model)

        model = self.model
        self.effort_limit = np.array(model.effortLimit)
        self.velocity_limit = np.array(model.velocityLimit)
        self.position_lower = self._continuous.angles(model.lowerPositionLimit, -np.inf)
        self.position_upper = self._continuous.angles(model.upperPositionLimit, np.inf)
        self.friction = JointFriction(np.array(model.damping), np.array(model.friction))
        _check_masses(self, tree)

    def _vec(self, name, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,):
            raise InputError(f'{name}: expected shape ({self.n},), got {x.shape}')
        return x

    def _q(self, q) -> np.ndarray:
        """Return Pinocchio's configuration (nq,) of the joint angles ``q`` (n,)."""
        return self._continuous.configuration(self._vec('q', q))

    def inertia(self, q) -> np.ndarray:
        """Inertia matrix B(q) by CRBA, symmetric, (n, n)."""
        b = pin.crba(self.model, self.data, self._q(q))
        # CRBA fills the upper half; the Python binding copies it down today, and this
        # copy (1 us, np.triu costs 15) keeps B symmetric should a binding not.
        np.copyto(b, b.T, where=self._below_diagonal)
        return b

    def coriolis(self, q, v) -> np.ndarray:
        """Coriolis matrix C(q, v) with dB/dt - 2C skew-symmetric, (n, n)."""
        return pin.computeCoriolisMatrix(self.model, self.data, self._q(q),
                                         self._vec('v', v))

    def coriolis_torque(self, q, v) -> np.ndarray:
        """Velocity torque C(q, v) v: RNEA at a = 0 without gravity, (n,)."""
        return pin.rnea(self._no_gravity, self._no_gravity_data, self._q(q),
                        self._vec('v', v), self._zero)

    def gravity(self, q) -> np.ndarray:
        """Gravity torque g(q), (n,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._q(q))

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """Rigid-body torque B a + C v + g by RNEA, no friction or contact, (n,)."""
        return pin.rnea(self.model, self.data, self._q(q), self._vec('v', v),
                        self._vec('a', a))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Rigid-body acceleration B^-1 (tau - C v - g) by ABA, no friction, (n,)."""
        return pin.aba(self.model, self.data, self._q(q), self._vec('v', v),
                       self._vec('tau', tau))

    def jacobian(self, q) -> np.ndarray:
        """Return the tip's translational Jacobian, base axes (LOCAL_WORLD_ALIGNED), (3, n)."""
        jac = pin.computeFrameJacobian(self.model, self.data, self._q(q), self._tip_id,
                                       pin.LOCAL_WORLD_ALIGNED)
        return jac[:3]

    def tip_position(self, q) -> np.ndarray:
        """Position of the tip frame in the base frame [m], (3,)."""
        pin.forwardKinematics(self.model, self.data, self._q(q))
        return pin.updateFramePlacement(self.model, self.data, self._tip_id).translation.copy()

    def tip_positions(self, q) -> np.ndarray:
        """Tip positions (N, 3) in the base frame of joint positions ``q`` (N, n)."""
        return np.array([self.tip_position(row) for row in q]).reshape(-1, 3)

    def kinetic_energy(self, q, v) -> float:
        """Kinetic energy 1/2 v^T B(q) v [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, self._q(q),
                                              self._vec('v', v)))

    def potential_energy(self, q) -> float:
        """Potential energy -sum_i m_i g . c_i(q) [J], c_i the centres of mass (base frame)."""
        return float(pin.computePotentialEnergy(self.model, self.data, self._q(q)))


def resolve_urdf(path) -> Path:
    """
    Return the file that ``path`` names: a path, or a ROS ``package://<package>/<file>``.

    A package URL is looked up in the package's share folder (ament index, as ROS does),
    and for this package also beside this module (an install without the index, or the
    source tree).
    """
    text = str(path)
    if not text.startswith('package://'):
        return Path(text)
    package, _, relative = text[len('package://'):].partition('/')
    roots = []
    try:
        from ament_index_python.packages import get_package_share_directory
        roots.append(Path(get_package_share_directory(package)))
    except (ImportError, LookupError, OSError):  # no index (a pip install), or not in it
        pass
    if package == 'twolink_ros':
        # Installed: <prefix>/lib/pythonX.Y/site-packages/twolink_ros/core/this file;
        # the source tree: <tree>/twolink_ros/core/this file.
        here = Path(__file__).resolve().parents
        roots += [here[min(5, len(here) - 1)] / 'share' / package, here[2]]
    for root in roots:
        if (root / relative).is_file():
            return root / relative
    raise ConfigError(f'model.urdf: {text!r} not found (looked in '
                      f'{", ".join(str(r) for r in roots) or "no share folder of " + package})')


class UrdfJoint(NamedTuple):
    """A joint of a URDF as its text gives it (``read_urdf``); ``mimic``: the joint it copies."""

    name: str
    kind: str
    parent: str
    child: str
    mimic: Optional[str]


class UrdfTree(NamedTuple):
    """
    The tree of a URDF, checked (``read_urdf``) before Pinocchio sees it.

    ``masses``: link name -> its ``<mass>`` [kg], None without ``<inertial>``; ``joints``
    by name, in the file's order; ``root``: the link no joint has as child; ``xml``: the
    checked document, as Pinocchio is to read it.
    """

    masses: Dict[str, Optional[float]]
    joints: Dict[str, UrdfJoint]
    root: str
    xml: str


def read_urdf(path: Path) -> UrdfTree:
    """
    Read and check the URDF file ``path`` within the bounds above; one ConfigError per fault.

    Faults named here, each in one line: a file too large, too many links or too deep, a
    broken document, duplicate names, a joint of an unknown type or whose parent or child
    is not a link, a zero or non-finite axis, a closed kinematic loop, two roots, a
    negative or non-finite mass, an inertia tensor that is not positive semi-definite,
    a ``<mimic>`` of no joint.
    """
    if not path.is_file():
        raise ConfigError(f'model.urdf: no such file {str(path)!r}')
    where = f'model.urdf: {str(path)!r}'
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise ConfigError(f'{where}: {size} bytes, more than the {MAX_URDF_BYTES} a URDF '
                          'may have (MAX_URDF_BYTES)')
    try:
        with open(path, 'rb') as stream:
            data = stream.read(MAX_URDF_BYTES + 1)
    except OSError as err:
        raise ConfigError(f'{where}: cannot read: {err.strerror}') from None
    if len(data) > MAX_URDF_BYTES:  # it grew since stat
        raise ConfigError(f'{where}: more than the {MAX_URDF_BYTES} bytes a URDF may have '
                          '(MAX_URDF_BYTES)')
    robot = _parse_xml(data, where)
    masses = {}
    joints = {}
    for element in robot:
        if element.tag == 'link':
            name = _name(element, 'link', where)
            if name in masses:
                raise ConfigError(f'{where}: two links named {name!r}')
            masses[name] = _link_mass(element, f'{where}: link {name!r}')
        elif element.tag == 'joint':
            joint = _joint(element, where)
            if joint.name in joints:
                raise ConfigError(f'{where}: two joints named {joint.name!r}')
            joints[joint.name] = joint
    if not masses:
        raise ConfigError(f'{where}: no <link> in <robot>')
    root = _check_tree(masses, joints, where)
    return UrdfTree(masses, joints, root, ElementTree.tostring(robot, encoding='unicode'))


def _parse_xml(data: bytes, where: str):
    """Return the <robot> element of ``data``, its nesting and links within the bounds."""
    parser = ElementTree.XMLPullParser(events=('start', 'end'))
    depth = links = 0
    robot = None
    try:
        for offset in range(0, len(data), 1 << 16):
            parser.feed(data[offset:offset + (1 << 16)])
            for event, element in parser.read_events():
                if event == 'end':
                    depth -= 1
                    continue
                depth += 1
                if robot is None:
                    robot = element
                if depth > MAX_XML_NESTING:
                    raise ConfigError(f'{where}: elements nested more than {MAX_XML_NESTING} '
                                      'deep, the most a URDF may have (MAX_XML_NESTING)')
                links += depth == 2 and element.tag == 'link'
                if links > MAX_URDF_LINKS:
                    raise ConfigError(f'{where}: more than the {MAX_URDF_LINKS} links a '
                                      'URDF may have (MAX_URDF_LINKS)')
        parser.close()
    except ElementTree.ParseError as err:
        raise ConfigError(f'{where}: cannot parse: {err}') from None
    if robot is None or robot.tag != 'robot':
        tag = 'nothing' if robot is None else f'<{robot.tag}>'
        raise ConfigError(f'{where}: cannot parse: not a URDF (its root element is {tag}, '
                          'not <robot>)')
    return robot


def _name(element, what: str, where: str) -> str:
    name = element.get('name')
    if not name:
        raise ConfigError(f'{where}: a <{what}> without a name')
    return name


def _numbers(where: str, element, attribute: str, count: int, default=None) -> np.ndarray:
    """Return ``count`` finite floats of ``element``'s ``attribute`` (``default`` if absent)."""
    text = None if element is None else element.get(attribute)
    if text is None:
        if default is None:
            raise ConfigError(f'{where}: <{element.tag}> has no {attribute}')
        return np.array(default, dtype=float)
    try:
        values = np.array([float(item) for item in text.split()])
    except ValueError:
        values = None
    if values is None or values.size != count or not np.isfinite(values).all():
        raise ConfigError(f'{where}: <{element.tag} {attribute}="{text}">: expected '
                          f'{count} finite number{"s" if count > 1 else ""}')
    return values


def _origin(where: str, element) -> None:
    origin = element.find('origin')
    if origin is not None:
        _numbers(where, origin, 'xyz', 3, (0.0, 0.0, 0.0))
        _numbers(where, origin, 'rpy', 3, (0.0, 0.0, 0.0))


def _link_mass(link, where: str) -> Optional[float]:
    """Return the mass of ``link`` [kg] (None: no <inertial>), its inertial checked."""
    inertial = link.find('inertial')
    if inertial is None:
        return None
    _origin(where, inertial)
    mass = inertial.find('mass')
    if mass is None:
        raise ConfigError(f'{where}: <inertial> without <mass>')
    value = float(_numbers(where, mass, 'value', 1)[0])
    if value < 0.0:
        raise ConfigError(f'{where}: <mass value="{mass.get("value")}">: a mass is >= 0')
    tensor = inertial.find('inertia')
    if tensor is None:
        raise ConfigError(f'{where}: <inertial> without <inertia>')
    xx, xy, xz, yy, yz, zz = (float(_numbers(where, tensor, key, 1)[0])
                              for key in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz'))
    eigenvalues = np.linalg.eigvalsh([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if eigenvalues[0] < -1e-12 * max(1.0, abs(eigenvalues[-1])):
        raise ConfigError(f'{where}: <inertia> is not positive semi-definite (eigenvalues '
                          f'{", ".join(f"{e:.3g}" for e in eigenvalues)} kg m^2): not a body')
    return value


def _joint(element, where: str) -> UrdfJoint:
    name = _name(element, 'joint', where)
    where = f'{where}: joint {name!r}'
    kind = element.get('type')
    if kind not in MOVING_TYPES + ('fixed',):
        raise ConfigError(f'{where}: type {kind!r} is none of '
                          f'{", ".join(MOVING_TYPES + ("fixed",))}')
    links = []
    for end in ('parent', 'child'):
        tag = element.find(end)
        if tag is None or not tag.get('link'):
            raise ConfigError(f'{where}: no <{end} link="...">')
        links.append(tag.get('link'))
    _origin(where, element)
    if kind in AXIS_TYPES:
        axis = element.find('axis')
        if axis is not None and not np.any(_numbers(where, axis, 'xyz', 3, (1.0, 0.0, 0.0))):
            raise ConfigError(f'{where}: <axis xyz="{axis.get("xyz")}">: a {kind} joint '
                              'needs a non-zero axis')
    limit = element.find('limit')
    if kind in ('revolute', 'prismatic') and limit is None:
        raise ConfigError(f'{where}: a {kind} joint needs <limit effort="..." '
                          'velocity="..." lower="..." upper="...">')
    if limit is not None:
        for key, default in (('lower', (0.0,)), ('upper', (0.0,)), ('effort', None),
                             ('velocity', None)):
            _numbers(where, limit, key, 1, default)
    mimic = element.find('mimic')
    if mimic is not None and not mimic.get('joint'):
        raise ConfigError(f'{where}: <mimic> names no joint')
    return UrdfJoint(name, kind, links[0], links[1], None if mimic is None else mimic.get('joint'))


def _check_tree(masses, joints, where: str) -> str:
    """Return the root link of ``joints`` over ``masses``' links, checked to form one tree."""
    parent_joint = {}
    group = {link: link for link in masses}  # union-find: links joined by a joint so far
    neighbours = {link: [] for link in masses}

    def find(link):
        while group[link] != link:
            group[link] = group[group[link]]
            link = group[link]
        return link

    for joint in joints.values():
        for end, link in (('parent', joint.parent), ('child', joint.child)):
            if link not in masses:
                raise ConfigError(f'{where}: joint {joint.name!r}: {end} link {link!r} is not '
                                  'a <link> of the file')
        if joint.mimic is not None and joint.mimic not in joints:
            raise ConfigError(f'{where}: joint {joint.name!r}: <mimic joint='
                              f'"{joint.mimic}"> is not a joint of the file')
        if find(joint.parent) == find(joint.child):
            loop = _path(neighbours, joint.child, joint.parent) + [joint.name]
            raise ConfigError(f"{where}: a closed kinematic loop: joints {', '.join(loop)} "
                              'join their links in a ring; a URDF is a tree (model a closing '
                              'joint as a constraint, not a joint)')
        if joint.child in parent_joint:
            raise ConfigError(f'{where}: link {joint.child!r} is the child of two joints, '
                              f'{parent_joint[joint.child]!r} and {joint.name!r}; a link '
                              'has one parent')
        group[find(joint.child)] = find(joint.parent)
        parent_joint[joint.child] = joint.name
        neighbours[joint.parent].append((joint.child, joint.name))
        neighbours[joint.child].append((joint.parent, joint.name))
    roots = [link for link in masses if link not in parent_joint]
    if len(roots) > 1:
        shown = ', '.join(repr(r) for r in roots[:5]) + (', ...' if len(roots) > 5 else '')
        raise ConfigError(f"{where}: {len(roots)} roots (links that are no joint's child): "
                          f'{shown}; a URDF has one (join them by joints)')
    children = {}
    for joint in joints.values():
        children.setdefault(joint.parent, []).append(joint.child)
    depth = {roots[0]: 0}
    todo = [roots[0]]
    while todo:
        link = todo.pop()
        for child in children.get(link, ()):
            depth[child] = depth[link] + 1
            if depth[child] > MAX_URDF_DEPTH:
                raise ConfigError(f'{where}: link {child!r} is more than {MAX_URDF_DEPTH} '
                                  f'joints from the root {roots[0]!r}, the most a URDF may '
                                  'have (MAX_URDF_DEPTH)')
            todo.append(child)
    return roots[0]


def _path(neighbours, start: str, goal: str) -> list:
    """Return the joints on the path from link ``start`` to ``goal`` in a forest, in order."""
    came = {start: None}
    todo = [start]
    while todo and goal not in came:
        link = todo.pop()
        for other, joint in neighbours[link]:
            if other not in came:
                came[other] = (link, joint)
                todo.append(other)
    path = []
    link = goal
    while came[link] is not None:
        link, joint = came[link]
        path.append(joint)
    return path[::-1]


def _load(path: Path):
    """Return the URDF's tree (``read_urdf``) and Pinocchio's model of it."""
    tree = read_urdf(path)
    # urdfdom writes its reasons to stderr (several lines, beside Pinocchio's vaguer
    # exception): catch them for the one line; on success pass them on.
    if sys.stderr is not None:
        sys.stderr.flush()
    with tempfile.TemporaryFile() as said:
        saved = os.dup(2)  # fd 2 itself: urdfdom writes there, not to sys.stderr
        os.dup2(said.fileno(), 2)
        try:
            model, error = pin.buildModelFromXML(tree.xml), None
        except (RuntimeError, ValueError) as err:
            model, error = None, err
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        said.seek(0)
        text = said.read().decode(errors='replace')
    if error is None:
        if text and sys.stderr is not None:
            sys.stderr.write(text)
        return tree, model
    reasons = [line.split(':', 1)[1].strip() for line in text.splitlines()
               if line.startswith('Error:')]
    cause = ' '.join((reasons[0] if reasons else str(error)).split())
    raise ConfigError(f'model.urdf: cannot parse {str(path)!r}: {cause}')


def chain_joints(model, frame: str) -> list:
    """Return the names of the joints from the root of ``model`` to ``frame``, root first."""
    joint = model.frames[model.getFrameId(frame)].parentJoint
    chain = []
    while joint > 0:
        chain.append(model.names[joint])
        joint = model.parents[joint]
    return chain[::-1]


def _reduced(full, joints, path: Path):
    """Return ``full`` with every joint but ``joints`` locked at 0, checked to be serial."""
    names = list(full.names)[1:]
    if isinstance(joints, str):
        raise ConfigError(f'model.joints: expected a list of joint names, got {joints!r}')
    keep = [str(name) for name in joints]
    unknown = [name for name in keep if name not in names]
    if unknown:
        raise ConfigError(f'model.joints: {unknown} not in {str(path)!r} '
                          f'(its joints: {names})')
    if len(set(keep)) != len(keep):
        raise ConfigError(f'model.joints: a joint is named twice in {keep}')
    if keep != [name for name in names if name in keep]:
        raise ConfigError(f'model.joints: give the joints in chain order {names}, '
                          f'got {keep}')
    if not keep:
        raise ConfigError(f'model.joints: no joint to model in {str(path)!r}')
    locked = [full.getJointId(name) for name in names if name not in keep]
    model = (pin.buildReducedModel(full, locked, pin.neutral(full)) if locked
             else full.copy())
    for index in range(1, model.njoints):
        joint, name = model.joints[index], model.names[index]
        # One velocity, one coordinate (revolute, prismatic) or two (continuous: cos, sin).
        if joint.nv != 1 or joint.nq not in (1, 2):
            raise ConfigError(f'model.joints: {name} has {joint.nq} coordinates and '
                              f'{joint.nv} velocities ({joint.shortname()}); only '
                              'revolute, continuous and prismatic joints are modelled, lock '
                              'it by leaving it out of model.joints')
        if model.parents[index] != index - 1:
            raise ConfigError(f'model.joints: {name} does not follow '
                              f'{model.names[index - 1]} (the URDF branches); list one '
                              'chain in model.joints')
    return model


class _ContinuousJoints:
    """
    Joint angles (n,) to Pinocchio's configuration (nq,) and back for per-coordinate data.

    Pinocchio gives a continuous joint two coordinates, (cos q, sin q), and one velocity;
    every other modelled joint one of each. The arm's state stays one angle per joint.
    """

    def __init__(self, model):
        joints = list(model.joints)[1:]
        plain = [joint for joint in joints if joint.nq == 1]
        continuous = [joint for joint in joints if joint.nq == 2]
        self.n, self.nq = model.nv, model.nq
        self.plain_q = np.array([joint.idx_q for joint in plain], dtype=int)
        self.plain_v = np.array([joint.idx_v for joint in plain], dtype=int)
        self.cos_q = np.array([joint.idx_q for joint in continuous], dtype=int)
        self.continuous_v = np.array([joint.idx_v for joint in continuous], dtype=int)
        self.any = bool(continuous)

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Return Pinocchio's configuration vector (nq,) of the angles ``q`` (n,)."""
        if not self.any:
            return q
        config = np.empty(self.nq)
        config[self.plain_q] = q[self.plain_v]
        angles = q[self.continuous_v]
        config[self.cos_q] = np.cos(angles)
        config[self.cos_q + 1] = np.sin(angles)
        return config

    def angles(self, per_coordinate, continuous: float) -> np.ndarray:
        """Return per joint (n,) a per-coordinate vector (nq,); ``continuous`` for those."""
        out = np.full(self.n, continuous)
        out[self.plain_v] = np.asarray(per_coordinate)[self.plain_q]
        return out


def _check_mimic(tree: UrdfTree, modelled, path: Path) -> None:
    """Refuse a ``<mimic>`` joint that is, or copies, a modelled joint (not modelled)."""
    for joint in tree.joints.values():
        if joint.mimic is not None and (joint.name in modelled or joint.mimic in modelled):
            raise ConfigError(f'model.urdf: {str(path)!r}: joint {joint.name!r} mimics '
                              f'{joint.mimic!r} (<mimic>): the constraint is not modelled '
                              '(they would move independently); lock both by leaving them '
                              'out of model.joints')


def _check_masses(arm: 'UrdfModel', tree: UrdfTree) -> None:
    """Refuse a moving link without mass, or B(q) singular (at two poses), naming the link."""
    where = f'model.urdf: {str(arm.urdf)!r}'
    for index, name in enumerate(arm.joint_names, start=1):
        if not arm.model.inertias[index].mass > 0.0:  # with the links fixed to it
            link = tree.joints[name].child
            mass = tree.masses[link]
            has = 'no <inertial>' if mass is None else f'mass {mass:g}'
            raise ConfigError(f'{where}: link {link!r} moves with joint {name!r} but has '
                              f'{has} and no link fixed to it has a mass; a moving link '
                              'needs a mass > 0')
    lower = np.where(np.isfinite(arm.position_lower), arm.position_lower, -np.pi)
    upper = np.where(np.isfinite(arm.position_upper), arm.position_upper, np.pi)
    for q in (np.zeros(arm.n), np.random.default_rng(0).uniform(lower, upper)):
        b = arm.inertia(q)
        if not np.isfinite(b).all():
            raise ConfigError(f'{where}: B(q) is not finite at q = {np.round(q, 3).tolist()} '
                              '(masses or lengths out of range)')
        index = _singular_joint(b)
        if index is not None:
            name = arm.joint_names[index]
            raise ConfigError(f'{where}: the mass matrix B(q) is singular: link '
                              f'{tree.joints[name].child!r} and the links it carries have no '
                              f'inertia about joint {name!r} (zero inertia tensors, or point '
                              'masses on its axis)')


def _singular_joint(b: np.ndarray) -> Optional[int]:
    """
    Return the deepest joint j whose block B[j:, j:] is singular, or None if B is definite.

    The pivots of the Cholesky factor of B with rows and columns reversed are those of
    the trailing blocks, the tip's first; a pivot below 1e-12 of B's largest diagonal
    entry is taken as zero (the round-off of a zero is ~1e-16 of it).
    """
    n = len(b)
    tolerance = 1e-12 * max(float(np.abs(np.diag(b)).max()), np.finfo(float).tiny)
    reversed_b = b[::-1, ::-1]
    try:
        pivots = np.diag(np.linalg.cholesky(reversed_b)) ** 2
    except np.linalg.LinAlgError:  # not definite: the pivots one by one
        pivots = np.empty(n)
        schur = reversed_b.copy()
        for k in range(n):
            pivots[k] = schur[k, k]
            if not pivots[k] > tolerance:
                break
            schur[k + 1:, k + 1:] -= np.outer(schur[k + 1:, k], schur[k, k + 1:]) / pivots[k]
    small = np.flatnonzero(~(pivots > tolerance))
    return None if small.size == 0 else n - 1 - int(small[0])


def _tip_frame(model, tip_frame, path: Path, joints=None) -> str:
    """
    Return the tip frame: ``tip_frame``, checked to be moved by every joint of ``joints``.

    None is the URDF's last link, or with ``joints`` the last link their last one moves.
    """
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    if tip_frame is not None and (not isinstance(tip_frame, str)
                                  or not model.existFrame(tip_frame)):
        raise ConfigError(f'model.tip_frame: no frame {tip_frame!r} in {str(path)!r} '
                          f'(its links: {links})')
    if not joints:
        return links[-1] if tip_frame is None else tip_frame

    def moving(frame):
        """Return the joints that move ``frame``, root first."""
        return chain_joints(model, frame)

    if tip_frame is None:
        return [link for link in links if joints[-1] in moving(link)][-1]
    missing = [name for name in joints if name not in moving(tip_frame)]
    if missing:
        raise ConfigError(f'model.tip_frame: {tip_frame!r} is not on the chain of '
                          f'model.joints: {", ".join(missing)} do not move it (the joints '
                          f'that do: {moving(tip_frame) or "none"}); give a link at or '
                          f'beyond {joints[-1]}')
    return tip_frame
