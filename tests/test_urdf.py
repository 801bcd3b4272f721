"""A ROS robot description through ``--model``: URDF and xacro, on stand-ins written here."""

import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ddmr_mj.control import lowlevel
from ddmr_mj.control.trajectories import builtin
from ddmr_mj.core.exits import UsageError
from ddmr_mj.model import urdf
from ddmr_mj.model.calibration import Calibration
from ddmr_mj.model.robot import NominalParameters, RobotIndex, floor_note, load_model, model_sha256

REPO = Path(__file__).resolve().parent.parent
BURGER = REPO / "examples" / "robots" / "turtlebot3_burger" / "turtlebot3_burger.urdf"

#: A two-wheel robot as ROS packages write one: a massless footprint root, a fixed base
#: link, wheels turned by rpy so that they spin about their own z, a caster box, visual
#: meshes that are not there, and one collision mesh that is not there either.
URDF = """<?xml version="1.0"?>
<robot name="standin">
  <link name="base_footprint"/>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/><child link="base_link"/><origin xyz="0 0 0.010"/>
  </joint>
  <link name="base_link">
    <visual><geometry><mesh filename="package://standin_description/meshes/base.stl"/>
    </geometry></visual>
    <collision><origin xyz="-0.03 0 0.08"/><geometry><box size="0.14 0.14 0.12"/></geometry>
    </collision>
    <collision><geometry><mesh filename="package://standin_description/meshes/bump.stl"/>
    </geometry></collision>
    <inertial><origin xyz="-0.02 0 0.05"/><mass value="0.9"/>
      <inertia ixx="2e-3" ixy="0" ixz="0" iyy="2e-3" iyz="0" izz="2e-3"/></inertial>
  </link>
  {wheels}
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/><child link="caster_link"/><origin xyz="-0.08 0 -0.002"/>
  </joint>
  <link name="caster_link">
    <collision><geometry><box size="0.03 0.02 0.012"/></geometry></collision>
    <inertial><mass value="0.005"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
</robot>
"""
WHEEL = """
  <joint name="wheel_{side}_joint" type="continuous">
    <parent link="base_link"/><child link="wheel_{side}_link"/>
    <origin xyz="0 {y} 0.023" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="wheel_{side}_link">
    <collision><geometry>{shape}</geometry></collision>
    <inertial><mass value="0.03"/>
      <inertia ixx="1.1e-5" ixy="0" ixz="0" iyy="1.1e-5" iyz="0" izz="2.1e-5"/></inertial>
  </link>"""
CYLINDER = '<cylinder length="0.018" radius="0.033"/>'
#: The HBE-RoboCar's motor, for the stand-ins' robot files.
DCMOTOR = """
[dcmotor]
gear = 30
resistance = 7.5
motorconst = 0.0116
armature = 1e-6
voltage = 12
"""
ROBOT_FILE = """
[rename]
base_footprint = "chassis"
wheel_left_link = "wheel_l"
wheel_left_joint = "wheel_l_joint"
wheel_right_link = "wheel_r"
wheel_right_joint = "wheel_r_joint"

[caster]
bodies = ["caster_link"]
""" + DCMOTOR + """
[encoder]
counts_per_wheel_rev = 4096
"""


def standin(tmp_path: Path, shape: str = CYLINDER, extra: str = "", name: str = "standin",
            text: str = URDF) -> Path:
    """The stand-in URDF and its robot file (``extra`` appended) in ``tmp_path``."""
    wheels = "".join(WHEEL.format(side=s, y=y, shape=shape)
                     for s, y in (("left", 0.08), ("right", -0.08)))
    path = tmp_path / f"{name}.urdf"
    path.write_text(text.replace("{wheels}", wheels))
    (tmp_path / f"{name}.robot.toml").write_text(ROBOT_FILE + extra)
    return path


def lowest(model: mujoco.MjModel, geoms) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return min(urdf.lowest_point(model, data, g) for g in geoms)


def test_a_urdf_robot_is_free_on_the_floor_with_its_links_and_the_dropped_mesh_said(tmp_path):
    """The root link gets the free joint, every link stays a body named as in the URDF,
    the robot stands on the floor (its lowest collision geom at z = 0), the tyres are the
    wheels' one collision geom each, and one line names the collision mesh that was
    dropped (the visual meshes go without a word: MuJoCo discards visuals)."""
    # The footprint 4 cm above the base link's usual place: the robot is lowered onto the
    # floor, whatever the URDF's root frame.
    path = standin(tmp_path, text=URDF.replace('<origin xyz="0 0 0.010"/>',
                                               '<origin xyz="0 0 0.050"/>'))
    model = load_model(path)
    idx = RobotIndex.from_model(model)
    assert model.body("chassis").pos[2] == pytest.approx(-0.04, abs=1e-9)
    assert model.joint("root").type == mujoco.mjtJoint.mjJNT_FREE
    assert model.body(int(model.joint("root").bodyid[0])).name == "chassis"
    assert {model.body(b).name for b in range(model.nbody)} >= {
        "chassis", "base_link", "wheel_l", "wheel_r", "caster_link"}
    solid = [g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]]
    assert abs(lowest(model, solid)) < 1e-9
    assert idx.wheels == ("l", "r") and model.geom("wheel_l_tyre").size[0] == 0.033
    note = floor_note(path)
    assert "1 collision mesh(es)" in note and "base_link" in note and "no floor" in note
    assert "1 visual mesh(es) not found" in note
    # The caster's geoms are frictionless on the floor (a ball), the others are not: condim
    # 1 at a priority above the floor's, whose condim 3 wins a tie (MuJoCo takes the larger;
    # survivor N24 of the eighth set).
    assert model.geom_condim[model.body("caster_link").geomadr[0]] == 1
    assert model.geom_priority[model.body("caster_link").geomadr[0]] == 1
    assert model.geom_condim[model.geom("wheel_l_tyre").id] == 3


