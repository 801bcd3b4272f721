"""Where the closed loop's time goes, per control step: a profile of each part.

    python benchmarks/profile.py [--duration 120] [--runs 64] [--reps 3] [--compiled]

Issue 38, item 1 (docs/speed.md, "The loop's profile"). The 120 s eight (EKF, perturbed seed
0, recording off; a warm run, the gain schedule remembered) and a batch of ``--runs``
robots over one lap, each run once with every part below wrapped in a timer:

- physics: ``plant.step`` (``mj_step`` for a low-level period; the batch's threads);
- sensing: the plant's readers (encoders, root pose and velocity, wheel angles) and the
  encoder count conversion;
- the IMU model: the integrating IMU and the ADC quantisation;
- the estimator's step, and inside it ``NavModel.linearise`` (the motion model and its
  Jacobians); the rest of the step is the covariance predict and the two updates;
- the high-level law (the LQR command with its gain lookup) and the low-level law;
- actuation: the wheels' voltages and disturbance torques written to MuJoCo;
- trace writes (``ops.put``) and divergence checks (``ops.finite``, ``not_finite``, the
  plant's warning counters);
- the rest of the loop, by difference with an unwrapped run of the same robot(s).

This is the Python loop (``DDMR_MJ_COMPILED=0``), whose parts are Python calls. With
``--compiled``, the compiled loop (:mod:`ddmr_mj.sim.compiled_loop`): the single run against
a replay of its inputs; the batch as its chunks (physics and stages in one compiled call
per chunk, timed around it), the physics alone (each robot's ``mj_step`` replaying the
loop's inputs on numba's threads, as the chunks run it), and the set-up outside the chunks.

Each wrapper's own cost (measured on a no-op in the same process) is subtracted per call.
Prints microseconds per control step (20 ms; per robot for the batch) and each part's
share, and the machine. Medians of ``--reps`` unwrapped runs give the total.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import os
import platform
import statistics
import time

import mujoco
import numpy as np

from ddmr_mj.control.highlevel import AdaptiveLqr
from ddmr_mj.control.lowlevel import IntegralLqr
from ddmr_mj.control.trajectories import eight
from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.estimation import filters
from ddmr_mj.estimation.navmodel import NavModel
from ddmr_mj.sensing.sensors import Encoders
from ddmr_mj.sim import simulation
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.plant import BatchPlant, SinglePlant, profiler_off

PARTS = ("physics", "sensing", "IMU model", "estimator: linearise",
         "estimator: predict P, updates", "high-level law", "low-level law", "actuation",
         "trace writes", "divergence checks")


class Timers:
    def __init__(self):
        self.s = collections.defaultdict(float)
        self.calls = collections.defaultdict(int)
        self.overhead = 0.0

    def wrap(self, name, fn):
        s, calls, clock = self.s, self.calls, time.perf_counter

        def timed(*a, **k):
            t = clock()
            try:
                return fn(*a, **k)
            finally:
                s[name] += clock() - t
                calls[name] += 1
        return timed

    def measure_overhead(self, n=200_000):
        """The wrapper's own cost per call, on a no-op."""
        def g():
            return None

        f = Timers().wrap("noop", g)
        t = time.perf_counter()
        for _ in range(n):
            f()
        wrapped = (time.perf_counter() - t) / n
        t = time.perf_counter()
        for _ in range(n):
            g()
        self.overhead = max(wrapped - (time.perf_counter() - t) / n, 0.0)

    def net(self, name):
        return self.s[name] - self.calls[name] * self.overhead


def patched(timers: Timers):
    """(owner, attribute, wrapper) for every part; applied and undone by ``instrument``."""
    out = []

    def method(owner, attr, part):
        fn = getattr(owner, attr)
        out.append((owner, attr, staticmethod(timers.wrap(part, fn))
                    if isinstance(owner.__dict__.get(attr), staticmethod)
                    else timers.wrap(part, fn)))

    for plant in (SinglePlant, BatchPlant):
        method(plant, "step", "physics")
        method(plant, "set_wheel_ctrl", "actuation")
        method(plant, "set_wheel_torque", "actuation")
        method(plant, "warnings", "divergence checks")
        method(plant, "unstable", "divergence checks")
        reader = plant.reader
        out.append((plant, "reader", lambda self, field, adr, _r=reader: timers.wrap(
            "sensing", _r(self, field, adr))))
    method(Encoders, "counts_each", "sensing")
    for ops in (ScalarOps, VectorOps):
        method(ops, "put", "trace writes")
        method(ops, "finite", "divergence checks")
    for mod, attr, part in ((simulation, "integrating_imu", "IMU model"),
                            (simulation, "quantise", "IMU model"),
                            (simulation, "not_finite", "divergence checks")):
        out.append((mod, attr, timers.wrap(part, getattr(mod, attr))))
    for cls in (filters.EKF, filters.BatchEKF):
        method(cls, "step", "estimator")
    method(NavModel, "linearise", "estimator: linearise")
    method(AdaptiveLqr, "command", "high-level law")
    method(IntegralLqr, "step_sides", "low-level law")
    return out


