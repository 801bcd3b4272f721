"""The ground (issue 32, item 1): surfaces, the tyres' friction per wheel, the explicit
tyre's anisotropy and the centre of mass, each changing the physics in the direction
physics says; their draws and their refusals."""

import dataclasses

import mujoco
import numpy as np
import pytest

from ddmr_mj.core.exits import UsageError
from ddmr_mj.model import ground
from ddmr_mj.model.manoeuvres import drive_steady
from ddmr_mj.model.perturbation import PerturbationFactors, PerturbationRanges, perturb
from ddmr_mj.model.robot import NominalParameters, RobotIndex, load_model
from ddmr_mj.model.tyre import STATIC_DEFLECTION_M
from ddmr_mj.sim.config import RunConfig

WHEELS = ("fl", "fr", "rl", "rr")


def _tyre_loads(model, steps=1500):
    """Each tyre's share of the load at rest: the plugin's normal force is k x depth with
    one k for all four, so the shares are the depths'."""
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, steps)
    ids = [model.geom(f"wheel_{w}_tyre").id for w in WHEELS]
    depth = model.geom_size[ids, 0] - data.geom_xpos[ids, 2]
    return depth / depth.sum()  # the plugin's load is k x depth at rest


def test_a_forward_centre_of_mass_loads_the_front_tyres_by_the_lever_rule():
    """At rest, a centre of mass 20% of the half wheelbase a forward of the axles' middle
    puts (1 + 0.2) / 2 = 60% of the load on the front pair (the lever rule; measured
    0.5998, the wheels' own mass is centred; bound 1%), and 10% of the half track to the
    left puts 55% on the left pair; the nominal robot's split is even (to 1e-6)."""
    even = _tyre_loads(load_model())
    np.testing.assert_allclose(even, 0.25, atol=1e-6)
    m = perturb(PerturbationFactors(com_offset=(0.2, 0.1, 0.0))).model
    share = _tyre_loads(m)
    p = NominalParameters.from_model(load_model())
    chassis = m.body("chassis").mass[0] / (m.body("chassis").mass[0] + 4 * m.body(
        "wheel_fl").mass[0])
    want_front = 0.5 + 0.5 * 0.2 * chassis
    want_left = 0.5 + 0.5 * 0.1 * chassis
    assert share[0] + share[1] == pytest.approx(want_front, rel=0.01)  # fl + fr
    assert share[0] + share[2] == pytest.approx(want_left, rel=0.01)  # fl + rl (left: +y)
    assert p.half_wheelbase > 0


def test_a_centre_of_mass_offset_is_its_shares_of_the_half_wheelbase_track_and_radius():
    """Survivor S04 (eleventh set): the height offset scaled by the tyre's half width, not
    the wheel radius. The chassis's centre of mass moves, in its frame, by the offset's
    three shares of the half wheelbase a, the half track c and the wheel radius r."""
    nominal = load_model()
    p = NominalParameters.from_model(nominal)
    m = perturb(PerturbationFactors(com_offset=(0.2, -0.1, 0.3))).model
    moved = m.body("chassis").ipos - nominal.body("chassis").ipos
    want = (0.2 * p.half_wheelbase, -0.1 * p.half_track, 0.3 * p.wheel_radius)
    np.testing.assert_allclose(moved, want, rtol=1e-9, atol=1e-15)
    assert len({round(v, 6) for v in (p.half_wheelbase, p.half_track, p.wheel_radius)}) == 3


def _chi(factors: PerturbationFactors, v: float = 0.0, half_tracks: float = 8.0) -> float:
    """chi turning in place at 0.1 m/s rim speed (v = 0), or on an arc of ``half_tracks``
    half tracks at forward speed v."""
    from ddmr_mj.model.manoeuvres import CHI_GUESS

    model = perturb(factors).model
    half = NominalParameters.from_model(model).half_track
    dv = v / half_tracks * CHI_GUESS
    right, left = (0.1, -0.1) if v == 0 else (v + dv, v - dv)
    return drive_steady(model, right, left, settle=2.0, measure=2.0).ratio(half)


_chi_in_place = _chi


def test_less_lateral_friction_lowers_chi_toward_a_differential_drive():
    """Turning in place, chi is set by the lateral friction that resists the yaw against
    the longitudinal friction that drives it: a tyre with 70% of its friction across its
    heading turns with less skid, so chi falls toward 1 (measured: 1.656 -> 1.464; 1.656 x
    the loaded radius 0.9846 r is the isotropic Coulomb value 1 + (a/c)^2 = 1.631). On an
    arc of 8 half tracks at 0.2 m/s, a cornering slip of 0.1 rad lowers it further (1.656
    -> 1.624; the wheels' lateral slip is then inside the linear region). Bounds: the
    ordering with a margin of 0.02, and the isotropic chi within 1% of the geometry's."""
    iso = _chi(PerturbationFactors())
    p = NominalParameters.from_model(load_model())
    loaded = (p.wheel_radius - STATIC_DEFLECTION_M) / p.wheel_radius  # the rolling radius
    assert iso * loaded == pytest.approx(1 + (p.half_wheelbase / p.half_track) ** 2,
                                         rel=0.01)
    assert 1.0 < _chi(PerturbationFactors(lateral_friction=0.7)) < iso - 0.1
    arc = _chi(PerturbationFactors(), v=0.2)
    assert _chi(PerturbationFactors(cornering_slip=0.1), v=0.2) < arc - 0.02


