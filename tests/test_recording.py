"""Rerun recordings: written by the CLI, verified, read back offline."""

import itertools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rrc

from ddmr_mj.control.trajectories import BUILTIN
from ddmr_mj.core.kinematics import wrap_angle
from ddmr_mj.estimation.gates import GateConfig
from ddmr_mj.model.robot import RobotIndex
from ddmr_mj.outputs import recording
from ddmr_mj.sim.options import gates_with
from ddmr_mj.sim.simulation import RunConfig, run

#: The recorded run gates both sensors at this probability, so that it has rejections to
#: record (about 1% of its readings).
GATE_P = 0.99
GATED = RunConfig(perturb=True, seed=1, gates=gates_with(GateConfig(), GATE_P))
RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def _verify(path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True,
                          timeout=120)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    p = subprocess.run([sys.executable, "-m", "ddmr_mj.run", "eight", "--perturb", "--seed",
                        "1", "--gate", str(GATE_P), "--summary-json", "s.json", "--rrd",
                        "r.rrd", "--quiet"],
                       cwd=d, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return d


def _chunks(path):
    reader = rrc.RrdReader(str(path))
    return reader, list(reader.stream())


def _column(chunk, suffix):
    rb = chunk.to_record_batch()
    for name in rb.schema.names:
        if name.endswith(suffix):
            return rb.column(name).to_pylist()
    raise KeyError(suffix)


def _views(container):
    for item in getattr(container, "contents", []):
        if hasattr(item, "origin"):
            yield item
        else:
            yield from _views(item)


def test_every_view_of_the_layout_shows_entities_the_recording_holds(recorded):
    """A view whose origin names no recorded entity is an empty panel. Each view of the
    layout has an origin under which the recording holds an entity, and each time series
    view holds at least one series; every recorded series is in one of the views."""
    from ddmr_mj.outputs.blueprint import blueprint

    _, chunks = _chunks(recorded / "r.rrd")
    paths = {c.entity_path for c in chunks}
    views = list(_views(blueprint().root_container))
    assert len(views) >= 10
    for v in views:
        under = [p for p in paths if p == f"/{v.origin}" or p.startswith(f"/{v.origin}/")]
        assert under, (v.name, v.origin)
    series = {p for p in paths if p.startswith("/plots/")}
    shown = {p for p in series for v in views if type(v).__name__ == "TimeSeriesView"
             and (p == f"/{v.origin}" or p.startswith(f"/{v.origin}/"))}
    assert shown == series


def test_recording_verifies(recorded):
    assert (recorded / "s.json").exists()
    p = _verify(recorded / "r.rrd")
    assert p.returncode == 0, p.stdout + p.stderr
    assert sorted(p.name for p in recorded.iterdir()) == ["r.rrd", "s.json"]


def _by_entity(chunks):
    out = {}
    for c in chunks:
        out.setdefault(c.entity_path, []).append(c)
    return out


def _temporal(chunks, suffix):
    """Concatenated values of a temporal component over the chunks, in time order."""
    parts = []
    for c in chunks:
        if c.is_static:
            continue
        rb = c.to_record_batch()
        times = rb.column("sim_time").cast("int64").to_pylist()
        values = next(rb.column(n).to_pylist() for n in rb.schema.names if n.endswith(suffix))
        parts += list(zip(times, values, strict=True))
    parts.sort(key=lambda tv: tv[0])
    return [v for _, v in parts]


def test_recording_holds_robot_paths_ellipses_series_and_blueprint(recorded):
    reader, chunks = _chunks(recorded / "r.rrd")
    assert reader.blueprints(), "no blueprint in the recording"
    by_entity = _by_entity(chunks)
    for entity in ("/world/robot", "/world/robot/wheel_fl", "/world/robot/chassis",
                   "/world/paths/desired", "/world/paths/true", "/world/paths/estimated",
                   "/world/ellipses", "/plots/error/position/tracking_cm",
                   "/plots/error/position/estimation_cm", "/plots/error/heading/tracking_deg",
                   "/plots/wheels/right/measured_mps", "/plots/wheels/left/command_mps",
                   "/plots/voltage/right_v", "/plots/voltage/left_v",
                   "/plots/gyro/measured_rad_s", "/plots/belief/position_sigma_mm",
                   "/plots/belief/log10_one_minus_bel", "/plots/gates/gyro_rejected",
                   "/plots/gates/accel_rejected", "/world/gates/gyro", "/world/gates/accel",
                   "/meta"):
        assert entity in by_entity, entity
    robot = by_entity["/world/robot"]
    rows = sum(c.num_rows for c in robot if not c.is_static)
    assert rows == 2244  # posed at 50 Hz over the 44.86 s lap: 4486 ticks of 10 ms, and the end
    # One 3-sigma ellipse a second (t = 0, 1, ..., 44 s), stamped on the simulation clock.
    assert len(_temporal(by_entity["/world/ellipses"], "LineStrips3D:strips")) == 45
    # Every series is named, with its unit in the name.
    names = [_column(c, "SeriesLines:names")[0][0] for path, cs in by_entity.items()
             if path.startswith("/plots/") for c in cs if c.is_static]
    assert len(names) == len(set(names)) == 17
    assert all("(" in n and n.endswith(")") for n in names), names
    # Only the simulation clock: no stray log_time timeline.
    timelines = {n for c in chunks for n in c.to_record_batch().schema.names if ":" not in n}
    assert timelines == {"sim_time", "rerun.controls.RowId"}


def test_logged_paths_and_belief_equal_the_simulation_trace(recorded):
    _, chunks = _chunks(recorded / "r.rrd")
    by_entity = _by_entity(chunks)
    trace = run(BUILTIN["eight"](), GATED).trace
    # The true path arrives one segment per sample: their ends are the trace, and the three
    # paths sit at distinct heights (they never z-fight).
    segments = np.array([s[0] for s in _temporal(by_entity["/world/paths/true"],
                                                 "LineStrips3D:strips")])
    assert segments.shape == (len(trace.t_hl) - 1, 2, 3)
    np.testing.assert_allclose(segments[:, 1, :2], trace.true_pose[0, 1:, :2], atol=1e-6)
    np.testing.assert_allclose(segments[1:, 0], segments[:-1, 1])  # contiguous
    desired = next(c for c in by_entity["/world/paths/desired"] if c.is_static)
    dashes = [np.array(s) for s in _column(desired, "LineStrips3D:strips")[0]]
    heights = {"desired": dashes[0][0, 2], "true": segments[0, 0, 2],
               "estimated": np.array(_temporal(by_entity["/world/paths/estimated"],
                                               "LineStrips3D:strips")[0][0])[0, 2]}
    # The desired path on top (never hidden under the estimate), dashed: every dash on the
    # reference, from its start, 5 cm of each 9 cm drawn.
    assert heights["true"] < heights["estimated"] < heights["desired"]
    ref = trace.ref_pose[0, :, :2]
    pts = np.concatenate([d[:, :2] for d in dashes])
    gap_to_ref = np.min(np.hypot(*(pts[:, None, :] - ref[None, ::2, :]).transpose(2, 0, 1)),
                        axis=1)
    assert gap_to_ref.max() < 0.01  # ref samples ~4 mm apart: a point on it is within 8 mm
    np.testing.assert_allclose(dashes[0][0, :2], ref[0], atol=1e-9)
    drawn = sum(np.hypot(*np.diff(d[:, :2], axis=0).T).sum() for d in dashes)
    length = np.hypot(*np.diff(ref, axis=0).T).sum()
    assert len(dashes) > 50 and 0.53 < drawn / length < 0.58
    # The belief: log10(1 - bel) with bel = 1 - sqrt(det P), and the position sigma in mm,
    # each against its own computation from the trace's covariance.
    logged = np.ravel(_temporal(by_entity["/plots/belief/log10_one_minus_bel"],
                                "Scalars:scalars"))
    p = trace.p_pose[0]
    np.testing.assert_allclose(logged, np.log10(np.sqrt(np.linalg.det(p))), rtol=1e-12)
    sigma = np.ravel(_temporal(by_entity["/plots/belief/position_sigma_mm"],
                               "Scalars:scalars"))
    np.testing.assert_allclose(sigma, [1e3 * np.sqrt(np.linalg.eigvalsh(m[:2, :2])[-1])
                                       for m in p], rtol=1e-9)
    # Errors in cm and degrees.
    err_cm = np.ravel(_temporal(by_entity["/plots/error/position/tracking_cm"],
                                "Scalars:scalars"))
    err = np.hypot(*(trace.true_pose[0, :, :2] - trace.ref_pose[0, :, :2]).T)
    np.testing.assert_allclose(err_cm, 100 * err, rtol=1e-12)
    summary = json.loads((recorded / "s.json").read_text())
    assert summary["rms_position_error_m"] == pytest.approx(np.sqrt(np.mean(err**2)),
                                                            rel=1e-12)


@pytest.fixture(scope="module")
def lap():
    """The run the ``recorded`` fixture's command made (seed 1, perturbed, one lap)."""
    return run(BUILTIN["eight"](), GATED)


def _scalars(by_entity, path):
    return np.ravel(_temporal(by_entity[path], "Scalars:scalars"))


def test_every_recorded_entity_is_the_trace_it_came_from(recorded, lap):
    """Bug: ``world/robot`` mirrored in y (or any entity fed the wrong column). Every
    temporal entity of the recording, read back from the .rrd, against the trace it was
    made from: the robot's pose and each wheel's rotation from qpos at 50 Hz, every series
    under plots/, the estimated path, and each 3-sigma ellipse's centre and second moment
    (the points of a 3-sigma ellipse have covariance 4.5 P). Positions are stored as
    float32 (1e-6 m here)."""
    _, chunks = _chunks(recorded / "r.rrd")
    by_entity = _by_entity(chunks)
    tr = lap.trace
    idx = RobotIndex.from_model(lap.model)
    a = idx.root_qposadr
    q = tr.qpos[0, :: recording.POSE_DECIMATION]
    trans = np.array([v[0] for v in _temporal(by_entity["/world/robot"],
                                              "Transform3D:translation")])
    quat = np.array([v[0] for v in _temporal(by_entity["/world/robot"],
                                             "Transform3D:quaternion")])
    np.testing.assert_allclose(trans, q[:, a: a + 3], rtol=0, atol=1e-6)
    np.testing.assert_allclose(quat, q[:, [a + 4, a + 5, a + 6, a + 3]], rtol=0, atol=1e-6)
    for w, wheel in enumerate(idx.wheels):
        wq = np.array([v[0] for v in _temporal(by_entity[f"/world/robot/wheel_{wheel}"],
                                               "Transform3D:quaternion")])
        half = 0.5 * q[:, idx.wheel_qposadr[w]]
        np.testing.assert_allclose(wq[:, 1], np.sin(half), rtol=0, atol=1e-6)
        np.testing.assert_allclose(wq[:, 3], np.cos(half), rtol=0, atol=1e-6)
        np.testing.assert_allclose(wq[:, [0, 2]], 0.0, atol=0)
    ref, true, est = tr.ref_pose[0], tr.true_pose[0], tr.est_pose[0]
    series = {
        "error/position/estimation_cm": 100 * np.hypot(*(est[:, :2] - true[:, :2]).T),
        "error/heading/tracking_deg": np.degrees(wrap_angle(true[:, 2] - ref[:, 2])),
        "error/heading/estimation_deg": np.degrees(wrap_angle(est[:, 2] - true[:, 2])),
        "gyro/measured_rad_s": tr.gyro[0],
        "voltage/right_v": tr.voltage[0, :, idx.right[0]],
        "voltage/left_v": tr.voltage[0, :, idx.left[0]],
        **{f"wheels/{name}/{kind}_mps": arr[0, :, side]
           for side, name in ((0, "right"), (1, "left"))
           for kind, arr in (("measured", tr.v_meas), ("command", tr.v_cmd),
                             ("true", tr.v_true))},
    }
    for path, expected in series.items():
        np.testing.assert_allclose(_scalars(by_entity, f"/plots/{path}"), expected,
                                   rtol=1e-12, atol=1e-15, err_msg=path)
    assert np.ptp(tr.voltage[0, :, idx.right[0]] - tr.voltage[0, :, idx.left[0]]) > 1.0
    est_path = np.array([s[0] for s in _temporal(by_entity["/world/paths/estimated"],
                                                 "LineStrips3D:strips")])
    np.testing.assert_allclose(est_path[:, 1, :2], est[1:, :2], rtol=0, atol=1e-6)
    # The innovation gates: each sensor's count so far, and a marker at each rejection.
    for i, sensor in enumerate(("gyro", "accel")):
        np.testing.assert_array_equal(_scalars(by_entity, f"/plots/gates/{sensor}_rejected"),
                                      np.cumsum(tr.gated[0, :, i]), err_msg=sensor)
        marks = np.array([p[0] for p in _temporal(by_entity[f"/world/gates/{sensor}"],
                                                  "Points3D:positions")])
        js = np.flatnonzero(tr.gated[0, :, i])
        assert len(js) > 5, sensor
        np.testing.assert_allclose(marks[:, :2], est[js, :2], rtol=0, atol=1e-6)
    strips = [np.array(s[0]) for s in _temporal(by_entity["/world/ellipses"],
                                                "LineStrips3D:strips")]
    every = round(recording.ELLIPSE_EVERY_S / (tr.t_hl[1] - tr.t_hl[0]))
    for k, pts in enumerate(strips):
        ring = pts[:-1, :2].astype(float)  # the last point closes the ring
        j = k * every
        np.testing.assert_allclose(ring.mean(axis=0), est[j, :2], rtol=0, atol=1e-6)
        cov = (ring - ring.mean(axis=0)).T @ (ring - ring.mean(axis=0)) / len(ring)
        np.testing.assert_allclose(cov, 4.5 * tr.p_pose[0, j, :2, :2], rtol=1e-3,
                                   atol=1e-3 * np.abs(4.5 * tr.p_pose[0, j, :2, :2]).max())


def test_every_recorded_entity_is_stamped_at_its_own_samples_time(recorded, lap):
    """Bug: each path segment stamped at its start, not at the sample it ends on (the
    map then shows the path one sample ahead of the time cursor). Every temporal entity's
    times, read back from the .rrd: each path segment at its end sample's instant, every
    high-level series at the high-level instants, every low-level one at the low-level
    instants, each gate marker at its rejected reading's instant, each ellipse on the
    whole seconds."""
    contents = _contents(recorded / "r.rrd")
    tr = lap.trace

    def times(entity, suffix):
        return np.array([t for t, name, _ in contents[entity] if name.endswith(suffix)]) * 1e-9

    for name in ("true", "estimated"):
        np.testing.assert_allclose(times(f"/world/paths/{name}", "strips"), tr.t_hl[1:],
                                   rtol=0, atol=1e-9, err_msg=name)
    for entity in contents:
        if not entity.startswith("/plots/"):
            continue
        low = entity.startswith(("/plots/wheels/", "/plots/voltage/"))
        np.testing.assert_allclose(times(entity, "scalars"), tr.t_ll if low else tr.t_hl,
                                   rtol=0, atol=1e-9, err_msg=entity)
    for i, sensor in enumerate(("gyro", "accel")):
        np.testing.assert_allclose(times(f"/world/gates/{sensor}", "positions"),
                                   tr.t_hl[np.flatnonzero(tr.gated[0, :, i])], rtol=0,
                                   atol=1e-9, err_msg=sensor)
    every = round(recording.ELLIPSE_EVERY_S / (tr.t_hl[1] - tr.t_hl[0]))
    np.testing.assert_allclose(times("/world/ellipses", "strips"), tr.t_hl[::every], rtol=0,
                               atol=1e-9)


def test_the_map_camera_looks_down_with_y_up():
    eye = recording.top_down_eye(np.array([[-1.0, -0.5], [1.0, 0.5]]))
    up = np.ravel(eye.eye_up.as_arrow_array().to_pylist())
    pos = np.ravel(eye.position.as_arrow_array().to_pylist())
    target = np.ravel(eye.look_target.as_arrow_array().to_pylist())
    np.testing.assert_allclose(up, [0, 1, 0])
    np.testing.assert_allclose(pos[:2], target[:2])  # straight above the centre
    assert pos[2] > 1.0 and target[2] == 0.0


@pytest.mark.parametrize("eye", ["top_down_eye", "oblique_eye"])
def test_each_camera_looks_at_the_centre_of_the_paths_bounds(eye):
    """A path away from the origin (x in [2, 4], y in [-1, 3]) is framed on its own centre,
    (3, 1) on the floor, by the map's camera and by the 3-D view's."""
    got = getattr(recording, eye)(np.array([[2.0, -1.0], [4.0, 3.0]]))
    target = np.ravel(got.look_target.as_arrow_array().to_pylist())
    np.testing.assert_allclose(target, [3.0, 1.0, 0.0])


def test_a_ctrl_c_as_the_address_is_printed_stops_the_viewer_and_exits_0(monkeypatch):
    """Bug (seen once in the suite under load): the address was printed before the block
    that catches Ctrl-C, so a SIGINT delivered as ``print`` returned (the moment a user,
    or the test below, has read the address) escaped as exit 130. Here the signal arrives
    inside the print."""
    from ddmr_mj.core import exits
    from ddmr_mj.outputs import destination

    stopped = []

    class Viewer:  # the served viewer process: never exits by itself
        returncode = None

        def wait(self):
            raise AssertionError("the signal arrived before wait")

    def interrupted_print(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(destination.viewer, "serve", lambda rrd, web_port=None: (Viewer(), 1, 2))
    monkeypatch.setattr(destination.viewer, "stop", stopped.append)
    monkeypatch.setattr("builtins.print", interrupted_print)
    try:
        code = destination.serve(Path("r.rrd"))
    except KeyboardInterrupt:
        pytest.fail("the Ctrl-C escaped serve (the command would exit 130)")
    assert code == exits.OK
    assert len(stopped) == 1


def test_serve_hosts_the_viewer_on_localhost_until_ctrl_c(tmp_path):
    """On the port asked for (``--port``), on 127.0.0.1 only, until Ctrl-C."""
    import signal
    import urllib.request

    from ddmr_mj.outputs.viewer import free_port

    asked = free_port()
    p = subprocess.Popen([sys.executable, "-m", "ddmr_mj.run", "eight", "--duration", "2",
                          "--rrd", "r.rrd", "--serve", "--port", str(asked), "--quiet"],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    urls = []
    while len(urls) < 2:
        line = p.stdout.readline()
        assert line, p.stderr.read()
        if line.strip().startswith("http://127.0.0.1:"):
            urls.append(line.strip())
    assert urls[1] == urls[0] + "&renderer=webgl"
    with urllib.request.urlopen(urls[0], timeout=10) as page:
        assert page.status == 200
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    port = int(urls[0].split(":")[2].split("/")[0])
    assert port == asked
    with pytest.raises(OSError):  # the server is gone with its launcher
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)


def test_unreachable_viewer_still_writes_the_file(tmp_path):
    # Port 9 (discard) on loopback: nothing listens; the live side must only warn.
    p = subprocess.run([sys.executable, "-m", "ddmr_mj.run", "eight", "--duration", "2",
                        "--connect", "rerun+http://127.0.0.1:9/proxy", "--rrd", "c.rrd",
                        "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    ours = [ln for ln in p.stderr.splitlines() if ln.startswith(("warning:", "error:"))]
    assert len(ours) == 1 and ours[0].startswith("warning: live viewer not reached")
    assert _verify(tmp_path / "c.rrd").returncode == 0


def test_the_step_experiments_recording_is_its_trace(tmp_path):
    """Survivor F29 (fourth set): the step experiment's right voltage read from a left
    wheel. Every series of ``run step``'s recording, read back, against the step response
    it was made from: each side's true, commanded and measured wheel speed, and each
    side's voltage."""
    from ddmr_mj.study.stepresponse import step_response

    p = subprocess.run([sys.executable, "-m", "ddmr_mj.run", "step", "--rrd", "st.rrd",
                        "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    by_entity = _by_entity(_chunks(tmp_path / "st.rrd")[1])
    st = step_response()
    from ddmr_mj.model.robot import load_model

    idx = RobotIndex.from_model(load_model(None))
    series = {"voltage/right_v": st.voltage[:, idx.right[0]],
              "voltage/left_v": st.voltage[:, idx.left[0]],
              **{f"wheels/{name}/{kind}_mps": arr[:, side]
                 for side, name in ((0, "right"), (1, "left"))
                 for kind, arr in (("true", st.v_true), ("command", st.v_cmd),
                                   ("measured", st.v_meas))}}
    assert np.ptp(series["voltage/right_v"] - series["voltage/left_v"]) > 1.0
    for path, expected in series.items():
        np.testing.assert_allclose(_scalars(by_entity, f"/plots/{path}"), expected,
                                   rtol=1e-12, atol=1e-15, err_msg=path)


def _contents(path):
    """Every temporal value of a recording: entity -> sorted (time in ns, column, value)."""
    out = {}
    for c in _chunks(path)[1]:
        if c.is_static:
            continue
        rb = c.to_record_batch()
        times = rb.column("sim_time").cast("int64").to_pylist()
        for name in rb.schema.names:
            if ":" in name:
                out.setdefault(c.entity_path, []).extend(
                    (t, name, v) for t, v in zip(times, rb.column(name).to_pylist(),
                                                 strict=True))
    return {k: sorted(v, key=lambda e: (e[0], e[1])) for k, v in out.items()}


def test_a_recording_sent_block_by_block_is_the_one_sent_whole(tmp_path, lap):
    """A live viewer gets the run block by block as the loop makes it (``run``'s progress
    callback); a file gets it whole at the end. Both hold the same values at the same
    times for every temporal entity (the running count of gate rejections, the path's
    segments, the ellipses and the poses across the blocks' edges included); and the
    robot's pose is stamped at its own low-level instant."""
    def record(path, blocks):
        out = recording.Output(path)
        rec = recording.Recorder(out.rec, lap.model, lap.setup.params, {"scenario": "eight"})
        for j0, j1 in blocks:
            rec.send(lap.trace, j0, j1)
        out.close()
        return _contents(path)

    n = len(lap.trace.t_hl) - 1
    edges = [0, 1, 50, 51, 333, 1000, 1601, n + 1]  # odd sizes, an ellipse's instant, one step
    whole = record(tmp_path / "whole.rrd", [(0, n)])
    blocks = record(tmp_path / "blocks.rrd",
                    [(a, b - 1) for a, b in itertools.pairwise(edges)])
    assert sum(np.any(lap.trace.gated[0, 51:, i]) for i in range(2)) == 2  # later blocks gate
    assert set(blocks) == set(whole)
    for entity, values in whole.items():
        assert blocks[entity] == values, entity
    times = np.array([t for t, name, _ in whole["/world/robot"] if name.endswith("translation")])
    dt = lap.trace.t_ll[1] - lap.trace.t_ll[0]  # qpos: every low-level instant, the last too
    expected = np.arange(0, lap.trace.qpos.shape[1], recording.POSE_DECIMATION) * dt
    np.testing.assert_allclose(times * 1e-9, expected, rtol=0, atol=1e-6)


def test_every_line_of_the_meta_panel_is_the_runs_own_value():
    """Bug: the meta panel's inertia factor showing the mass factor (or a period showing
    another loop's). On a perturbed robot whose factors all differ, each factor line reads
    its own factor (x to 4 digits, its percentage), and the rates line names the physics
    step, the low-level and the high-level period, each its own."""
    import re

    res = run(BUILTIN["eight"](), RunConfig(perturb=True, seed=4, duration=0.2,
                                            disturbance=True))
    meta = recording.metadata_for(res)
    f, cfg = res.factors, res.config
    factors = {"mass": f.mass_scale, "inertia": f.inertia_scale,
               "wheel radius": f.wheel_radius_scale}
    assert len({round(v, 4) for v in factors.values()}) == 3  # the test tells them apart
    for key, value in factors.items():
        got = re.fullmatch(r"x(\d+\.\d{4}) \(([+-]\d+\.\d)%\)", meta[key])
        assert got, meta[key]
        assert float(got[1]) == pytest.approx(value, abs=5e-5), key
        assert float(got[2]) == pytest.approx(100 * (value - 1), abs=0.05), key
    rates = re.fullmatch(r"physics (\S+) ms, low level (\S+) ms, high level and estimator "
                         r"(\S+) ms", meta["rates"])
    assert rates, meta["rates"]
    periods = (res.setup.params.timestep, cfg.low_level_period, cfg.high_level_period)
    assert len(set(periods)) == 3
    assert [float(v) * 1e-3 for v in rates.groups()] == pytest.approx(periods, rel=1e-9)
    d = cfg.disturbance_config
    assert meta["disturbance torque"] == f"{d.std_nm:g} N m std, {d.cutoff_hz:g} Hz"
    assert meta["seed"] == 4 and meta["estimator"] == cfg.estimator
    assert meta["nominal mass"] == f"{res.setup.params.mass:.3f} kg"
    assert meta["L_eff"] == f"{res.setup.calib.effective_half_track * 1e3:.1f} mm"


def test_the_recorded_robot_is_the_runs_own_geometry(recorded, lap):
    """The 3-D robot drawn from the run's own (perturbed) model: the chassis box is its
    ``chassis_deck`` geom (centre and half sizes), each wheel's cylinder has the tyre's
    radius and its visual geom's width, each wheel sits at its body's position, and the
    spoke is as long as the radius."""
    from ddmr_mj.model.robot import RobotIndex

    by_entity = _by_entity(_chunks(recorded / "r.rrd")[1])
    model = lap.model
    idx = RobotIndex.from_model(model)

    def static(entity, suffix):
        return next(_column(c, suffix) for c in by_entity[entity] if c.is_static
                    and any(n.endswith(suffix) for n in c.to_record_batch().schema.names))

    deck = model.geom("chassis_deck")
    np.testing.assert_allclose(static("/world/robot/chassis", "Boxes3D:half_sizes")[0][0],
                               deck.size, rtol=1e-6)
    np.testing.assert_allclose(static("/world/robot/chassis", "Boxes3D:centers")[0][0],
                               deck.pos, rtol=1e-6, atol=1e-9)
    contents = _contents(recorded / "r.rrd")
    for w in idx.wheels:
        tyre = f"/world/robot/wheel_{w}/tyre"
        radius = float(model.geom(f"wheel_{w}_tyre").size[0])
        assert static(tyre, "Cylinders3D:radii")[0][0] == pytest.approx(radius, rel=1e-6)
        width = 2 * float(model.geom(f"wheel_{w}_visual").size[1])
        assert static(tyre, "Cylinders3D:lengths")[0][0] == pytest.approx(width, rel=1e-6)
        spoke = np.array(static(f"/world/robot/wheel_{w}/spoke", "LineStrips3D:strips")[0][0])
        assert np.linalg.norm(spoke[1] - spoke[0]) == pytest.approx(radius, rel=1e-6)
        pos = [v for _, name, v in contents[f"/world/robot/wheel_{w}"]
               if name.endswith("translation")]
        np.testing.assert_allclose(pos[0][0], model.body(f"wheel_{w}").pos, rtol=1e-6,
                                   atol=1e-9)
    assert lap.factors.wheel_radius_scale != 1.0  # the perturbed radius, not the nominal


def _recorded_views(path: Path) -> set[tuple[str, str]]:
    """(name, origin) of every view in the blueprint a recording file carries."""
    reader = rrc.RrdReader(str(path))
    (store,) = reader.blueprints()
    views = set()
    for chunk in reader.stream(store=store):
        row = chunk.to_record_batch().to_pylist()[0]
        name = next((v for k, v in row.items() if k.endswith("display_name")), None)
        origin = next((v for k, v in row.items() if k.endswith("space_origin")), None)
        if name is not None and origin is not None:
            views.add((name[0], origin[0]))
    return views


@pytest.mark.parametrize("layout", ["step", "default"])
def test_a_recording_file_carries_the_layout_it_was_given(tmp_path, layout):
    """The step experiment's file opens on its own four panels, a run's on the default
    layout: the file's blueprint holds the given layout's views, by name and origin."""
    from ddmr_mj.outputs.blueprint import blueprint, step_blueprint

    given = step_blueprint() if layout == "step" else None
    out = recording.Output(tmp_path / "r.rrd", layout=given)
    out.close()
    expected = {(v.name, v.origin) for v in _views((given or blueprint()).root_container)}
    assert len(expected) == 4 if layout == "step" else len(expected) >= 10
    assert _recorded_views(tmp_path / "r.rrd") == {(str(n), str(o)) for n, o in expected}


def test_a_discarded_recording_writes_nothing_and_lets_its_live_viewer_go(tmp_path):
    """A run refused or interrupted before its end discards its output: no file, and the
    live viewer's connection is closed (not left to the garbage collector)."""
    out = recording.Output(tmp_path / "r.rrd")
    calls = []

    class Live:  # the live stream's side of it
        def disconnect(self):
            calls.append("disconnect")

    out.live = Live()
    out.discard()
    assert calls == ["disconnect"] and out.live is None and out.file is None
    assert list(tmp_path.iterdir()) == []
