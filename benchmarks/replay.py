"""The strictest baseline: the closed loop against a bare ``mj_step`` replay of the very
voltages and disturbance torques it applied, same model, same ``nstep``, same start.

    python benchmarks/replay.py [--duration 120] [--reps 5] [--runs 64,256] [--batch-reps 5]
                                [--ukf] [--model NAME]

Single run (the eight, EKF, perturbed seed 0, three laps by default): the closed loop with
the recording off and with the ``.rrd`` written, both cold (the gain schedule computed, as
in a fresh process), and warm (a second run on the reference, its schedule remembered);
each against ``mj_step`` replaying its voltages and torques on a fresh ``MjData`` (the
replay ends at the loop's final pose, bit for bit: checked). Batched Monte Carlo
(``--runs`` robots, one lap, each size in turn): ``run_batch`` against ``Batch.step``
replaying every robot's inputs, every other pair's replay first, and with ``--ukf`` the
UKF's batch against the EKF's. Each batch size is also measured **in turns**: the loop and
the replay alternate every 50 control steps (``interleaved_batch``), so that both meet the
machine at the same moment; whole-run pairs, seconds apart, do not (on this 2-core machine
the speed changes by 20% within a minute). Two replays measured in turns are printed
beside them: their ratio, 1 if the turns favour neither, is the method's resolution.
Prints medians of ``--reps`` pairs in one process (``--batch-reps`` for the batches),
the ratios and the real-time factor, and exits 0.

"With the recording" writes the ``.rrd`` as ``run`` does (encoded in memory, written to a
file in a temporary directory when the output is closed), inside the timed section. Every
timed section starts after ``gc.collect()``: a full collection owed by the process's earlier
work (about 0.19 s here, over the 250 000 objects that numba, SciPy and Rerun leave) would
otherwise fall inside one member of a pair at random. The process's first run, which loads
the compiled loop from numba's cache, is timed apart and printed, not paired.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import inspect
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from ddmr_mj.control import highlevel
from ddmr_mj.control.trajectories import eight
from ddmr_mj.model.perturbation import perturb
from ddmr_mj.model.robot import DEFAULT_MODEL
from ddmr_mj.outputs import recording
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.plant import BatchPlant, SinglePlant, initial_qpos, profiler_off
from ddmr_mj.sim.simulation import closed_loop, run, run_batch

#: Control steps a turn: how often ``run_batch`` calls its progress callback.
TURN = inspect.signature(closed_loop).parameters["progress_every"].default


def replay_single(res) -> tuple[float, np.ndarray]:
    """Seconds of bare ``mj_step`` replaying ``res``'s inputs, and the final qpos."""
    model = res.model
    plant = SinglePlant(model)
    idx = plant.index
    tr, setup = res.trace, res.setup
    pose0 = tr.ref_pose[0, :1] + np.asarray(res.config.initial_offset)
    plant.set_qpos(initial_qpos(plant.qpos0, idx, pose0))
    data, per = plant.data, setup.per_ll
    volts = tr.voltage[0]
    torque = res_torque(res)
    act, dof = idx.actuator, idx.wheel_dofadr
    gc.collect()
    t0 = time.perf_counter()
    for k in range(len(volts)):
        data.ctrl[act] = volts[k]
        if torque is not None:
            data.qfrc_applied[dof] = torque[k]
        mujoco.mj_step(model, data, nstep=per)
    return time.perf_counter() - t0, data.qpos.copy()


def res_torque(res):
    from ddmr_mj.sim.robots import Streams

    streams = Streams.draw(res.setup, res.config, [res.config.seed])
    return streams.torque[0] if np.any(streams.torque) else None


class BatchReplay:
    """``Batch.step`` replaying every robot of ``res`` (a batch result), from its start."""

    def __init__(self, res, cfg, seeds, nthread):
        from ddmr_mj.sim.robots import Streams

        models = [perturb(f, cfg.model).model for f in res.factors]
        self.plant = plant = BatchPlant(models, nthread=nthread)
        idx = plant.index
        pose0 = np.tile(res.trace.ref_pose[0, 0], (len(seeds), 1))
        plant.set_qpos(initial_qpos(plant.qpos0, idx, pose0))
        self.torque = Streams.draw(res.setup, cfg, seeds).torque
        self.volts = res.trace.voltage
        self.per = res.setup.per_ll
        self.done = 0

    def steps(self, k1: int) -> float:
        """Seconds to replay control steps ``done`` to ``k1``."""
        plant, volts, torque, per = self.plant, self.volts, self.torque, self.per
        t0 = time.perf_counter()
        for k in range(self.done, k1):
            plant.set_wheel_ctrl([volts[:, k, w] for w in range(volts.shape[2])])
            plant.set_wheel_torque(torque[:, k])
            plant.step(per)
        self.done = k1
        return time.perf_counter() - t0