def test_a_urdf_wheels_spin_inertia_is_about_its_axle_and_its_encoder_counts_the_wheel(tmp_path):
    """A URDF wheel spins about its own z (izz = 2.1e-5 here), which MuJoCo's principal
    axes put first, not second; and an output-shaft encoder's counts per wheel turn are
    what the robot file says (4096), whatever the gear."""
    params = NominalParameters.from_model(load_model(standin(tmp_path)))
    assert params.wheel_inertia == pytest.approx(2.1e-5, rel=1e-12)
    assert params.encoder_counts_per_wheel_rev == 4096
    assert params.half_track == pytest.approx(0.08, rel=1e-12)
    assert params.mass == pytest.approx(0.9 + 2 * 0.03 + 0.005, rel=1e-12)


def test_a_package_mesh_is_found_and_a_missing_or_unreadable_one_dropped(tmp_path,
                                                                         monkeypatch):
    """``package://PKG/...`` is found beside the file's ancestors (a ROS workspace) or under
    ROS_PACKAGE_PATH; a mesh MuJoCo cannot read (a COLLADA file) is dropped like a missing
    one."""
    pkg = tmp_path / "ws" / "standin_description"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "urdf").mkdir()
    obj = "v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nv 0 0 0.01\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    (pkg / "meshes" / "bump.obj").write_text(obj)
    path = standin(pkg / "urdf", text=URDF.replace("bump.stl", "bump.obj"))
    found = urdf.files_read(path)
    assert found == [pkg / "meshes" / "bump.obj"]
    assert "collision mesh" not in (floor_note(path) or "")
    model = load_model(path)
    assert mujoco.mjtGeom.mjGEOM_MESH in model.geom_type
    # The same package found under ROS_PACKAGE_PATH from a URDF outside it.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    moved = standin(elsewhere, text=URDF.replace("bump.stl", "bump.obj"))
    assert urdf.files_read(moved) == []
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws"))
    assert urdf.files_read(moved) == [pkg / "meshes" / "bump.obj"]
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    # Its bytes are in the calibration's key.
    before = model_sha256(path)
    (pkg / "meshes" / "bump.obj").write_text(obj.replace("v 0.01 0 0", "v 0.02 0 0"))
    assert model_sha256(path) != before
    # A COLLADA mesh is dropped, and said so.
    text = path.read_text().replace("bump.obj", "bump.dae")
    (pkg / "meshes" / "bump.dae").write_text("<COLLADA/>")
    path.write_text(text)
    assert "1 collision mesh(es)" in floor_note(path)


def test_xacro_is_expanded_with_find_and_refused_in_one_line_without_the_package(tmp_path,
                                                                                 monkeypatch):
    """A ``.urdf.xacro`` with a property, a macro for the wheels and an include through
    ``$(find PKG)`` compiles to the same robot as the plain URDF; without the xacro package
    it is one line naming the extra and the command that expands it."""
    pytest.importorskip("xacro")
    pkg = tmp_path / "standin_description"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "package.xml").write_text("<package><name>standin_description</name></package>")
    (pkg / "urdf" / "props.xacro").write_text(
        '<robot xmlns:xacro="http://ros.org/wiki/xacro">'
        '<xacro:property name="track" value="0.08"/></robot>')
    wheel = WHEEL.replace('y="{y}"', 'y="${y}"').format(side="${side}", y="{y}", shape=CYLINDER)
    wheel = wheel.replace("0 {y} 0.023", "0 ${y} 0.023")
    text = URDF.replace('<robot name="standin">', '<robot name="standin" xmlns:xacro='
                        '"http://ros.org/wiki/xacro">\n<xacro:include filename="$(find '
                        'standin_description)/urdf/props.xacro"/>\n<xacro:macro name="wheel"'
                        f' params="side y">{wheel}</xacro:macro>')
    text = text.replace("{wheels}", '<xacro:wheel side="left" y="${track}"/>'
                        '<xacro:wheel side="right" y="${-track}"/>')
    path = pkg / "urdf" / "standin.urdf.xacro"
    path.write_text(text)
    (pkg / "urdf" / "standin.urdf.robot.toml").write_text(ROBOT_FILE)
    (tmp_path / "plain").mkdir()
    plain = NominalParameters.from_model(load_model(standin(tmp_path / "plain")))
    got = NominalParameters.from_model(load_model(path))
    assert got == plain
    assert pkg / "urdf" / "props.xacro" in [Path(p) for p in urdf.files_read(path)]
    monkeypatch.setitem(sys.modules, "xacro", None)
    with pytest.raises(UsageError, match=r"is xacro; install the xacro package .*"
                                         r"ddmr_mj\[urdf\].* or expand it first"):
        load_model(path)


def test_each_missing_ros_package_is_named_once_in_the_note(tmp_path):
    """An accessory package included from two places (and a second one from one) reads as
    empty, and the note names each package once, in the order they were first looked up."""
    pytest.importorskip("xacro")
    path = tmp_path / "robot.urdf.xacro"
    text = ('<robot name="r" xmlns:xacro="http://ros.org/wiki/xacro">'
            '<xacro:include filename="$(find extras_a)/urdf/one.xacro"/>'
            '<xacro:include filename="$(find extras_b)/urdf/two.xacro"/>'
            '<xacro:include filename="$(find extras_a)/urdf/three.xacro"/>'
            '<link name="base"/></robot>')
    path.write_text(text)
    notes: list[str] = []
    out = urdf.expand(path, text, notes=notes)
    assert "<link" in out and 'name="base"' in out
    assert notes == [f"note: {path.name}: ROS package(s) extras_a, extras_b not found "
                     "(ROS_PACKAGE_PATH); their includes read as empty"]