def test_a_fore_and_aft_load_transfer_lowers_chi_in_place_whichever_way_it_goes():
    """Load transfer, issue 32: with the centre of mass moved forward (or back) by a share d
    of the half wheelbase the front (rear) tyres carry more of the weight, and the turn in
    place pivots nearer them, so the loaded tyres' lateral forces act on shorter lever arms:
    the yaw resists less and chi falls, the same for +d and -d (the robot's mirror image),
    and more for a larger d (measured: 1.6561 at 0, 1.6291 at d = +-0.1, 1.5875 at 0.2).
    Bounds: +-d equal to 1e-6, a fall of at least 0.01 at 0.1 and more at 0.2."""
    nominal = _chi_in_place(PerturbationFactors())
    ahead = _chi_in_place(PerturbationFactors(com_offset=(0.1, 0.0, 0.0)))
    behind = _chi_in_place(PerturbationFactors(com_offset=(-0.1, 0.0, 0.0)))
    further = _chi_in_place(PerturbationFactors(com_offset=(0.2, 0.0, 0.0)))
    assert ahead == pytest.approx(behind, abs=1e-6)
    assert further < ahead < nominal - 0.01


def test_a_longitudinal_slip_ratio_takes_the_speed_out_of_chi_in_place_on_tile():
    """Tile (friction 0.6, lateral ratio 0.85, cornering slip 0.1 rad) without its
    longitudinal slip ratio: the turn in place's chi falls with speed, because the
    longitudinal slip is regularised by a fixed 2 cm/s while the lateral is a slip angle,
    so at a rim speed 3 times as high more of the friction ellipse goes along the heading
    (measured: 1.5600 at 0.3 m/s rim speed, 1.1554 at 0.9 m/s). With it (the surface's
    longitudinal_slip 0.1, a slip ratio) the two slips scale alike, and chi is the same at
    both speeds (measured 1.5600 and 1.5600). Bounds: a fall of more than 10% without it,
    within 0.5% with it."""
    tile = ground.on("tile", PerturbationFactors())
    assert tile.longitudinal_slip == tile.cornering_slip == 0.1  # a brush tyre's: equal
    assert all(f.longitudinal_slip == f.cornering_slip
               for f in (ground.on(n, PerturbationFactors()) for n in ground.SURFACES))

    def spin(factors, rim):
        model = perturb(factors).model
        half = NominalParameters.from_model(model).half_track
        return drive_steady(model, rim, -rim, settle=2.0, measure=2.0).ratio(half)

    without = dataclasses.replace(tile, longitudinal_slip=0.0)
    assert spin(without, 0.9) < 0.9 * spin(without, 0.3)
    assert spin(tile, 0.9) == pytest.approx(spin(tile, 0.3), rel=0.005)


def test_a_lower_friction_floor_keeps_chi_but_a_surface_with_cornering_slip_moves_it():
    """Coulomb friction scales every force alike, so halving mu leaves the quasi-static chi
    where it was (measured: 1.656099 -> 1.656106; bound 1%); the tile's anisotropy does
    not (measured 1.560; bound 0.05 below)."""
    iso = _chi_in_place(PerturbationFactors())
    slippery = _chi_in_place(PerturbationFactors(friction_scale=0.5))
    assert slippery == pytest.approx(iso, rel=0.01)
    tile = _chi_in_place(ground.on("tile", PerturbationFactors()))
    assert tile < iso - 0.05