def instrument(timers: Timers, body):
    saved = [(o, a, o.__dict__[a] if isinstance(o, type) else getattr(o, a))
             for o, a, _ in patched(timers)]
    try:
        for o, a, w in patched(timers):
            setattr(o, a, w)
        return body()
    finally:
        for o, a, v in saved:
            setattr(o, a, v)


def profile(label: str, body, steps: int, robots: int, reps: int) -> dict:
    body()  # warm: the gain schedule and the plugin
    walls = []
    for _ in range(reps):
        t = time.perf_counter()
        body()
        walls.append(time.perf_counter() - t)
    timers = Timers()
    timers.measure_overhead()
    instrument(timers, body)
    per = 1e6 / (steps * robots)
    parts = {p: timers.net(p) * per for p in PARTS if p in timers.s or p.startswith("est")}
    est = timers.net("estimator") * per
    parts["estimator: predict P, updates"] = est - parts.get("estimator: linearise", 0.0)
    total = statistics.median(walls) * per
    parts["the rest of the loop"] = total - sum(parts.values())
    print(f"\n{label}: {total:.1f} us per control step{' per robot' if robots > 1 else ''} "
          f"(median of {reps}; {steps} control steps, {robots} robot(s); the wrapper's "
          f"{timers.overhead * 1e9:.0f} ns a call subtracted)")
    print("| part | us per control step | share |")
    print("| --- | --- | --- |")
    for p, v in parts.items():
        print(f"| {p} | {v:.1f} | {100 * v / total:.0f}% |")
    return {"total_us": total, "parts_us": parts}


def profile_compiled(traj, cfg, runs: int, reps: int) -> None:
    """The compiled loop's parts: the single run against its replay; the batch's chunks,
    its physics alone and its set-up."""
    from replay import replay_single

    from ddmr_mj.sim import compiled_loop

    steps = round(cfg.duration / cfg.high_level_period)
    simulation.run(traj, cfg)
    loop, bare = [], []
    for _ in range(reps):
        t = time.perf_counter()
        res = simulation.run(traj, cfg)
        loop.append(time.perf_counter() - t)
        bare.append(replay_single(res)[0])
    per = 1e6 / steps
    m_loop, m_bare = statistics.median(loop), statistics.median(bare)
    print(f"\nsingle run, eight, EKF, recording off, compiled: {m_loop * per:.1f} us per "
          f"control step (median of {reps}), its replay's physics {m_bare * per:.1f}, the "
          f"rest {(m_loop - m_bare) * per:.1f} (set-up included: the gain schedule's "
          f"recursion, the draws)")
    one = dataclasses.replace(cfg, duration=None)
    seeds = list(range(runs))
    res = simulation.run_batch(traj, one, seeds, nthread=2, record_qpos=True)  # warm
    compiled_physics(res, one, 2)  # warm: its replay kernel compiles on first use
    lap = len(res.trace.t_hl) - 1
    real, spent = compiled_loop.batch_chunk, [0.0]

    def timed(*a):
        t = time.perf_counter()
        real(*a)
        spent[0] += time.perf_counter() - t
    walls, chunks, physics = [], [], []
    compiled_loop.batch_chunk = timed
    try:
        for _ in range(reps):  # interleaved with the physics alone, so a drift hits both
            spent[0] = 0.0
            t = time.perf_counter()
            simulation.run_batch(traj, one, seeds, nthread=2)
            walls.append(time.perf_counter() - t)
            chunks.append(spent[0])
            physics.append(compiled_physics(res, one, 2))
    finally:
        compiled_loop.batch_chunk = real
    per = 1e6 / (lap * runs)
    total, chunk, phys = (statistics.median(v) * per for v in (walls, chunks, physics))
    print(f"\nbatch of {runs}, one lap, EKF, 2 threads, compiled: {total:.1f} us per control "
          f"step per robot (median of {reps})")
    print("| part | us per control step per robot | share |")
    print("| --- | --- | --- |")
    for name, v in (("physics: mj_step on each robot's MjData, numba's threads, the loop's "
                     "inputs", phys),
                    ("the stages: sensing, IMU, EKF, both laws, trace writes, checks",
                     chunk - phys),
                    ("the set-up: perturbed models, draws, MjData, trace, outside the chunks",
                     total - chunk)):
        print(f"| {name} | {v:.1f} | {100 * v / total:.0f}% |")


