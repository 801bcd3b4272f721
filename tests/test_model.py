"""The MJCF ground truth: names, parameters, perturbation, ground contact."""

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from ddmr_mj.model import robot
from ddmr_mj.model.disturbance import DisturbanceConfig
from ddmr_mj.model.perturbation import (
    PerturbationFactors,
    PerturbationRanges,
    SeedStreams,
    perturb,
    perturb_many,
)
from ddmr_mj.model.robot import model_path
from ddmr_mj.sim.config import RunConfig

#: The HBE-RoboCar's wheels and bodies, as the MJCF names them (written out here, not read
#: from the code under test).
HBE_WHEELS = ("fl", "fr", "rl", "rr")
HBE_BODIES = ("chassis", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")


def test_model_compiles_and_every_element_is_named(model):
    kinds = {
        "body": (model.nbody, mujoco.mjtObj.mjOBJ_BODY),
        "joint": (model.njnt, mujoco.mjtObj.mjOBJ_JOINT),
        "geom": (model.ngeom, mujoco.mjtObj.mjOBJ_GEOM),
        "actuator": (model.nu, mujoco.mjtObj.mjOBJ_ACTUATOR),
        "site": (model.nsite, mujoco.mjtObj.mjOBJ_SITE),
        "sensor": (model.nsensor, mujoco.mjtObj.mjOBJ_SENSOR),
    }
    for kind, (count, obj) in kinds.items():
        start = 1 if kind == "body" else 0  # body 0 is MuJoCo's implicit world
        for i in range(start, count):
            assert mujoco.mj_id2name(model, obj, i), f"unnamed {kind} {i}"
    assert model.nu == 4 and model.nsensor == 6
    assert all(model.actuator_dyntype == mujoco.mjtDyn.mjDYN_DCMOTOR)
    assert np.all(model.actuator_ctrlrange == [-12.0, 12.0])


def _xml():
    return ET.parse(model_path("hbe_robocar_contact")).getroot()  # the hand-written source


def test_parameters_equal_the_mjcf_text(params):
    """The dataclass, read from the compiled model, equals numbers parsed from the XML."""
    root = _xml()
    drive = root.find("./default/default[@class='drive']/dcmotor")
    assert params.gear == float(drive.get("gear"))
    assert params.resistance == float(drive.get("resistance"))
    assert params.torque_constant == float(drive.get("motorconst").split()[0])
    assert params.emf_constant == float(drive.get("motorconst").split()[1])
    assert params.rotor_inertia == float(drive.get("armature"))
    chassis = root.find(".//body[@name='chassis']")
    wheels = [root.find(f".//body[@name='wheel_{w}']") for w in HBE_WHEELS]
    masses = [float(chassis.find("inertial").get("mass"))]
    masses += [float(w.find("inertial").get("mass")) for w in wheels]
    assert params.mass == pytest.approx(sum(masses), rel=1e-12)
    tyre = root.find(".//geom[@name='wheel_fl_tyre']")
    assert params.wheel_radius == float(tyre.get("size"))
    pos = [[float(v) for v in w.get("pos").split()] for w in wheels]
    assert params.half_track == pytest.approx(abs(pos[0][1]), rel=1e-12)
    assert params.half_wheelbase == pytest.approx(abs(pos[0][0]), rel=1e-12)
    # Yaw inertia: chassis Izz + wheels (Izz + m * (x^2 + y^2)), all from the text.
    izz = float(chassis.find("inertial").get("diaginertia").split()[2])
    for w, p in zip(wheels, pos, strict=True):
        inert = w.find("inertial")
        izz += float(inert.get("diaginertia").split()[2])
        izz += float(inert.get("mass")) * (p[0] ** 2 + p[1] ** 2)
    assert params.yaw_inertia == pytest.approx(izz, rel=1e-12)
    assert params.d == pytest.approx(0.0, abs=1e-12)
    assert params.timestep == float(root.find("option").get("timestep"))
    assert params.encoder_counts_per_wheel_rev == 650 * 30
    # The no-load rim speed at 12 V: the motor's 12 / (K N) = 1.1207 m/s, less what the
    # wheel bearing's damping b = 1e-4 N m s/rad takes, V N K / R / (N^2 K^2 / R + b).
    n, k, r = params.gear, params.torque_constant, params.resistance
    assert params.wheel_damping == 1e-4
    assert params.no_load_wheel_speed * params.wheel_radius == pytest.approx(
        12 * n * k / r / (n * n * k * k / r + 1e-4) * params.wheel_radius, rel=1e-12)
    assert params.no_load_wheel_speed * params.wheel_radius == pytest.approx(1.1138, abs=1e-4)


def _fields(m):
    out = {}
    for name in dir(m):
        if name.startswith("_"):
            continue
        try:
            value = getattr(m, name)
        except Exception:
            continue
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
    return out


# Fields a perturbation may change: the primary ones, and those MuJoCo's compiler derives
# from them (subtree masses, bounding volumes, inverse weights, reference positions).
PRIMARY = {"body_mass", "body_inertia", "geom_size", "body_pos", "qpos0", "qpos_spring"}
DERIVED = {"body_subtreemass", "geom_rbound", "geom_aabb", "body_invweight0",
           "dof_invweight0", "actuator_acc0", "body_bvhadr", "bvh_aabb", "body_margin",
           "tendon_invweight0", "cam_pos0", "cam_poscom0", "light_pos0", "light_poscom0",
           "actuator_length0", "stat", "dof_M0", "body_gravcomp", "dof_length"}


def test_perturbation_changes_exactly_the_intended_fields(model):
    f = PerturbationFactors(mass_scale=1.17, inertia_scale=0.86, wheel_radius_scale=1.04)
    pert = perturb(f).model
    a, b = _fields(model), _fields(pert)
    changed = {k for k in a if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k])}
    assert changed - PRIMARY - DERIVED == set(), changed - PRIMARY - DERIVED
    bodies = [model.body(n).id for n in HBE_BODIES]
    np.testing.assert_array_equal(pert.body_mass[bodies], model.body_mass[bodies] * 1.17)
    np.testing.assert_array_equal(pert.body_inertia[bodies], model.body_inertia[bodies] * 0.86)
    others = [i for i in range(model.nbody) if i not in bodies]
    np.testing.assert_array_equal(pert.body_mass[others], model.body_mass[others])
    wheel_geoms = [model.geom(f"wheel_{w}_{s}").id for w in HBE_WHEELS
                   for s in ("tyre", "visual")]
    np.testing.assert_array_equal(pert.geom_size[wheel_geoms, 0],
                                  model.geom_size[wheel_geoms, 0] * 1.04)
    np.testing.assert_array_equal(pert.geom_size[wheel_geoms, 1:],
                                  model.geom_size[wheel_geoms, 1:])
    rest = [i for i in range(model.ngeom) if i not in wheel_geoms]
    np.testing.assert_array_equal(pert.geom_size[rest], model.geom_size[rest])
    r0 = model.geom("wheel_fl_tyre").size[0]
    ch = model.body("chassis").id
    assert pert.body_pos[ch, 2] == pytest.approx(r0 * 1.04, rel=1e-12)
    np.testing.assert_array_equal(pert.body_pos[ch, :2], model.body_pos[ch, :2])
    # The nominal parameters read from the perturbed model follow the factors.
    pp = robot.NominalParameters.from_model(pert)
    pn = robot.NominalParameters.from_model(model)
    assert pp.mass == pytest.approx(pn.mass * 1.17, rel=1e-12)
    assert pp.wheel_radius == pytest.approx(pn.wheel_radius * 1.04, rel=1e-12)