def test_the_ground_draw_is_seeded_within_its_ranges_and_leaves_the_other_draws_alone():
    """--uncertainty ground: the mass, inertia, radius, asymmetry and motor factors are
    the extended draw's, bit for bit (the ground is drawn after them); the friction and
    each wheel's factor lie in their ranges and differ between wheels and between seeds;
    the same seed gives the same bits."""
    ext = RunConfig(perturb=True, seed=5).robot_factors()
    gr = RunConfig(perturb=True, seed=5, ranges=PerturbationRanges.ground()).robot_factors()
    for f in dataclasses.fields(PerturbationFactors):
        if f.name in ("tyre_friction", "friction_scale", "wheel_friction",
                      "lateral_friction", "cornering_slip", "com_offset"):
            continue
        assert getattr(ext, f.name) == getattr(gr, f.name), f.name
    assert 0.8 <= gr.friction_scale <= 1.2 and gr.friction_scale != 1.0
    assert all(0.95 <= w <= 1.05 for w in gr.wheel_friction)
    assert len(set(gr.wheel_friction)) == len(gr.wheel_friction)
    assert all(abs(c) <= lim for c, lim in zip(gr.com_offset, (0.1, 0.1, 0.2), strict=True))
    again = RunConfig(perturb=True, seed=5, ranges=PerturbationRanges.ground()).robot_factors()
    assert again == gr
    other = RunConfig(perturb=True, seed=6, ranges=PerturbationRanges.ground()).robot_factors()
    assert other.friction_scale != gr.friction_scale
    model = perturb(gr).model
    mu = model.geom_friction[[model.geom(f"wheel_{w}_tyre").id for w in WHEELS], 0]
    idx = RobotIndex.from_model(model)
    want = [0.9 * gr.friction_scale * gr.wheel_friction[i] for i in range(len(idx.wheels))]
    np.testing.assert_allclose(mu, [want[idx.wheels.index(w)] for w in WHEELS], rtol=1e-12)


def test_a_surface_sets_the_simulated_floor_only_and_bad_ground_is_refused():
    tile = RunConfig(surface="tile").robot_factors()
    assert tile.tyre_friction == ground.SURFACES["tile"].friction
    explicit = RunConfig(surface="tile", factors=PerturbationFactors(mass_scale=1.1))
    assert explicit.robot_factors().tyre_friction == 0.6  # explicit factors, on the floor
    assert explicit.robot_factors().mass_scale == 1.1
    assert RunConfig().robot_factors().on_the_models_ground
    with pytest.raises(ValueError, match="unknown surface 'ice'"):
        RunConfig(surface="ice")
    for bad in ({"lateral_friction": 0.0}, {"cornering_slip": -0.1},
                {"com_offset": (0.9, 0, 0)}, {"wheel_friction": (1.0, 3.0)},
                {"tyre_friction": float("nan")}, {"longitudinal_slip": -0.1},
                {"longitudinal_slip": 1.5}, {"longitudinal_slip": float("inf")}):
        with pytest.raises(ValueError):
            PerturbationFactors(**bad)
    assert PerturbationFactors(longitudinal_slip=1.0).longitudinal_slip == 1.0
    assert not PerturbationFactors(longitudinal_slip=0.1).on_the_models_ground
    with pytest.raises(UsageError, match="needs the explicit tyre"):
        perturb(PerturbationFactors(lateral_friction=0.8), "hbe_robocar_contact")
    import subprocess
    import sys
    done = subprocess.run([sys.executable, "-m", "ddmr_mj.run", "eight", "--model",
                           "hbe_robocar_contact", "--surface", "tile", "--duration", "1",
                           "--no-rrd", "--quiet"], capture_output=True, text=True)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "needs the explicit tyre" in done.stderr


def test_the_husky_class_robot_on_the_explicit_tyre_skids_as_clearpath_publishes():
    """Clearpath's husky_control ships wheel_separation_multiplier 1.875 (docs/robots.md).
    The shipped Husky on MuJoCo's contact identifies 2.43 (+30%); husky, on
    the explicit tyre, turns in place at chi = 1.810 (measured; the calibration's fit
    gives 1.808): within 10% of 1.875, the issue's bound."""
    model = load_model("husky")
    half = NominalParameters.from_model(model).half_track
    chi = drive_steady(model, 0.3, -0.3, settle=2.0, measure=2.0).ratio(half)
    assert chi == pytest.approx(1.875, rel=0.10)
    assert chi == pytest.approx(1.810, rel=0.01)  # what was measured, not only the bound


def test_a_robots_ground_is_one_flat_row_of_its_study():
    """runs.csv has one value per cell: the centre-of-mass offset in three columns, the
    wheels' friction factors space-separated (empty when the ground is the MJCF's)."""
    f = PerturbationFactors(wheel_friction=(1.0, 0.97), com_offset=(0.1, -0.05, 0.0))
    row = f.as_row()
    assert row["wheel_friction"] == "1.0 0.97" and "com_offset" not in row
    assert (row["com_offset_x"], row["com_offset_y"], row["com_offset_z"]) == (0.1, -0.05, 0.0)
    assert not any(isinstance(v, tuple) for v in row.values())
    assert PerturbationFactors().as_row()["wheel_friction"] == ""