def replay_batch(res, cfg, seeds, nthread) -> float:
    replay = BatchReplay(res, cfg, seeds, nthread)
    gc.collect()
    return replay.steps(res.trace.voltage.shape[1])


def interleaved_batch(res, traj, cfg, seeds, nthread) -> tuple[float, float]:
    """The loop's and the replay's seconds, measured in turns of 50 control steps.

    ``run_batch`` runs with a progress callback (as ``montecarlo`` runs it); each call
    replays the control steps the loop has just made, on a replay plant set up before the
    run, so that both sides see the machine at the same moment to within about a tenth of
    a second. The loop's time is the run's wall time less the replay's: the callback's own
    cost and the set-up stay on the loop's side.
    """
    replay = BatchReplay(res, cfg, seeds, nthread)
    spent = [0.0]

    def turn(done, _trace):
        spent[0] += replay.steps(done)

    gc.collect()
    t0 = time.perf_counter()
    out = run_batch(traj, cfg, seeds, nthread, progress=turn)
    loop = time.perf_counter() - t0 - spent[0]
    rest = replay.steps(res.trace.voltage.shape[1])  # the steps after the last call
    assert np.array_equal(out.trace.voltage, res.trace.voltage), "not the same run"
    return loop, spent[0] + rest


def interleaved_replays(res, cfg, seeds, nthread) -> float:
    """Two replays of ``res`` in turns of 50 control steps: the first's seconds over the
    second's, the resolution of :func:`interleaved_batch` (1 if the turns favour neither)."""
    a, b = (BatchReplay(res, cfg, seeds, nthread) for _ in range(2))
    gc.collect()
    n = res.trace.voltage.shape[1]
    ta = tb = 0.0
    for k in range(TURN, n + TURN, TURN):
        ta += a.steps(min(k, n))
        tb += b.steps(min(k, n))
    return ta / tb


