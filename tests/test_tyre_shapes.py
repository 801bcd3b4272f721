"""The explicit tyre on cylinder and capsule tyres, and its anisotropic friction (issue 32,
items 1 and 2): the plugin's forces against a hand computation of its force law on one
wheel, held still in a pose and a velocity (no step is taken)."""

import math

import mujoco
import numpy as np
import pytest

from ddmr_mj.model.tyre_plugin import ensure_loaded

K, C, EPS, MU = 4000.0, 30.0, 0.02, 0.8
R, H = 0.05, 0.02  # the tyre's radius and half-length


def _plugin(extra: str = "") -> str:
    """The tyre plugin's instance on the geom named "tyre", with K, C and EPS and the
    ``extra`` config lines."""
    return f"""  <extension><plugin plugin="ddmr_mj.tyre">
    <instance name="tyres">
      <config key="tyres" value="tyre"/>
      <config key="stiffness" value="{K!r}"/>
      <config key="damping" value="{C!r}"/>
      <config key="slip_eps" value="{EPS!r}"/>{extra}
    </instance></plugin></extension>"""


def _wheel(shape: str, extra: str = "", hinge: bool = True) -> mujoco.MjModel:
    """One wheel, a hinge about y on a free chassis with no mass of its own to speak of:
    the tyre is a sphere, or a cylinder or capsule whose axis is the hinge's."""
    ensure_loaded()
    size = f"{R}" if shape == "sphere" else f"{R} {H}"
    axis = "" if shape == "sphere" else 'zaxis="0 1 0"'
    xml = f"""
<mujoco>
{_plugin(extra)}
  <worldbody>
    <body name="chassis">
      <freejoint/>
      <geom type="box" size="0.01 0.01 0.01" mass="1" contype="0" conaffinity="0"/>
      <body name="wheel">
        {'<joint name="spin" type="hinge" axis="0 1 0"/>' if hinge else ''}
        <geom name="tyre" type="{shape}" size="{size}" {axis} friction="{MU} 0.005 0.0001"
              mass="0.1" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _forces(model, height, roll=0.0, lin=(0, 0, 0), ang=(0, 0, 0), spin=0.0):
    """qfrc_passive of the free joint (world force, then the torque about the chassis's
    origin in its frame, here the world's when roll = 0) and of the hinge."""
    data = mujoco.MjData(model)
    data.qpos[:3] = (0, 0, height)
    data.qpos[3:7] = (math.cos(roll / 2), math.sin(roll / 2), 0, 0)
    data.qvel[:3], data.qvel[3:6], data.qvel[6] = lin, ang, spin
    mujoco.mj_forward(model, data)
    return data.qfrc_passive.copy()


def _coulomb(normal, v):
    v = np.asarray(v, float)
    return -MU * normal * v / math.sqrt(v @ v + EPS ** 2)


def _wrench(points, forces):
    """The total force and the torque about the origin of forces at points."""
    f = sum(np.asarray(x, float) for x in forces)
    t = sum(np.cross(p, x) for p, x in zip(points, forces, strict=True))
    return f, t


@pytest.mark.parametrize("shape", ["cylinder", "capsule"])
def test_a_level_cylinder_or_capsule_carries_the_spheres_load_on_its_two_rims(shape):
    """Level, sunk by 1 mm and sliding at (0.3, -0.1) m/s while sinking at 1 cm/s: two
    contact points at y = +-H, each with half of k d - c dz/dt and its own Coulomb force;
    by hand, the free joint's force and torque and the hinge's torque (measured: equal to
    1e-15 relative; bound 1e-12)."""
    depth, vel = 1e-3, (0.3, -0.1, -0.01)
    got = _forces(_wheel(shape), R - depth, lin=vel)
    half = 0.5 * (K * depth - C * vel[2])
    points, forces = [], []
    for side in (-1, 1):
        p = np.array([0.0, side * H, 0.0])  # (x, y, 0) below the contact point
        points.append(p)
        forces.append(np.append(_coulomb(half, vel[:2]), half))
    f, t = _wrench([p - [0, 0, R - depth] for p in points], forces)  # about the chassis
    np.testing.assert_allclose(got[:3], f, rtol=1e-12)
    np.testing.assert_allclose(got[3:6], t, rtol=1e-12, atol=1e-12)
    assert got[2] == pytest.approx(K * depth - C * vel[2], rel=1e-12)  # the sphere's load
    # The hinge (about y through the wheel centre, height R - depth) feels the friction's
    # moment: (p - centre) x F about y = -(R - depth) F_x for both points.
    assert got[6] == pytest.approx(-(R - depth) * f[0], rel=1e-12)


def test_a_rolled_cylinder_loads_its_lower_rim_more_as_a_hand_computation_says():
    """Rolled by 0.02 rad about x: the rims' lowest points are at z = c_z - R cos(phi)
    -+ H sin(phi), so the lower rim (y < 0) sinks further; the normal forces and the
    righting moment about x are the hand computation's (measured: equal to 1e-15; bound
    1e-12), and the moment rights the wheel (it is negative for a positive roll)."""
    phi, cz = 0.02, R - 1e-3
    got = _forces(_wheel("cylinder"), cz, roll=phi)
    a = np.array([0.0, math.cos(phi), math.sin(phi)])
    u = np.array([0.0, math.sin(phi), -math.cos(phi)])
    normals, points = [], []
    for side in (-1, 1):
        p = np.array([0.0, 0.0, cz]) + R * u + side * H * a
        normals.append(0.5 * K * -p[2])
        points.append(np.array([p[0], p[1], 0.0]))
    assert normals[0] > normals[1] > 0  # the lower rim, y < 0, carries more
    forces = [np.array([0.0, 0.0, n]) for n in normals]
    f, t = _wrench([p - [0, 0, cz] for p in points], forces)
    # the free joint's rotational force is in the chassis frame, rolled by phi
    rot = np.array([[1, 0, 0], [0, math.cos(phi), math.sin(phi)],
                    [0, -math.sin(phi), math.cos(phi)]])
    np.testing.assert_allclose(got[:3], f, rtol=1e-12)
    np.testing.assert_allclose(got[3:6], rot @ t, rtol=1e-12, atol=1e-12)
    assert got[3] < 0


def test_the_anisotropic_friction_is_the_hand_computation_in_the_wheels_frame():
    """With lateral_friction 0.5 and cornering_slip 0.1 rad, a sphere wheel sunk by 1 mm
    that moves forward at 0.4 m/s while its contact slides by (0.01, 0.03) m/s: the lateral
    regularisation is 0.1 x 0.4 = 0.04 m/s, and the forces along and across the heading
    follow the law in tyre.c's header (measured: equal to 1e-15; bound 1e-12)."""
    extra = ('\n      <config key="lateral_friction" value="0.5"/>'
             '\n      <config key="cornering_slip" value="0.1"/>')
    depth, forward, slide = 1e-3, 0.4, (0.01, 0.03)
    # the hub moves at `forward` along x; the wheel spins so that the contact point slides
    # by slide[0] along x: v_contact = v_hub + w x (0, 0, -(R - depth)) = v_hub - w_y (R - d).
    spin = (forward - slide[0]) / (R - depth)
    got = _forces(_wheel("sphere", extra), R - depth, lin=(forward, slide[1], 0), spin=spin)
    normal = K * depth
    ul, ut = slide[0] / EPS, slide[1] / max(EPS, 0.1 * forward)
    root = math.sqrt(ul * ul + ut * ut + 1)
    want = np.array([-MU * normal * ul / root, -0.5 * MU * normal * ut / root])
    np.testing.assert_allclose(got[:2], want, rtol=1e-12)
    isotropic = _forces(_wheel("sphere"), R - depth, lin=(forward, slide[1], 0), spin=spin)
    assert abs(got[1]) < 0.5 * abs(isotropic[1])  # less grip across than the isotropic tyre


def test_a_longitudinal_slip_ratio_makes_the_longitudinal_force_linear_in_it():
    """With longitudinal_slip 0.1 as well, the longitudinal regularisation is 0.1 x 0.4 =
    0.04 m/s instead of eps (2 cm/s): the same hand computation with u_l = v_l / 0.04
    (measured: equal to 1e-15; bound 1e-12), so the same slide pulls less along the
    heading than without it; alone (isotropic friction, no cornering slip) it is still the
    anisotropic law, with u_t = v_t / eps."""
    depth, forward, slide = 1e-3, 0.4, (0.01, 0.03)
    spin = (forward - slide[0]) / (R - depth)
    normal = K * depth
    for extra, ratio, alpha in (
            ('\n      <config key="lateral_friction" value="0.5"/>'
             '\n      <config key="cornering_slip" value="0.1"/>'
             '\n      <config key="longitudinal_slip" value="0.1"/>', 0.5, 0.1),
            ('\n      <config key="longitudinal_slip" value="0.1"/>', 1.0, 0.0)):
        got = _forces(_wheel("sphere", extra), R - depth, lin=(forward, slide[1], 0),
                      spin=spin)
        ul = slide[0] / max(EPS, 0.1 * forward)
        ut = slide[1] / max(EPS, alpha * forward)
        root = math.sqrt(ul * ul + ut * ut + 1)
        want = np.array([-MU * normal * ul / root, -ratio * MU * normal * ut / root])
        np.testing.assert_allclose(got[:2], want, rtol=1e-12)
        without = _forces(_wheel("sphere", extra.split("\n      <config key=\"long")[0]),
                          R - depth, lin=(forward, slide[1], 0), spin=spin)
        assert abs(got[0]) < 0.8 * abs(without[0])  # a softer pull along the heading


def test_an_anisotropic_tyre_without_a_hinge_and_a_bad_ratio_are_refused():
    """MuJoCo refuses the plugin's init, with the plugin's reason in its message."""
    lateral = '\n      <config key="lateral_friction" value="0.5"/>'
    mujoco.MjData(_wheel("sphere", lateral))  # with its hinge: accepted
    for extra, hinge, says in ((lateral, False, "has no hinge joint"),
                               (lateral.replace("0.5", "-1"), True, "must be a positive")):
        with pytest.raises(ValueError, match=says):
            mujoco.MjData(_wheel("sphere", extra, hinge))


def _block(implicit: str = "") -> mujoco.MjModel:
    """A sphere tyre on three slide joints (no rotation): the contact point's inverse
    inertia is 1/m in each direction, so its slip decays as v' = -(mu g / eps) v."""
    ensure_loaded()
    extra = f'\n      <config key="implicit" value="{implicit}"/>' if implicit else ""
    xml = f"""
<mujoco>
  <option timestep="0.002"/>
{_plugin(extra)}
  <worldbody>
    <body name="block" pos="0 0 {R}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <geom name="tyre" type="sphere" size="{R}" mass="1" friction="{MU} 0.005 0.0001"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


@pytest.mark.parametrize("theta", [None, 0.5, 1.0])
def test_the_implicit_tyre_decays_a_slip_by_the_theta_methods_factor(theta):
    """Issue 32, item 3. Settled at rest, then given a lateral slip of 1e-4 m/s (deep in
    the linear region, |v| << eps), the block's slip decays with x = dt mu g / eps = 0.785
    per 2 ms step, where the exact factor is exp(-x) = 0.456 a step: the explicit force
    gives 1 - x = 0.215, the theta-method (1 - (1 - theta) x) / (1 + theta x): 0.436 for
    the trapezoid (4.4% from exact), 0.560 for backward Euler (measured: each within 1e-5
    of its formula; bound 1e-3). The normal load is the weight (measured to 2e-14; bound
    1e-6)."""
    model = _block("" if theta is None else repr(theta))
    data = mujoco.MjData(model)
    data.qpos[2] = model.opt.gravity[2] * 1.0 / K  # sunk by the static deflection
    mujoco.mj_step(model, data, 1000)
    assert data.qfrc_passive[2] == pytest.approx(9.81, rel=1e-6)
    data.qvel[1] = 1e-4
    factors = []
    for _ in range(3):
        before = data.qvel[1]
        mujoco.mj_step(model, data)
        factors.append(data.qvel[1] / before)
    x = model.opt.timestep * MU * 9.81 / EPS
    want = 1 - x if theta is None else (1 - (1 - theta) * x) / (1 + theta * x)
    np.testing.assert_allclose(factors, want, atol=1e-3)
    if theta == 0.5:
        assert factors[0] == pytest.approx(math.exp(-x), rel=0.05)


def test_the_implicit_tyre_keeps_the_explicit_tyres_equilibria():
    """The scheme changes transients, not steady states: on a steady arc the HBE-RoboCar on
    the implicit tyre (theta 0.5) turns at the explicit tyre's chi (measured: equal to
    1e-5; bound 1e-4), and at a 2 ms step, where the explicit one does not converge
    (docs/ground_truth.md), it still does (to 1e-4)."""
    from ddmr_mj.model import tyre
    from ddmr_mj.model.manoeuvres import drive_steady
    from ddmr_mj.model.robot import NominalParameters, load_spec, model_path

    def chi(implicit, dt=None):
        spec = tyre.explicit(load_spec(model_path("hbe_robocar_contact")), implicit=implicit)
        if dt:
            spec.option.timestep = dt
        model = spec.compile()
        half = NominalParameters.from_model(model).half_track
        return drive_steady(model, 0.25, 0.15, settle=2.0, measure=2.0).ratio(half)

    explicit = chi(None)
    assert chi(0.5) == pytest.approx(explicit, abs=1e-4)
    assert chi(0.5, 0.002) == pytest.approx(explicit, abs=1e-4)


def test_a_deflection_is_refused_past_a_fifth_of_the_tyres_radius():
    """Survivor N15 (eighth set): the largest static deflection is 20% of the tyre's radius
    (``MAX_DEFLECTION_SHARE``), not of its diameter: on the HBE-RoboCar's 32.5 mm tyres
    6.4 mm is a tyre, 6.6 mm is refused in one line."""
    from ddmr_mj.core.exits import UsageError
    from ddmr_mj.model import tyre_spec
    from ddmr_mj.model.robot import model_path

    radius = float(mujoco.MjModel.from_xml_path(str(model_path("hbe_robocar_contact")))
                   .geom("wheel_fl_tyre").size[0])
    assert tyre_spec.MAX_DEFLECTION_SHARE * radius == pytest.approx(0.0065)
    tyre_spec.explicit(mujoco.MjSpec.from_file(str(model_path("hbe_robocar_contact"))), 0.0064)
    with pytest.raises(UsageError, match=r"--deflection 0.0066 m is more than 20% of "
                                         r"wheel_fl_tyre's radius \(0.0325 m\)"):
        tyre_spec.explicit(mujoco.MjSpec.from_file(str(model_path("hbe_robocar_contact"))), 0.0066)
