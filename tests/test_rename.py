"""A robot file's ``[rename]``: every reference by name follows its element's new name.

The class behind the eighth set's rename survivors: an actuator's reference site, a
sensor's reference object, a contact pair's second geom, a rebuilt tendon's coefficients.
One stand-in holds every kind of reference MuJoCo resolves by name; renamed, it must be
the same model, element for element, under the new names.
"""

import mujoco
import pytest

from ddmr_mj.core.exits import UsageError
from ddmr_mj.model import rename

MODEL = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 .1"/>
    <light name="lamp" mode="targetbody" target="arm" pos="0 0 2"/>
    <body name="base" pos="0 0 .1">
      <freejoint/>
      <geom name="hull" type="box" size=".1 .05 .02" mass="1"/>
      <site name="s_ref" pos="0.05 0 0"/>
      <site name="s_act" pos="-0.05 0 0"/>
      <site name="s_side" pos="0 0.2 0"/>
      <camera name="cam" mode="targetbody" target="arm2" pos="1 0 1"/>
      <body name="arm" pos="0 0.1 0">
        <joint name="j1" type="hinge" axis="0 1 0"/>
        <geom name="g_arm" type="capsule" size=".01 .03" mass=".1"/>
        <site name="s_arm" pos="0 0 .03"/>
        <body name="arm2" pos="0 0 .06">
          <joint name="j2" type="hinge" axis="0 1 0"/>
          <geom name="g_cyl" type="cylinder" size=".02 .01" mass=".1"/>
          <site name="s_tip" pos="0 0 .02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="base" body2="arm2"/>
    <pair geom1="hull" geom2="g_cyl"/>
  </contact>
  <equality>
    <connect body1="arm2" body2="base" anchor="0 0 0" active="false"/>
    <joint joint1="j1" joint2="j2" active="false"/>
    <weld site1="s_tip" site2="s_ref" active="false"/>
  </equality>
  <tendon>
    <fixed name="tf"><joint joint="j1" coef="0.7"/><joint joint="j2" coef="-0.3"/></fixed>
    <spatial name="ts"><site site="s_arm"/><geom geom="g_cyl" sidesite="s_side"/>
      <site site="s_act"/></spatial>
  </tendon>
  <actuator>
    <motor name="m_site" site="s_act" refsite="s_ref" gear="1 0 0 0 0 0"/>
    <motor name="m_joint" joint="j1"/>
    <motor name="m_tendon" tendon="tf"/>
  </actuator>
  <sensor>
    <framepos name="fp" objtype="site" objname="s_arm" reftype="body" refname="arm2"/>
    <framequat name="fq" objtype="geom" objname="g_arm" reftype="site" refname="s_tip"/>
    <jointpos name="jp" joint="j2"/>
    <tendonpos name="tp" tendon="ts"/>
  </sensor>