def timed(fn, *args):
    """``fn(*args)`` and its wall time, from a collected heap."""
    gc.collect()
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def run_recorded(traj, cfg, rrd: Path):
    """A run and its recording, written as ``python -m ddmr_mj.run`` writes it."""
    res = run(traj, cfg)
    out = recording.Output(rrd)
    recording.Recorder(out.rec, res.model, res.setup.params,
                       recording.metadata_for(res)).send(res.trace, 0, len(res.trace.t_hl) - 1)
    out.close()
    return res


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--runs", type=lambda t: [int(v) for v in t.split(",")], default=[64],
                   help="robots per batch, comma-separated (default 64)")
    p.add_argument("--batch-reps", type=int, default=5,
                   help="pairs per batch size (default 5)")
    p.add_argument("--ukf", action="store_true", help="time the UKF batch too")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--model", default=None,
                   help="the robot (default: the default robot, hbe_robocar, the explicit "
                        "tyre; hbe_robocar_contact: MuJoCo's contact)")
    args = p.parse_args()
    cfg = RunConfig(estimator="ekf", perturb=True, seed=0, duration=args.duration,
                    model=args.model)
    traj = eight(laps=3)
    t0 = time.perf_counter()
    run(traj, cfg)  # the process's first run: loads the compiled loop
    first = time.perf_counter() - t0
    loop, warm, loop_rrd, bare = [], [], [], []
    tmp = Path(tempfile.mkdtemp(prefix="ddmr_mj-bench-"))
    for _ in range(args.reps):
        highlevel._SCHEDULES.clear()  # a cold run, as a fresh process's first run is
        res, seconds = timed(run, traj, cfg)
        loop.append(seconds)
        warm.append(timed(run, traj, cfg)[1])  # warm: this reference's schedule remembered
        highlevel._SCHEDULES.clear()
        loop_rrd.append(timed(run_recorded, traj, cfg, tmp / "eight.rrd")[1])
        wall, qpos = replay_single(res)
        bare.append(wall)
    assert (tmp / "eight.rrd").stat().st_size > 1e6, "the recording was not written"
    shutil.rmtree(tmp)
    assert np.array_equal(qpos, res.trace.qpos[0, -1]), "the replay is not the loop"
    m_loop, m_warm, m_rrd, m_bare = (statistics.median(v)
                                     for v in (loop, warm, loop_rrd, bare))
    steps = round(args.duration / res.model.opt.timestep)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"MuJoCo {mujoco.__version__}; medians of {args.reps}; model "
          f"{args.model or DEFAULT_MODEL}")
    print(f"the process's first run (loading the compiled loop): {first:.2f} s, not paired")
    print(f"single run, eight x3, EKF, {args.duration:g} s simulated ({steps} physics steps):")
    def paired(times):
        """The median of the pairs' ratios (each run over the replay made beside it)."""
        return statistics.median(t / b for t, b in zip(times, bare, strict=True))

    print(f"  replay {m_bare:.3f} s ({1e6 * m_bare / steps:.1f} us/step), loop {m_loop:.3f} s "
          f"-> ratio {m_loop / m_bare:.2f} (recording off), {m_rrd / m_bare:.2f} (with the "
          f"recording encoded); real-time factor {args.duration / m_loop:.1f}")
    print(f"  medians of the {args.reps} pairs' ratios: {paired(loop):.2f} (recording off), "
          f"{paired(loop_rrd):.2f} (with the recording), {paired(warm):.2f} (warm); each "
          f"side's fastest of {args.reps} over the replay's fastest: "
          f"{min(loop) / min(bare):.2f}, {min(loop_rrd) / min(bare):.2f}, "
          f"{min(warm) / min(bare):.2f}")
    print(f"  a second run on the same reference in the process (gain schedule remembered): "
          f"{m_warm:.3f} s -> ratio {m_warm / m_bare:.2f}, real-time factor "
          f"{args.duration / m_warm:.1f}; the replay's own real-time factor "
          f"{args.duration / m_bare:.1f}")
    one = eight()
    bcfg = dataclasses.replace(cfg, duration=None)
    ucfg = dataclasses.replace(bcfg, estimator="ukf")
    for est in ("ekf", "ukf") if args.ukf else ("ekf",):  # not timed: the first batch of a
        run_batch(one, dataclasses.replace(bcfg, estimator=est, duration=0.1), [0, 1],
                  nthread=args.threads)  # process loads the compiled loop (or compiles it)
    for runs in args.runs:
        seeds = list(range(runs))
        batch, bare_b, ukf, prev = [], [], [], None
        for k in range(args.batch_reps):  # interleaved, so a drift hits all alike; every
            # other pair replays first (the previous pair's inputs: the same bits), so that
            # neither side always runs straight after the other
            if k % 2:
                bare_b.append(replay_batch(prev, bcfg, seeds, args.threads))
            bres, seconds = timed(run_batch, one, bcfg, seeds, args.threads)
            batch.append(seconds)
            if k % 2:
                assert np.array_equal(bres.trace.voltage, prev.trace.voltage), "not the same"
            else:
                bare_b.append(replay_batch(bres, bcfg, seeds, args.threads))
            prev = bres
            if args.ukf:
                ukf.append(timed(run_batch, one, ucfg, seeds, args.threads)[1])
        turns = [interleaved_batch(prev, one, bcfg, seeds, args.threads)
                 for _ in range(args.batch_reps)]
        pairs = [b / r for b, r in zip(batch, bare_b, strict=True)]
        mb, mbb = statistics.median(batch), statistics.median(bare_b)
        print(f"batched Monte Carlo, {runs} robots x one lap, EKF, {args.threads} threads:")
        print(f"  replay {mbb:.2f} s, run_batch {mb:.2f} s -> ratio {mb / mbb:.2f} (median of "
              f"the pairs {statistics.median(pairs):.2f}: "
              f"{', '.join(f'{r:.2f}' for r in pairs)}; the fastest over the fastest "
              f"{min(batch) / min(bare_b):.2f})")
        aa = [interleaved_replays(prev, bcfg, seeds, args.threads) for _ in range(3)]
        inter = [lo / re for lo, re in turns]
        lo_s, re_s = (statistics.median(v) for v in zip(*turns, strict=True))
        print(f"  in turns of {TURN} control steps: median ratio {statistics.median(inter):.2f} "
              f"({', '.join(f'{r:.2f}' for r in inter)}; loop {lo_s:.2f} s, replay "
              f"{re_s:.2f} s); two replays in turns: {', '.join(f'{r:.3f}' for r in aa)}")
        if args.ukf:
            mu = statistics.median(ukf)
            print(f"  the UKF batch {mu:.2f} s -> {mu / mb:.2f} times the EKF batch")
    return 0


if __name__ == "__main__":
    with profiler_off():  # bare MuJoCo as the loop runs it: no timers (plant.py)
        raise SystemExit(main())