def test_the_calibration_draws_from_streams_no_scored_robot_has(monkeypatch):
    """Issue 32, item 5 (no inverse crime): the calibration's disturbance torques come from
    SeedStreams.for_calibration, never from a study robot's streams. The calibration is
    stopped at its first draw and its generator compared: it is the calibration stream of
    its first seed, and it is none of the 4 streams of any study seed 0..4095 (their first
    draws all differ)."""
    from ddmr_mj.model.calibration import Calibration
    from ddmr_mj.model.disturbance import DisturbanceConfig
    from ddmr_mj.model.perturbation import SeedStreams
    from ddmr_mj.study import calibrate

    seen = []

    class Stop(Exception):
        pass

    def spy(self, rng, n, dt, wheels=4):
        seen.append(rng.bit_generator.state)
        raise Stop

    monkeypatch.setattr(DisturbanceConfig, "sample", spy)
    with pytest.raises(Stop):
        calibrate.disturbance_slip(Calibration.load())
    first = calibrate.DISTURBANCE_SEEDS[0]
    assert seen == [SeedStreams.for_calibration(first).disturbance.bit_generator.state]
    for k in calibrate.DISTURBANCE_SEEDS:
        cal = SeedStreams.for_calibration(k)
        cal_draws = {tuple(g.random(4)) for g in (cal.perturbation, cal.disturbance,
                                                  cal.sensors, cal.imu)}
        for s in range(4096):
            st = SeedStreams.from_seed(s)
            for g in (st.perturbation, st.disturbance, st.sensors, st.imu):
                assert tuple(g.random(4)) not in cal_draws, (k, s)


def test_a_studys_summary_names_its_calibration_set():
    """Every committed calibration was identified on the calibration's own streams, and a
    study's summary names the file (with its SHA-256) and the set it was identified on."""
    import hashlib
    import json

    from ddmr_mj.model.robot import SHIPPED, calibration_path, models_dir
    from ddmr_mj.study.outputs import calibration_set

    for path in sorted(models_dir().glob("*.calibration.json")):
        slip = json.loads(path.read_text())["identified"]["disturbance_slip"]
        assert slip["seed_stream"] == "calibration", path.name
    got = calibration_set(None, None)
    path = calibration_path(None)
    assert got["file"] == path.name == SHIPPED["hbe_robocar"].replace(".xml",
                                                                           ".calibration.json")
    assert got["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert got["seed_stream"] == "calibration" and got["disturbance_seeds"] == [0, 1, 2]


def test_each_ground_factor_reaches_its_own_key_of_the_tyre_plugin():
    """Hand-written bug K04 (tools/hand_bugs_6.toml): the cornering slip written to the
    plugin's lateral_friction key. Each anisotropy factor alone, and both, reach their own
    key of the explicit tyre's config, and nothing else."""
    from ddmr_mj.model.perturbation import perturbed_spec
    from ddmr_mj.model.tyre_plugin import PLUGIN

    def config(**f):
        spec = perturbed_spec(PerturbationFactors(**f))
        return dict(next(p for p in spec.plugins if p.plugin_name == PLUGIN).config)

    base = config()
    assert "lateral_friction" not in base and "cornering_slip" not in base
    assert config(cornering_slip=0.1) == {**base, "cornering_slip": "0.1"}
    assert config(lateral_friction=0.8) == {**base, "lateral_friction": "0.8"}
    assert config(lateral_friction=0.8, cornering_slip=0.2) == {
        **base, "lateral_friction": "0.8", "cornering_slip": "0.2"}
    assert "longitudinal_slip" not in base
    assert config(longitudinal_slip=0.1) == {**base, "longitudinal_slip": "0.1"}
    assert config(cornering_slip=0.2, longitudinal_slip=0.05) == {
        **base, "cornering_slip": "0.2", "longitudinal_slip": "0.05"}


def test_a_runs_ground_is_drawn_from_its_stream_after_the_other_factors():
    """Hand-written bug K07 (tools/hand_bugs_6.toml): the ground drawn from a fresh copy of
    the seed's perturbation stream (so its uniforms were the mass's, inertia's ...). A run's
    factors under --uncertainty ground are the extended draw and then the ground's draw
    from the same stream, continued; over 1000 seeds the floor's friction factor is
    uncorrelated with the mass factor (|r| under 4.4 / sqrt(1000) = 0.14, a 4.4-sigma
    bound; measured -0.002)."""
    from ddmr_mj.model.perturbation import SeedStreams

    ranges = PerturbationRanges.ground()
    for seed in (0, 7):
        rng = SeedStreams.from_seed(seed).perturbation
        want = ranges.draw_ground(rng, ranges.draw(rng))
        assert RunConfig(perturb=True, seed=seed, ranges=ranges).robot_factors() == want
    f = [RunConfig(perturb=True, seed=s, ranges=ranges).robot_factors() for s in range(1000)]
    r = np.corrcoef([x.mass_scale for x in f], [x.friction_scale for x in f])[0, 1]
    assert abs(r) < 4.4 / np.sqrt(1000)