</mujoco>
"""
#: Every element a reference names, renamed: [rename.<kind>] old = new.
TABLE = {"body": {"base": "chassis", "arm": "arm_new", "arm2": "arm2_new"},
         "joint": {"j1": "jj1", "j2": "jj2"},
         "geom": {"hull": "hull_new", "g_cyl": "cyl_new", "g_arm": "arm_geom"},
         "site": {"s_ref": "ref_new", "s_act": "act_new", "s_arm": "arm_site",
                  "s_side": "side_new", "s_tip": "tip_new"}}
OBJ = {mujoco.mjtObj.mjOBJ_BODY: "body", mujoco.mjtObj.mjOBJ_XBODY: "body",
       mujoco.mjtObj.mjOBJ_JOINT: "joint", mujoco.mjtObj.mjOBJ_GEOM: "geom",
       mujoco.mjtObj.mjOBJ_SITE: "site", mujoco.mjtObj.mjOBJ_TENDON: "tendon"}


def _name(model, kind: str, i: int) -> str | None:
    return None if i < 0 else mujoco.mj_id2name(model, getattr(mujoco.mjtObj,
                                                                f"mjOBJ_{kind.upper()}"), i)


def references(model: mujoco.MjModel) -> dict:
    """Every reference of ``model`` by the names of what it refers to."""
    trn = {mujoco.mjtTrn.mjTRN_JOINT: "joint", mujoco.mjtTrn.mjTRN_SITE: "site",
           mujoco.mjtTrn.mjTRN_TENDON: "tendon"}
    out = {"actuator": {}, "sensor": {}, "tendon": {}}
    for a in range(model.nu):
        kind = trn[int(model.actuator_trntype[a])]
        out["actuator"][model.actuator(a).name] = (
            kind, _name(model, kind, model.actuator_trnid[a, 0]),
            _name(model, "site", model.actuator_trnid[a, 1]) if kind == "site" else None)
    for s in range(model.nsensor):
        ok, rk = OBJ.get(int(model.sensor_objtype[s])), OBJ.get(int(model.sensor_reftype[s]))
        out["sensor"][model.sensor(s).name] = (
            ok, ok and _name(model, ok, model.sensor_objid[s]),
            rk, rk and _name(model, rk, model.sensor_refid[s]))
    out["light"] = {model.light(i).name: _name(model, "body", model.light_targetbodyid[i])
                    for i in range(model.nlight)}
    out["camera"] = {model.camera(i).name: _name(model, "body", model.cam_targetbodyid[i])
                     for i in range(model.ncam)}
    out["exclude"] = sorted((_name(model, "body", int(s) >> 16),
                             _name(model, "body", int(s) & 0xFFFF))
                            for s in model.exclude_signature)
    out["pair"] = sorted((_name(model, "geom", model.pair_geom1[i]),
                          _name(model, "geom", model.pair_geom2[i])) for i in range(model.npair))
    eq_kind = {mujoco.mjtEq.mjEQ_CONNECT: "body", mujoco.mjtEq.mjEQ_JOINT: "joint",
               mujoco.mjtEq.mjEQ_WELD: "body"}
    out["equality"] = sorted(
        (int(model.eq_type[i]), OBJ[int(model.eq_objtype[i])] if model.eq_objtype[i]
         else eq_kind[int(model.eq_type[i])])
        + tuple(_name(model, OBJ[int(model.eq_objtype[i])] if model.eq_objtype[i] else
                      eq_kind[int(model.eq_type[i])], int(j))
                for j in (model.eq_obj1id[i], model.eq_obj2id[i]))
        for i in range(model.neq))
    wrap = {mujoco.mjtWrap.mjWRAP_JOINT: "joint", mujoco.mjtWrap.mjWRAP_SITE: "site",
            mujoco.mjtWrap.mjWRAP_SPHERE: "geom", mujoco.mjtWrap.mjWRAP_CYLINDER: "geom"}
    for t in range(model.ntendon):
        adr, num = int(model.tendon_adr[t]), int(model.tendon_num[t])
        path = []
        for w in range(adr, adr + num):
            kind = wrap[int(model.wrap_type[w])]
            prm = float(model.wrap_prm[w]) if kind == "joint" else (
                _name(model, "site", int(model.wrap_prm[w])) if kind == "geom" else None)
            path.append((kind, _name(model, kind, model.wrap_objid[w]), prm))
        out["tendon"][model.tendon(t).name] = path
    return out


def _renamed(value, kind_of=None):
    """``value`` (references by old names) with every name mapped to its new one."""
    new = {k: v for table in TABLE.values() for k, v in table.items()}
    if isinstance(value, dict):
        return {k: _renamed(v) for k, v in value.items()}
    if isinstance(value, list):
        return sorted(_renamed(v) for v in value) if value and isinstance(value[0], tuple) \
            and len(value[0]) == 2 else [_renamed(v) for v in value]
    if isinstance(value, tuple):
        return tuple(_renamed(v) for v in value)
    return new.get(value, value) if isinstance(value, str) else value


def test_every_reference_by_name_follows_a_rename(tmp_path):
    """Renamed under ``[rename.<kind>]``, the model is the same one: each actuator's target
    and reference site, each sensor's object and reference object, the light's and the
    camera's target, the exclude's and the pair's both sides, each equality's two
    objects, and each tendon's wraps (their joints' coefficients, their geoms' side
    sites) name the renamed elements; and a tendon made again keeps its name."""
    before = references(mujoco.MjModel.from_xml_string(MODEL))
    spec = mujoco.MjSpec.from_string(MODEL)
    wraps = rename.tendon_wraps(spec)
    rename.follow(spec, rename.renames(spec, TABLE, tmp_path / "r.robot.toml"), wraps)
    after = references(spec.compile())
    want = _renamed(before)
    for key in want:
        assert after[key] == want[key], key
    assert after["tendon"]["tf"] == [("joint", "jj1", 0.7), ("joint", "jj2", -0.3)]


def test_a_name_two_kinds_share_must_say_which_it_renames(tmp_path):
    """A name that is a joint and a site (or any two kinds) under plain ``[rename]`` is one
    line naming both kinds; under ``[rename.<kind>]`` it renames that kind alone."""
    text = MODEL.replace('<site name="s_act"', '<site name="j1"').replace(
        'site="s_act"', 'site="j1"')
    spec = mujoco.MjSpec.from_string(text)
    with pytest.raises(UsageError, match=r"'j1' names a joint and a site"):
        rename.renames(spec, {"base": "chassis", "j1": "x"}, tmp_path / "r.robot.toml")
    spec = mujoco.MjSpec.from_string(text)
    rename.renames(spec, {"body": {"base": "chassis"}, "site": {"j1": "x"}},
                   tmp_path / "r.robot.toml")
    assert spec.site("x") is not None and spec.joint("j1") is not None


def test_a_scene_robots_free_body_becomes_the_chassis_with_its_references(tmp_path):
    """A robot inside a scene file: its one free body, not named ``chassis``, becomes the
    chassis, and what named it by its old name (a light aimed at it, a sensor on it, an
    exclude) follows."""
    text = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 .1"/>
    <light name="lamp" mode="targetbody" target="rover" pos="0 0 2"/>
    <body name="rover" pos="0 0 .1">
      <freejoint/>
      <geom name="hull" type="box" size=".1 .05 .02" mass="1"/>
      <body name="arm"><joint name="j" axis="0 1 0"/><geom size=".01" mass=".1"/></body>
    </body>
  </worldbody>
  <contact><exclude body1="rover" body2="arm"/></contact>
  <sensor><framepos name="fp" objtype="body" objname="rover"/></sensor>
</mujoco>"""
    before = references(mujoco.MjModel.from_xml_string(text))
    spec = mujoco.MjSpec.from_string(text)
    done = rename.renames(spec, {}, tmp_path / "r.robot.toml")
    assert done["body"] == {"rover": "chassis"}
    rename.follow(spec, done, rename.tendon_wraps(spec))
    after = references(spec.compile())
    swap = {"rover": "chassis"}

    def new(v):
        if isinstance(v, dict):
            return {k: new(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return type(v)(new(x) for x in v)
        return swap.get(v, v)

    assert after == new(before)
    assert after["light"]["lamp"] == "chassis"
