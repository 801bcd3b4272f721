"""Chunked studies: local and Dask give the same bytes; an interrupted study resumes."""

import json
from pathlib import Path

import pytest

from ddmr_mj.core import exits
from ddmr_mj.study import executors as engines
from ddmr_mj.study import montecarlo

ARGS = ["eight", "--runs", "7", "--duration", "2", "--quiet", "--estimators", "ekf,odometry"]


def _files(out: Path) -> dict[str, bytes]:
    return {n: (out / n).read_bytes() for n in ("runs.csv", "summary.json")}


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The study run the default way: every robot of an estimator in one batch."""
    out = tmp_path_factory.mktemp("whole") / "mc"
    assert montecarlo.main([*ARGS, "--out", str(out)]) == exits.OK
    return _files(out)


def test_chunks_on_dask_give_the_bytes_of_one_local_batch(tmp_path, whole):
    pytest.importorskip("dask.distributed")
    out = tmp_path / "mc"
    assert montecarlo.main([*ARGS, "--out", str(out), "--engine", "dask", "--workers", "2",
                            "--chunk", "3"]) == exits.OK
    assert _files(out) == whole
    timing = json.loads((out / "timing.json").read_text())
    assert timing["engine"] == "dask" and timing["chunk"] == 3
    assert not (tmp_path / "mc.chunks").exists()  # removed once the set is whole


def test_a_worker_killed_mid_chunk_is_replaced_and_the_bytes_do_not_change(
        tmp_path, monkeypatch, whole):
    """The worker running ekf's second chunk dies (SIGKILL, from inside the chunk, so not
    a race); Dask reschedules the chunk on a live worker and the study is unchanged."""
    pytest.importorskip("dask.distributed")
    attempts = tmp_path / "attempts"
    attempts.mkdir()
    real = engines.run_chunk

    def dies_once(*task):  # pickled by value into the workers (a closure)
        import os
        import signal

        if task[2].estimator == "ekf" and task[3] == [3, 4, 5]:
            mark = attempts / f"{len(list(attempts.iterdir()))}-{os.getpid()}"
            mark.touch()
            if mark.name.startswith("0-"):
                os.kill(os.getpid(), signal.SIGKILL)
        return real(*task)

    monkeypatch.setattr(engines, "run_chunk", dies_once)
    out = tmp_path / "mc"
    assert montecarlo.main([*ARGS, "--out", str(out), "--engine", "dask", "--workers", "2",
                            "--chunk", "3"]) == exits.OK
    tries = sorted(p.name for p in attempts.iterdir())
    assert len(tries) == 2 and tries[0].startswith("0-")  # killed once, run once more
    assert tries[0].split("-")[1] != tries[1].split("-")[1]  # by another worker process
    assert _files(out) == whole


def test_a_chunk_whose_workers_always_die_is_one_line_and_exit_2(tmp_path, monkeypatch,
                                                                 capsys):
    pytest.importorskip("dask.distributed")
    real = engines.run_chunk

    def always_dies(*task):
        import os
        import signal

        if task[3] == [3, 4, 5]:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(*task)

    monkeypatch.setattr(engines, "run_chunk", always_dies)
    out = tmp_path / "mc"
    capsys.readouterr()
    import dask

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):  # 1 death, not 4
        code = montecarlo.main([*ARGS, "--out", str(out), "--engine", "dask", "--workers",
                                "2", "--chunk", "3", "--estimators", "odometry"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == exits.USAGE
    assert err[-1].startswith("error: the Dask workers died each time they ran a chunk (")
    assert "Traceback" not in "\n".join(err) and not out.exists()


def test_an_interrupted_chunked_study_resumes_with_the_same_bytes(tmp_path, monkeypatch,
                                                                  whole, capsys):
    out = tmp_path / "mc"
    real, calls = engines.run_chunk, []

    def first_only(*task):
        calls.append(task[3])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*task)

    monkeypatch.setattr(engines, "run_chunk", first_only)
    assert montecarlo.main([*ARGS, "--out", str(out), "--chunk", "3"]) == exits.INTERRUPTED
    assert not out.exists()
    stored = sorted(p.name for p in (tmp_path / "mc.chunks").iterdir())
    assert stored == ["ekf-0-2.json", "ekf-0-2.npz", "manifest.json"]
    calls.clear()
    monkeypatch.setattr(engines, "run_chunk", lambda *t: calls.append(t[3]) or real(*t))
    capsys.readouterr()
    assert montecarlo.main([*ARGS, "--out", str(out), "--chunk", "3", "--resume"]) == \
        exits.OK
    assert calls == [[3, 4, 5], [6], [0, 1, 2], [3, 4, 5], [6]]  # ekf's first is loaded
    assert _files(out) == whole


def test_a_study_with_unfinished_chunks_refuses_to_start_over_or_to_resume_changed(
        tmp_path, monkeypatch, capsys):
    out = tmp_path / "mc"
    real = engines.run_chunk
    n = []

    def stop_second(*task):
        n.append(1)
        if len(n) == 2:
            raise KeyboardInterrupt
        return real(*task)

    monkeypatch.setattr(engines, "run_chunk", stop_second)
    montecarlo.main([*ARGS, "--out", str(out), "--chunk", "3"])
    capsys.readouterr()
    assert montecarlo.main([*ARGS, "--out", str(out), "--chunk", "3"]) == exits.USAGE
    assert "--resume to finish it" in capsys.readouterr().err
    changed = [*ARGS[:4], "3", *ARGS[5:]]  # --duration 3, not 2
    assert montecarlo.main([*changed, "--out", str(out), "--chunk", "3", "--resume"]) == \
        exits.USAGE
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: cannot resume from") and "config_sha256" in err
    assert len(err.splitlines()) == 1
    assert montecarlo.main([*ARGS, "--out", str(out), "--chunk", "2", "--resume"]) == \
        exits.USAGE
    assert "chunk" in capsys.readouterr().err
    # Another MuJoCo (or numpy, ...) computes other bits: its chunks are not this study's.
    import ddmr_mj.core.provenance

    real_env = ddmr_mj.core.provenance.environment
    monkeypatch.setattr(ddmr_mj.core.provenance, "environment",
                        lambda: {**real_env(), "mujoco": "0.0.0"})
    assert montecarlo.main([*ARGS, "--out", str(out), "--chunk", "3", "--resume"]) == \
        exits.USAGE
    err = capsys.readouterr().err
    assert "environment" in err and len(err.strip().splitlines()) == 1


def test_a_scheduler_without_dask_is_refused(tmp_path, capsys):
    assert montecarlo.main([*ARGS, "--out", str(tmp_path / "mc"), "--scheduler",
                            "tcp://127.0.0.1:1"]) == exits.USAGE
    assert "--scheduler is for --engine dask" in capsys.readouterr().err


def test_a_batchs_progress_is_in_simulated_seconds():
    """``run_robots``'s ``step(done)`` for a batch: the simulated seconds (control steps
    times the control period, not the low-level one), ending at the duration."""
    from ddmr_mj.control.trajectories import BUILTIN
    from ddmr_mj.sim.config import RunConfig
    from ddmr_mj.study.executors import run_robots

    seen = []
    cfg = RunConfig(estimator="odometry", perturb=True, duration=2.0)
    run_robots(BUILTIN["eight"](), cfg, [0, 1], step=seen.append)
    assert seen == pytest.approx([0.0, 1.0, 2.0], abs=1e-12)