@pytest.mark.parametrize("scale", [0.95, 1.0, 1.05])
def test_wheels_touch_the_ground_after_a_radius_change(scale):
    """On MuJoCo's contact (the explicit tyre's: tests/test_tyre.py)."""
    m = perturb(PerturbationFactors(wheel_radius_scale=scale), "hbe_robocar_contact").model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    z0 = d.qpos[2]
    mujoco.mj_step(m, d, nstep=500)
    floor = m.geom("floor").id
    tyres = {m.geom(f"wheel_{w}_tyre").id for w in HBE_WHEELS}
    touching = {c.geom1 if c.geom2 == floor else c.geom2 for c in d.contact[: d.ncon]
                if floor in (c.geom1, c.geom2)}
    assert touching == tyres
    # Resting height within 1 mm of the start: neither dropped from the air nor buried.
    assert abs(d.qpos[2] - z0) < 1e-3
    assert max(-c.dist for c in d.contact[: d.ncon]) < 1e-3


def test_seeded_draw_uses_documented_ranges_and_is_reproducible():
    ranges = PerturbationRanges()
    draws = [ranges.draw(SeedStreams.from_seed(s).perturbation) for s in range(200)]
    ms = np.array([d.mass_scale for d in draws])
    rs = np.array([d.wheel_radius_scale for d in draws])
    assert ms.min() >= 0.8 and ms.max() <= 1.2 and ms.max() - ms.min() > 0.3
    assert rs.min() >= 0.95 and rs.max() <= 1.05 and rs.max() - rs.min() > 0.07
    again = ranges.draw(SeedStreams.from_seed(7).perturbation)
    assert again == draws[7]
    assert draws[7] != draws[8]
    a = perturb(draws[7]).model
    b = perturb(again).model
    for name in ("body_mass", "body_inertia", "geom_size", "body_pos"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize("kwargs, words", [
    ({"mass_scale": 0.0}, "positive"),
    ({"mass_scale": -1.0}, "positive"),
    ({"inertia_scale": math.nan}, "finite"),
    ({"wheel_radius_scale": math.inf}, "finite"),
    ({"wheel_radius_scale": 3.0}, "outside the sane range"),
    ({"mass_scale": 0.2}, "outside the sane range"),
    ({"mass_scale": "1.1"}, "must be a number"),
])
def test_bad_factors_raise_a_clear_error(kwargs, words):
    with pytest.raises(ValueError, match=words) as info:
        PerturbationFactors(**kwargs)
    assert next(iter(kwargs)) in str(info.value)


def test_disturbance_is_seeded_band_limited_and_at_the_configured_level():
    cfg = DisturbanceConfig(std_nm=0.01, cutoff_hz=1.0)
    a = cfg.sample(SeedStreams.from_seed(3).disturbance, 200_000, 0.01)
    b = cfg.sample(SeedStreams.from_seed(3).disturbance, 200_000, 0.01)
    np.testing.assert_array_equal(a, b)
    # Stationary std within sampling error: the AR(1) with pole 0.939 has an effective
    # sample count of n (1 - a) / (1 + a); 4 sigma of the std estimate is about 1.5%.
    assert np.std(a, axis=0) == pytest.approx(np.full(4, 0.01), rel=0.05)
    # Band limit: lag-1 autocorrelation is exp(-2 pi fc dt).
    lag1 = np.mean(a[1:] * a[:-1]) / np.var(a)
    assert lag1 == pytest.approx(math.exp(-2 * math.pi * 0.01), abs=0.01)


def test_a_zero_disturbance_level_is_a_valid_setting_that_applies_no_torque(tmp_path):
    """Survivor X24 (fifteenth set): ``std_nm = 0`` refused (``> 0`` for ``>= 0``). A
    level of zero is how a config file keeps the disturbance's draws and turns its torque
    off: it is accepted, from a file too, and every torque it draws is zero; a negative
    level is refused."""
    from ddmr_mj.sim.config import from_toml

    zero = DisturbanceConfig(std_nm=0.0)
    torques = zero.sample(SeedStreams.from_seed(5).disturbance, 500, 0.002)
    assert torques.shape == (500, 4) and not np.any(torques)
    path = tmp_path / "run.toml"
    path.write_text("[disturbance_config]\nstd_nm = 0.0\n", encoding="utf-8")
    assert from_toml(path).disturbance_config.std_nm == 0.0
    with pytest.raises(ValueError, match="std_nm"):
        DisturbanceConfig(std_nm=-1e-3)


def test_a_wheels_axle_inertia_is_its_tensor_about_the_hinge_whatever_its_principal_axes():
    """Survivor N25 (eighth set): the inertia about a hinge from a body's principal
    inertia and its orientation (``body_iquat``), the rotation taken the right way round:
    a full tensor, off-diagonal terms and all, read about the y axis is its yy entry."""
    import mujoco

    from ddmr_mj.model.robot import axle_inertia

    full = (3e-5, 2e-5, 4e-5, 4e-6, -3e-6, 5e-6)  # xx yy zz xy xz yz
    text = (f'<mujoco><worldbody><body><joint name="h" type="hinge" axis="0 1 0"/>'
            f'<inertial pos="0 0 0" mass="0.1" fullinertia="{" ".join(map(str, full))}"/>'
            f'<geom size=".01" contype="0" conaffinity="0"/></body></worldbody></mujoco>')
    model = mujoco.MjModel.from_xml_string(text)
    assert axle_inertia(model, 1, 0) == pytest.approx(full[1], rel=1e-9)
    assert not np.allclose(model.body_iquat[1], [1, 0, 0, 0])  # principal axes turned


def test_the_nominal_parameters_are_about_the_robots_own_centre_of_mass():
    """Survivor W05 (fourteenth set): the robot's centre of mass taken from its bodies'
    frame origins, not their centres of mass (the same on a robot whose bodies are centred
    on their frames, as the shipped ones are). With the chassis's centre of mass moved
    forward and sideways, ``d`` is the distance from MuJoCo's own centre of mass of the
    robot (the chassis subtree's) to point A, and the yaw inertia is about the vertical
    through that centre: each body's own plus its mass times its centre's distance."""
    import mujoco

    from ddmr_mj.model.perturbation import PerturbationFactors, perturb
    from ddmr_mj.model.robot import CHASSIS, POINT_A, NominalParameters, robot_bodies

    model = perturb(PerturbationFactors(com_offset=(0.3, -0.2, 0.0))).model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    com = data.subtree_com[model.body(CHASSIS).id]
    a = data.site_xpos[model.site(POINT_A).id]
    params = NominalParameters.from_model(model)
    assert params.d == pytest.approx(float(np.hypot(*(com[:2] - a[:2]))), rel=1e-9)
    assert params.d > 0.005  # the offset moved it off point A
    jz = 0.0
    for name in robot_bodies(model):
        b = model.body(name).id
        rot = data.ximat[b].reshape(3, 3)
        jz += (rot @ np.diag(model.body_inertia[b]) @ rot.T)[2, 2] + model.body_mass[b] * (
            float(np.sum((data.xipos[b][:2] - com[:2]) ** 2)))
    assert params.yaw_inertia == pytest.approx(jz, rel=1e-9)


def test_perturb_many_gives_perturbs_models_array_for_array():
    # A batch's robots are made by perturb_many (the nominal robot compiled once): each
    # MjModel equals perturb's, every array field, the tyre plugin's included (MjSpec.copy,
    # a faster start, drops the engine plugin: robots on it would not drive).
    factors = [RunConfig(perturb=True, seed=s).robot_factors() for s in (0, 1)]
    factors.append(PerturbationFactors())
    for one, many in zip([perturb(f, None, 0.0005).model for f in factors],
                         [r.model for r in perturb_many(factors, None, 0.0005)], strict=True):
        fields = [k for k in dir(one) if not k.startswith("_")
                  and isinstance(getattr(one, k), np.ndarray)]
        assert len(fields) > 100 and one.nplugin == many.nplugin == 1
        for k in fields:
            assert np.array_equal(getattr(one, k), getattr(many, k), equal_nan=True), k
        assert one.opt.timestep == many.opt.timestep == 0.0005