def compiled_physics(res, cfg, threads: int) -> float:
    """Seconds of the physics alone, as the compiled batch runs it: each robot's
    ``mj_step`` on its own MjData from the same start, with the loop's voltages and
    torques, the robots shared out over numba's threads; checked against the loop's final
    states."""
    import numba

    from ddmr_mj.model.perturbation import perturb_many
    from ddmr_mj.model.robot import RobotIndex
    from ddmr_mj.sim.plant import initial_qpos
    from ddmr_mj.sim.robots import Streams

    models = [r.model for r in perturb_many(res.factors, cfg.model)]
    idx, n = RobotIndex.from_model(models[0]), len(models)
    q0 = initial_qpos(np.array([m.qpos0 for m in models]), idx,
                      np.tile(res.trace.ref_pose[0, 0], (n, 1)))
    datas = []
    for i, m in enumerate(models):
        d = mujoco.MjData(m)
        d.qpos[:] = q0[i]
        mujoco.mj_forward(m, d)
        datas.append(d)
    addr = np.array([[m._address, d._address, d.ctrl.ctypes.data, d.qfrc_applied.ctypes.data]
                     for m, d in zip(models, datas, strict=True)], dtype=np.int64)
    torque = np.ascontiguousarray(Streams.draw(res.setup, cfg, res.seeds).torque)
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        t = time.perf_counter()
        _replay(addr, np.ascontiguousarray(res.trace.voltage), torque,
                np.asarray(idx.actuator, dtype=np.int64),
                np.asarray(idx.wheel_dofadr, dtype=np.int64), res.setup.per_ll,
                models[0].nu, models[0].nv)
        wall = time.perf_counter() - t
    finally:
        numba.set_num_threads(before)
    assert all(np.array_equal(d.qpos, res.trace.qpos[i, -1]) for i, d in enumerate(datas)), \
        "the replay is not the loop"
    return wall


def _replay_kernel():
    import numba

    from ddmr_mj.sim.loop_kernels import _doubles, _mj_step, _pointer

    @numba.njit(parallel=True)
    def replay(addr, volts, torque, act, dof, per, nu, nv):
        for i in numba.prange(addr.shape[0]):
            m, d = _pointer(addr[i, 0]), _pointer(addr[i, 1])
            ctrl = numba.carray(_doubles(addr[i, 2]), nu)
            qfrc = numba.carray(_doubles(addr[i, 3]), nv)
            for k in range(volts.shape[1]):
                for w in range(act.shape[0]):
                    ctrl[act[w]] = volts[i, k, w]
                for w in range(dof.shape[0]):
                    qfrc[dof[w]] = torque[i, k, w]
                for _ in range(per):
                    _mj_step(m, d)
    return replay


def _replay(*args):
    if not _REPLAY:
        _REPLAY.append(_replay_kernel())
    _REPLAY[0](*args)


_REPLAY = []


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--runs", type=int, default=64)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--compiled", action="store_true",
                   help="profile the compiled loop (the default runs the Python loop, whose "
                        "parts can be wrapped one by one)")
    args = p.parse_args()
    print(f"{platform.machine()}, {os.cpu_count()} cores, MuJoCo {mujoco.__version__}")
    if args.compiled:
        profile_compiled(eight(), RunConfig(estimator="ekf", perturb=True, seed=0,
                                            duration=args.duration), args.runs, args.reps)
        return 0
    os.environ["DDMR_MJ_COMPILED"] = "0"
    traj = eight()
    cfg = RunConfig(estimator="ekf", perturb=True, seed=0, duration=args.duration)
    steps = round(args.duration / cfg.high_level_period)
    profile("single run, eight, EKF, recording off",
            lambda: simulation.run(traj, cfg), steps, 1, args.reps)
    one = dataclasses.replace(cfg, duration=None)
    res = simulation.run_batch(traj, one, [0], nthread=2)
    lap = len(res.trace.t_hl) - 1
    profile(f"batch of {args.runs}, one lap, EKF, 2 threads",
            lambda: simulation.run_batch(traj, one, list(range(args.runs)), nthread=2),
            lap, args.runs, args.reps)
    return 0


if __name__ == "__main__":
    with profiler_off():  # bare MuJoCo as the loop runs it: no timers (plant.py)
        raise SystemExit(main())