def test_a_urdf_that_is_not_one_is_one_line(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text("<mujoco/>")
    with pytest.raises(UsageError, match="not a URDF: its root element is <mujoco>"):
        load_model(path)
    path.write_text("<robot><link name='a'")
    with pytest.raises(UsageError, match="cannot be loaded"):
        load_model(path)


@pytest.mark.parametrize("shape", ["cylinder", "ellipsoid"])
def test_the_robot_files_tyre_section_puts_the_wheels_on_the_explicit_tyre(tmp_path, capfd,
                                                                         shape):
    """``[tyre] explicit = true``: the tyres' MuJoCo contacts off and the plugin on them; a
    wheel the model gives as an ellipsoid becomes the cylinder that bounds it (radius the
    ellipsoid's in the wheel's plane, half-width its size along the axle), said so."""
    path = standin(tmp_path, extra="\n[tyre]\nexplicit = true\n")
    if shape == "ellipsoid":  # URDF has no ellipsoid: the stand-in's MJCF twin has one
        spec = mujoco.MjSpec.from_string(_two_wheels('type="ellipsoid" size=".033 .009 .033"',
                                                     caster=False))
        path = tmp_path / "ellipsoid.xml"
        path.write_text(spec.to_xml())
        (tmp_path / "ellipsoid.robot.toml").write_text("[tyre]\nexplicit = true\n")
    model = load_model(path)
    tyre = model.geom("wheel_l_tyre")
    assert model.nplugin == 1 and tyre.contype[0] == 0 and tyre.conaffinity[0] == 0
    assert tyre.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert tyre.size[0] == pytest.approx(0.033) and tyre.size[1] == pytest.approx(0.009)
    # The cylinder's axis is the hinge's, in the world.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    axis = data.geom_xmat[tyre.id].reshape(3, 3)[:, 2]
    assert abs(abs(axis @ data.xaxis[model.joint("wheel_l_joint").id]) - 1) < 1e-9
    err = capfd.readouterr().err
    assert ("bounds it" in err) == (shape == "ellipsoid")


def test_a_bad_tyre_or_caster_section_is_one_line(tmp_path):
    for extra, match in (("\n[tyre]\nexplicit = 1\n", r"\[tyre\] takes explicit = true"),
                         ("\n[tyre]\nexplicit = true\ndeflection_m = 'a'\n",
                          r"\[tyre\] deflection_m must be a number"),
                         ("\n[tyre]\nexplicit = true\nstiffness = 3\n",
                          r"\[tyre\] takes explicit"),
                         ("\n[caster]\nbodies = ['nowhere']\n", r"'nowhere' is not a body")):
        text = ROBOT_FILE + extra if "caster" not in extra else \
            ROBOT_FILE.replace('bodies = ["caster_link"]', "bodies = ['nowhere']")
        path = standin(tmp_path, extra="")
        (tmp_path / "standin.robot.toml").write_text(text if "caster" in extra else
                                                     ROBOT_FILE + extra)
        with pytest.raises(UsageError, match=match):
            load_model(path)


def test_a_robot_with_fast_motors_gets_the_slowest_pole_it_can_have_and_a_note(capfd):
    """The Burger's geared servo is faster open loop (46 rad/s) than a critically damped
    15 rad/s design allows; its pole is raised to the slowest feasible one, with a note;
    the HBE-RoboCar's 15 rad/s stays."""
    params = NominalParameters.from_model(load_model(BURGER))
    calib = Calibration.load(model=BURGER)
    low = lowlevel.slowest_pole(params, calib)
    assert 30 < low < 35
    pole = lowlevel.feasible_pole(params, calib, 15.0)
    assert pole == math.ceil(low)
    design = lowlevel.design(params, calib, pole=pole)
    assert np.all(np.real(design.eigenvalues) < 0)
    assert "the low-level pole is 33 rad/s, not 15" in capfd.readouterr().err
    hbe = NominalParameters.from_model(load_model())
    assert lowlevel.feasible_pole(hbe, Calibration.load(), 15.0) == 15.0
    with pytest.raises(ValueError, match="slower than the open-loop mode"):
        lowlevel.design(params, calib, pole=15.0)


def test_a_built_in_path_runs_at_the_speed_asked_and_the_cli_takes_it():
    """``--speed`` is the built-in path's cruise speed: the same geometry, driven slower."""
    own, slow = builtin("eight"), builtin("eight", speed=0.1)
    t = np.linspace(0.0, 1.0, 5)
    assert slow.speed == 0.1 and own.speed == 0.14
    assert slow.duration > own.duration * 1.3
    assert np.max(slow.sample(np.linspace(0, slow.duration, 2001)).v) == pytest.approx(0.1)
    assert builtin("square", speed=0.1).sample(t).v.max() <= 0.1
    p = subprocess.run([sys.executable, "-m", "ddmr_mj.run", "eight", "--speed", "0",
                        "--no-rrd"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--speed" in p.stderr


def test_the_burger_runs_from_its_published_urdf_and_prints_its_chi():
    """The example: the unedited URDF, its robot file and its calibration beside it; a
    short run prints the identified chi and the pole note."""
    p = subprocess.run([sys.executable, "-m", "ddmr_mj.run", "eight", "--speed", "0.1",
                        "--duration", "4", "--no-rrd", "--model", str(BURGER)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    chi = Calibration.load(model=BURGER).effective_track_ratio
    assert f"identified_chi              {chi:.4g}" in p.stdout
    assert "the low-level pole is 33 rad/s" in p.stderr


EXAMPLES = {
    "car": REPO / "examples/robots/mujoco_car/car.xml",
    "menagerie_jackal": REPO / "examples/robots/menagerie_jackal/jackal.xml",
    "burger": BURGER,
    "jackal": REPO / "examples/robots/jackal/jackal_description/urdf/jackal.urdf.xacro",
    "husky": REPO / "examples/robots/husky/husky_description/urdf/husky.urdf.xacro",
}


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_each_published_example_loads_unedited_with_its_current_calibration(name):
    """Each example is its published file and a robot file beside it: it compiles on the
    explicit tyre, its committed calibration is of it as it is now (its key covers the
    xacro's includes), and the calibration is a robot on a floor."""
    if not name.startswith(("car", "menagerie")):
        pytest.importorskip("xacro")
    path = EXAMPLES[name]
    model = load_model(path)
    assert model.nplugin == 1
    calib = Calibration.load(model=path, check_model=True).check_for(path)
    assert 1.0 <= calib.effective_track_ratio <= 5.0
    params = NominalParameters.from_model(model)
    geometry = 1 + (params.half_wheelbase / params.half_track) ** 2
    if name == "menagerie_jackal":  # its meshes not here: 1.59 kg kept as points, 1 ms
        assert model.opt.timestep == 1e-3
        assert params.mass == pytest.approx(16.523 + 4 * 0.477 + 1.587, rel=1e-9)
    if name == "jackal":  # measured 1.4918 against the driver's 1.5: 0.55% off, margin 2x
        assert abs(calib.effective_track_ratio / 1.5 - 1) < 0.011
        assert abs(calib.effective_track_ratio / geometry - 1) < 0.01
    if name == "burger":  # two wheels: no skid, chi 1.0148 (the caster's drag), margin 2x
        assert calib.effective_track_ratio < 1.03


def test_motors_from_a_brochure_are_sized_to_skid_the_loaded_robot():
    """``top_speed_mps`` is the wheels' no-load speed at the voltage, and each motor's stall
    torque skids its wheel under its share of the loaded robot on a floor of friction 1;
    the Husky's derived motor reaches 1.0 m/s unloaded and 50.6 N m at stall."""
    from ddmr_mj.model.adapt import derive, from_top_speed

    sheet = from_top_speed({"gear": 50, "voltage": 24, "top_speed_mps": 1.0, "payload_kg": 75,
                            "mechanical_time_constant_s": 0.03}, 56.582, 0.1651, 4, 9.81)
    assert sheet["no_load_speed_rpm"] == pytest.approx(1.0 / 0.1651 * 60 / (2 * math.pi))
    assert sheet["stall_torque_nm"] == pytest.approx((56.582 + 75) * 9.81 * 0.1651 / 4)
    motor = derive(sheet)[0]
    w0 = motor["voltage"] / (motor["motorconst"] * motor["gear"])  # wheel no-load, rad/s
    assert w0 * 0.1651 == pytest.approx(1.0, rel=1e-12)
    stall = motor["gear"] * motor["motorconst"] * motor["voltage"] / motor["resistance"]
    assert stall == pytest.approx(sheet["stall_torque_nm"], rel=1e-12)
    params = NominalParameters.from_model(load_model(EXAMPLES["husky"]))
    assert params.no_load_wheel_speed * params.wheel_radius == pytest.approx(1.0, rel=1e-9)
    for bad in ({"payload_kg": -1}, {"top_speed_mps": 0}, {"top_speed_mps": True}):
        with pytest.raises(ValueError, match=r"\[dcmotor\] (payload_kg|top_speed_mps)"):
            from_top_speed({"gear": 50, "voltage": 24, "top_speed_mps": 1.0,
                            "payload_kg": 75, **bad}, 50.0, 0.1, 4)


def test_a_published_example_runs_a_small_monte_carlo_printing_its_chi(tmp_path):
    """The acceptance's third command on the Jackal, at 2 robots and 4 s."""
    pytest.importorskip("xacro")
    path = EXAMPLES["jackal"]
    p = subprocess.run([sys.executable, "-m", "ddmr_mj.study.montecarlo", "eight", "--runs", "2",
                        "--duration", "4", "--estimators", "ekf,odometry", "--model",
                        str(path), "--out", str(tmp_path / "mc")],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    chi = Calibration.load(model=path).effective_track_ratio
    assert f"robot jackal.urdf.xacro: identified chi = {chi:.4f}" in p.stdout


#: A published-style MJCF car: wheels behind the chassis origin, driven by motors on
#: tendons, each wheel joint sharing its name with a sensor, an unnamed free joint.
CAR = """<mujoco>
  <worldbody>
    <geom type="plane" size="3 3 .01"/>
    <body name="car" pos="0 0 .03">
      <freejoint/>
      <geom type="box" size=".06 .04 .01" pos="-.02 0 .01"/>
      <geom name="caster" pos=".08 0 -.015" type="sphere" size=".015" condim="1" priority="1"/>
      <body name="left wheel" pos="-.07 .06 0" zaxis="0 1 0">
        <joint name="left"/><geom type="cylinder" size=".03 .01"/>
      </body>
      <body name="right wheel" pos="-.07 -.06 0" zaxis="0 1 0">
        <joint name="right"/><geom type="cylinder" size=".03 .01"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="forward"><joint joint="left" coef=".5"/><joint joint="right" coef=".5"/></fixed>
  </tendon>
  <actuator><motor name="forward" tendon="forward" ctrlrange="-1 1"/></actuator>
  <sensor>
    <jointactuatorfrc name="right" joint="right"/><jointactuatorfrc name="left" joint="left"/>
  </sensor>
</mujoco>
"""
CAR_FILE = """
[rename]
car = "chassis"
"left wheel" = "wheel_l"
"right wheel" = "wheel_r"
[rename.joint]
left = "wheel_l_joint"
right = "wheel_r_joint"
""" + DCMOTOR + """[encoder]
counts_per_motor_rev = 12
"""


@pytest.mark.parametrize("variant", ["plain", "inertial", "turned"])
def test_a_tendon_over_a_renamed_joint_follows_it_and_the_chassis_is_centred(tmp_path, capfd,
                                                                             variant):
    """A tendon's wraps name their joints: renamed, the tendon is made again over the new
    names (it compiled to "joint 'left' not found in tendon 0" before). A chassis whose
    origin is 7 cm ahead of its wheels has its frame moved to their middle (the package
    measures the robot at the chassis origin, point A), with everything on it moved back:
    the same bodies in the same places, the same mass and centre of mass, one line saying
    so; also for a chassis with an explicit inertial and one turned in the world
    (survivors N21 and N22 of the eighth set: the inertial left behind, the move taken in
    the world's frame)."""
    car = {"plain": CAR,
           "inertial": CAR.replace('<freejoint/>', '<freejoint/><inertial pos="-.02 0 .01" '
                                   'mass=".5" diaginertia="1e-4 1e-4 1e-4"/>'),
           "turned": CAR.replace('<body name="car" pos="0 0 .03">',
                                 '<body name="car" pos="0 0 .03" euler="0 0 90">')}[variant]
    turn = np.radians(90.0 if variant == "turned" else 0.0)
    path = tmp_path / "car.xml"
    path.write_text(car)
    (tmp_path / "car.robot.toml").write_text(CAR_FILE)
    model = load_model(path)
    t = model.tendon("forward")
    adr = int(model.tendon_adr[t.id])
    joints = {model.joint(int(model.wrap_objid[adr + i])).name for i in range(2)}
    assert joints == {"wheel_l_joint", "wheel_r_joint"}
    assert model.body("wheel_l").pos[0] == pytest.approx(0.0, abs=1e-12)
    assert model.body("chassis").pos[:2] == pytest.approx(
        [-0.07 * np.cos(turn), -0.07 * np.sin(turn)], abs=1e-12)
    assert "moved 7.0 cm, to the middle of its wheels" in capfd.readouterr().err
    load_model(path)  # a study loads its robot once per robot: the note is said once
    assert "moved 7.0 cm" not in capfd.readouterr().err
    raw = mujoco.MjModel.from_xml_string(car)
    d0, d1 = mujoco.MjData(raw), mujoco.MjData(model)
    mujoco.mj_forward(raw, d0)
    mujoco.mj_forward(model, d1)
    for name, new in (("car", "chassis"), ("left wheel", "wheel_l"), ("right wheel", "wheel_r")):
        assert d1.xipos[model.body(new).id] == pytest.approx(d0.xipos[raw.body(name).id],
                                                             abs=1e-12)
    assert d1.geom_xpos[model.geom("caster").id] == pytest.approx(
        d0.geom_xpos[raw.geom("caster").id], abs=1e-12)
    assert model.body_subtreemass[model.body("chassis").id] == pytest.approx(
        raw.body_subtreemass[raw.body("car").id], rel=1e-12)


def test_a_calibration_with_a_figure_that_is_not_a_number_is_refused(tmp_path):
    """A robot the manoeuvres could not drive gave NaN figures, and its runs diverged at
    their first step; the calibration is refused, naming the figure."""
    import json
    import shutil

    from ddmr_mj.model.robot import calibration_path

    src = calibration_path(BURGER)
    dst = tmp_path / src.name
    shutil.copy(BURGER, tmp_path / BURGER.name)
    shutil.copy(BURGER.with_name("turtlebot3_burger.robot.toml"), tmp_path)
    doc = json.loads(src.read_text())
    doc["identified"]["sideslip_coefficient_max_dev_s"] = float("nan")
    dst.write_text(json.dumps(doc))
    with pytest.raises(UsageError, match="sideslip_coefficient_max_dev_s is nan: the "
                                         "manoeuvres did not drive the robot"):
        Calibration.load(model=tmp_path / BURGER.name)


def test_a_robot_that_falls_over_in_a_manoeuvre_is_refused_by_calibrate(tmp_path):
    """A two-wheel robot with no caster tips onto its chassis: calibrate exits 2 naming the
    manoeuvre, the tilt and the likely cause, and writes no calibration."""
    text = CAR.replace('      <geom name="caster" pos=".08 0 -.015" type="sphere" size=".015"'
                       ' condim="1" priority="1"/>\n', '').replace(
        '<geom type="box" size=".06 .04 .01" pos="-.02 0 .01"/>',
        '<geom type="box" size=".02 .04 .08" pos=".07 0 .09"/>')
    path = tmp_path / "tips.xml"
    path.write_text(text)
    (tmp_path / "tips.robot.toml").write_text(CAR_FILE)
    p = subprocess.run([sys.executable, "-m", "ddmr_mj.study.calibrate", "--model", str(path)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    line = [ln for ln in p.stderr.splitlines() if ln.startswith("error: ")]
    assert len(line) == 1 and "the robot fell during the manoeuvre" in line[0]
    assert "no caster under a two-wheel robot" in line[0]
    assert not (tmp_path / "tips.calibration.json").exists()


def test_a_robot_in_a_scene_file_is_found_by_its_free_joint(tmp_path):
    """Collections keep the robot in its own file and the floor in a scene that includes
    it: ``--model scene.xml`` with a robot file beside it finds the robot's chassis as the
    one body with a free joint (no ``[rename]`` of it needed); a scene with two free bodies,
    or none, is one line naming them."""
    robot = CAR.replace('    <geom type="plane" size="3 3 .01"/>\n', "")
    (tmp_path / "car.xml").write_text(robot)
    scene = tmp_path / "scene.xml"
    scene.write_text('<mujoco><include file="car.xml"/><worldbody>'
                     '<geom type="plane" size="5 5 .1"/></worldbody></mujoco>')
    (tmp_path / "scene.robot.toml").write_text(CAR_FILE.replace('car = "chassis"\n', ""))
    model = load_model(scene)
    assert model.body(int(model.joint("root").bodyid[0])).name == "chassis"
    assert RobotIndex.from_model(model).wheels == ("l", "r")
    scene.write_text('<mujoco><include file="car.xml"/><worldbody>'
                     '<geom type="plane" size="5 5 .1"/><body name="crate" pos="1 0 .1">'
                     '<freejoint/><geom type="box" size=".1 .1 .1"/></body></worldbody>'
                     '</mujoco>')
    with pytest.raises(UsageError, match=r"no body 'chassis' and 2 free bodies \('car', "
                                         r"'crate'\); name the robot's in \[rename\]"):
        load_model(scene)
    (tmp_path / "car.xml").write_text(robot.replace("<freejoint/>", ""))  # bolted down
    scene.write_text('<mujoco><include file="car.xml"/><worldbody>'
                     '<geom type="plane" size="5 5 .1"/></worldbody></mujoco>')
    with pytest.raises(UsageError, match=r"no body 'chassis' and 0 free bodies \(none\); "
                                         r"name the robot's in \[rename\]"):
        load_model(scene)


def test_the_calibrations_key_covers_the_explicit_tyres_source(monkeypatch):
    """An edit to tyre.c changes the physics of every model on the explicit tyre, so it
    makes their calibrations stale; a model on MuJoCo's contact is not keyed by it. The
    robot-file form of the tyre (``[tyre] explicit``) is keyed by it too."""
    from ddmr_mj.model import tyre_plugin

    before = {m: model_sha256(m) for m in ("hbe_robocar", "hbe_robocar_contact", BURGER)}
    real = tyre_plugin.source()
    monkeypatch.setattr(tyre_plugin, "source", lambda: real + b"\n// an edit\n")
    after = {m: model_sha256(m) for m in before}
    assert after["hbe_robocar"] != before["hbe_robocar"]
    assert after[BURGER] != before[BURGER]
    assert after["hbe_robocar_contact"] == before["hbe_robocar_contact"]


def _two_wheels(tyre: str, asset: str = "", caster: bool = True) -> str:
    """A two-wheel robot on the convention whose tyres are geoms of attributes ``tyre``
    (with ``asset`` for a mesh), and a caster ball unless ``caster`` is False."""
    wheel = ('<body name="wheel_{w}" pos="0 {y} .033"><joint name="wheel_{w}_joint" '
             'axis="0 1 0"/><geom name="wheel_{w}_tyre" ' + tyre + '/></body>')
    return ('<mujoco>' + asset + '<worldbody>'
            '<body name="chassis"><freejoint name="root"/><geom type="box" '
            'size=".05 .05 .02" pos="0 0 .05"/>'
            + ('<geom type="sphere" size=".01" pos=".06 0 .01" condim="1" priority="1"/>'
               if caster else "")
            + "".join(wheel.format(w=w, y=y) for w, y in (("l", .08), ("r", -.08)))
            + '</body></worldbody><actuator>'
            + "".join(f'<dcmotor name="motor_{w}" joint="wheel_{w}_joint" gear="30" '
                      'motorconst="0.0116" resistance="7.5" ctrlrange="-12 12"/>'
                      for w in "lr")
            + '</actuator><custom><numeric name="encoder_counts_per_motor_rev" data="650"/>'
              '</custom></mujoco>')


def _mesh_wheels(verts: str) -> str:
    """A two-wheel robot whose tyres are the mesh of ``verts`` (x y z ...), a caster ball."""
    return _two_wheels('type="mesh" mesh="rim"',
                       asset='<asset><mesh name="rim" vertex="' + verts + '"/></asset>')


@pytest.mark.parametrize("half_width", [0.009, 0.04])
def test_a_mesh_tyre_becomes_the_cylinder_that_bounds_it(tmp_path, capfd, half_width):
    """Item 6: a wheel whose tyre is a mesh (here an octagonal prism, 3.3 cm across the
    flats' corners, 1.8 cm wide, or 8 cm: wider than it is tall, survivor N16 of the
    eighth set) goes on the explicit tyre as the cylinder about its hinge that bounds the
    mesh, said so: its radius the mesh's extent across the axle, never along it."""
    ring = [(0.033 * math.cos(k * math.pi / 4), 0.033 * math.sin(k * math.pi / 4))
            for k in range(8)]
    verts = " ".join(f"{x:.6f} {side:.3f} {z:.6f}" for x, z in ring
                     for side in (-half_width, half_width))
    text = _mesh_wheels(verts)
    path = tmp_path / "meshwheel.xml"
    path.write_text(text)
    (tmp_path / "meshwheel.robot.toml").write_text("[tyre]\nexplicit = true\n")
    model = load_model(path)
    tyre = model.geom("wheel_l_tyre")
    assert tyre.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER and model.nplugin == 1
    assert tyre.size[0] == pytest.approx(0.033, rel=1e-6)
    assert tyre.size[1] == pytest.approx(half_width, rel=1e-6)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    axis = data.geom_xmat[tyre.id].reshape(3, 3)[:, 2]
    assert abs(abs(axis @ data.xaxis[model.joint("wheel_l_joint").id]) - 1) < 1e-9
    assert data.geom_xpos[tyre.id] == pytest.approx(data.xpos[model.body("wheel_l").id],
                                                    abs=1e-9)
    assert "wheel_l_tyre (radius 0.033 m)" in capfd.readouterr().err


def test_the_no_load_wheel_speed_counts_the_wheel_joints_damping():
    """MuJoCo's car has a wheel-joint damping (0.03 N m s/rad) comparable to its motor's
    back-EMF damping: its wheels, spun in the air at full voltage, settle at the no-load
    speed the manoeuvres and the reference check use (0.25 m/s, not the motor's 0.5 m/s
    alone: the calibration's top arc saturated both wheels at 0.25 and gave NaN)."""
    path = EXAMPLES["car"]
    model = load_model(path)
    params = NominalParameters.from_model(model)
    assert params.wheel_damping == pytest.approx(0.03)
    bare = params.voltage_limit / (params.emf_constant * params.gear)
    assert params.no_load_wheel_speed < 0.6 * bare
    model.opt.gravity[:] = 0.0
    data = mujoco.MjData(model)
    idx = RobotIndex.from_model(model)
    data.qpos[idx.root_qposadr + 2] = 1.0  # in the air
    data.ctrl[idx.actuator] = params.voltage_limit
    mujoco.mj_step(model, data, 5000)
    speeds = data.qvel[idx.wheel_dofadr]
    np.testing.assert_allclose(speeds, params.no_load_wheel_speed, rtol=2e-3)


def test_a_missing_mesh_keeps_its_stated_mass_and_the_tyre_runs_at_1_ms(tmp_path, capfd):
    """A collection's binary meshes that are not here: a geom of one with a stated mass
    becomes a point of that mass where the geom was, one whose mass came from the mesh's
    volume is dropped, one line says so; and a robot file's explicit tyre runs at 1 ms at
    most (the model's own 5 ms step would not resolve it), said so."""
    text = CAR.replace("<worldbody>", '<option timestep="0.005"/><asset><mesh name="lidar" '
                       'file="assets/lidar.stl"/><mesh name="fender" file="assets/f.stl"/>'
                       '</asset><worldbody>').replace(
        '<geom type="box" size=".06 .04 .01" pos="-.02 0 .01"/>',
        '<geom type="box" size=".06 .04 .01" pos="-.02 0 .01"/><geom type="mesh" mesh="lidar" '
        'mass="0.25" pos="-.07 0 .05"/><geom type="mesh" mesh="fender"/>')
    path = tmp_path / "car.xml"
    path.write_text(text)
    (tmp_path / "car.robot.toml").write_text(CAR_FILE + "[tyre]\nexplicit = true\n")
    model = load_model(path)
    raw = mujoco.MjModel.from_xml_string(CAR)
    assert model.body_subtreemass[model.body("chassis").id] == pytest.approx(
        raw.body_subtreemass[raw.body("car").id] + 0.25, rel=1e-12)
    assert mujoco.mjtGeom.mjGEOM_MESH not in model.geom_type
    # The kept mass is a point where the geom was, and collides with nothing (survivor N23
    # of the eighth set: a 1 mm sphere left colliding).
    points = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
              and model.geom_size[g][0] == pytest.approx(1e-3)]
    assert len(points) == 1 and model.geom_bodyid[points[0]] == model.body("chassis").id
    assert model.geom_contype[points[0]] == 0 and model.geom_conaffinity[points[0]] == 0
    assert model.opt.timestep == 1e-3
    err = capfd.readouterr().err
    assert "2 mesh file(s) not found; 1 geom(s) of them dropped with their mass, 0.25 kg" in err
    assert "the physics step is 1 ms, not the model's 5 ms" in err



def test_a_robots_posture_says_whether_it_fell_or_left_the_floor():
    """Item 5's rule, on its numbers: over 30 degrees of tilt or more than a wheel radius
    down is a fall, more than a wheel radius up (and upright) is leaving the floor."""
    from ddmr_mj.study.calibrate import posture_fault

    assert posture_fault(2.0, 0.001, 0.03) is None
    assert posture_fault(31.0, 0.0, 0.03) == "fell"
    assert posture_fault(90.0, 0.13, 0.03) == "fell"  # tipped onto a tall chassis
    assert posture_fault(5.0, -0.04, 0.03) == "fell"
    assert posture_fault(5.0, 0.04, 0.03) == "left the floor"
    assert posture_fault(29.9, 0.029, 0.03) is None


OBJ = "v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nv 0 0 0.01\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


@pytest.mark.parametrize("form", ["relative", "file", "package", "upper-case suffix"])
def test_every_mesh_reference_form_is_found_from_any_working_directory(tmp_path, monkeypatch,
                                                                        form):
    """A collision mesh named relative to the URDF, by ``file://``, or by ``package://``
    (ROS_PACKAGE_PATH searched before the file's own ancestors), with a suffix in any case,
    is the file it names, wherever the command is run from; and the URDF robot runs at the
    package's physics step (a URDF has none)."""
    pkg = tmp_path / "ws" / "standin_description"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "urdf").mkdir()
    suffix = ".OBJ" if form == "upper-case suffix" else ".obj"
    mesh = pkg / "meshes" / f"bump{suffix}"
    mesh.write_text(OBJ)
    name = {"relative": f"../meshes/bump{suffix}", "file": f"file://{mesh}"}.get(
        form, f"package://standin_description/meshes/bump{suffix}")
    path = standin(pkg / "urdf", text=URDF.replace(
        "package://standin_description/meshes/bump.stl", name))
    elsewhere = tmp_path / "cwd"
    (elsewhere / "meshes").mkdir(parents=True)  # a same-named file here must not be taken
    (elsewhere / "meshes" / f"bump{suffix}").write_text(OBJ)
    monkeypatch.chdir(elsewhere)
    assert [f.resolve() for f in urdf.files_read(path)] == [mesh]
    model = load_model(path)
    assert mujoco.mjtGeom.mjGEOM_MESH in model.geom_type
    assert model.opt.timestep == urdf.URDF_TIMESTEP == 1e-3
    if form == "package":  # a package of that name on ROS_PACKAGE_PATH comes first
        other = tmp_path / "overlay" / "standin_description" / "meshes"
        other.mkdir(parents=True)
        (other / f"bump{suffix}").write_text(OBJ)
        monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "overlay"))
        assert [f.resolve() for f in urdf.files_read(path)] == [other / f"bump{suffix}"]


def _brute_lowest(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """The lowest world z of geom ``g``, from points of its surface (not its formula)."""
    t, size = model.geom_type[g], model.geom_size[g]
    pos, rot = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
    a = np.linspace(0.0, 2.0 * np.pi, 7201)
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = (local * size) @ rot.T + pos
        return float(pts[:, 2].min())
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        rim = np.column_stack([size[0] * np.cos(a), size[0] * np.sin(a), np.zeros_like(a)])
        pts = np.concatenate([rim + [0, 0, h] for h in (-size[1], size[1])]) @ rot.T + pos
        return float(pts[:, 2].min())
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        ends = np.array([[0, 0, -size[1]], [0, 0, size[1]]]) @ rot.T + pos
        return float(ends[:, 2].min() - size[0])
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(pos[2] - size[0])
    u, v = np.meshgrid(np.linspace(0, np.pi, 1801), np.linspace(0, 2 * np.pi, 3601))
    local = np.stack([np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u)], -1) * size
    return float((local.reshape(-1, 3) @ rot.T + pos)[:, 2].min())


def test_the_lowest_point_of_every_shape_in_any_orientation_is_that_of_its_surface():
    """Each primitive's lowest point, the one the URDF robot is lowered by, at 12
    orientations drawn from a seeded generator (upside-down ones among them), against
    points of its surface."""
    rng = np.random.default_rng(20261223)
    shapes = {"sphere": "0.03", "capsule": "0.02 0.05", "cylinder": "0.03 0.01",
              "ellipsoid": "0.03 0.02 0.05", "box": "0.03 0.02 0.05"}
    quats = rng.normal(size=(12, 4))
    quats[0] = [0.0, 1.0, 0.0, 0.0]  # upside down
    geoms = "".join(
        f'<geom type="{s}" size="{size}" pos="0 0 1" quat="{" ".join(map(str, q))}"/>'
        for s, size in shapes.items() for q in quats)
    model = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{geoms}</worldbody></mujoco>")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for g in range(model.ngeom):
        got, want = urdf.lowest_point(model, data, g), _brute_lowest(model, data, g)
        assert got == pytest.approx(want, abs=2e-6), (model.geom_type[g], g)


def test_a_lopsided_mesh_tyres_cylinder_is_centred_on_its_box_not_its_centroid(tmp_path):
    """Survivor N17 (eighth set): a mesh tyre with a hub on one side (an octagonal tread
    1.8 cm wide and a 1 cm hub 2 cm beyond it) is bounded by the cylinder centred on the
    mesh's box along the axle, 1 cm off the wheel's origin: MuJoCo puts the geom at the
    mesh's centroid, which is elsewhere."""
    tread = [(0.033 * math.cos(k * math.pi / 4), 0.033 * math.sin(k * math.pi / 4))
             for k in range(8)]
    hub = [(0.01 * math.cos(k * math.pi / 4), 0.01 * math.sin(k * math.pi / 4))
           for k in range(8)]
    verts = " ".join([f"{x:.6f} {s:.3f} {z:.6f}" for x, z in tread for s in (-.009, .009)]
                     + [f"{x:.6f} {s:.3f} {z:.6f}" for x, z in hub for s in (.009, .029)])
    text = _mesh_wheels(verts)
    path = tmp_path / "hubwheel.xml"
    path.write_text(text)
    (tmp_path / "hubwheel.robot.toml").write_text("[tyre]\nexplicit = true\n")
    raw = mujoco.MjModel.from_xml_string(text)
    assert abs(raw.geom("wheel_l_tyre").pos[1] - 0.01) > 1e-3  # the centroid is elsewhere
    model = load_model(path)
    tyre = model.geom("wheel_l_tyre")
    assert tyre.size[0] == pytest.approx(0.033, rel=1e-6)
    assert tyre.size[1] == pytest.approx(0.019, rel=1e-6)
    assert tyre.pos == pytest.approx([0.0, 0.01, 0.0], abs=1e-9)  # in the wheel's frame


def test_a_robots_largest_tilt_is_its_largest_not_its_last():
    """Survivor N31 (eighth set): the posture check's tilt is the largest over the
    measuring time (a robot that rolls 40 degrees and lands back on its wheels tipped),
    not the tilt at its end; the yaw is no tilt."""
    from ddmr_mj.model.manoeuvres import largest_tilt_deg

    def roll(deg, yaw=0.0):
        a, b = math.radians(deg) / 2, math.radians(yaw) / 2
        return [math.cos(a) * math.cos(b), math.sin(a) * math.cos(b),
                -math.sin(a) * math.sin(b), math.cos(a) * math.sin(b)]

    quat = np.array([roll(0), roll(40, 30), roll(10, 170), roll(0, 90)])
    assert largest_tilt_deg(quat) == pytest.approx(40.0, abs=1e-9)
    assert largest_tilt_deg(np.array([roll(0, y) for y in (0, 90, 180, 270)])) == \
        pytest.approx(0.0, abs=1e-6)
