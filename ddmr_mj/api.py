"""The Python API in one place, for a script or a notebook: ``import ddmr_mj as dm``.

>>> import ddmr_mj as dm
>>> res = dm.run("eight", estimator="ukf", perturb=True, seed=3)
>>> res.metrics["rms_position_error_m"]          # the run's figures, as floats
>>> fig = res.plot()                             # paths and errors, labelled axes
>>> batch = dm.run_batch("flower", seeds=range(16), perturb=True)
>>> batch.metrics["rms_position_error_m"]        # one value per robot
>>> cfg = dm.read_config(dm.example("run.toml"))  # a TOML file's settings

A scenario is a built-in name (``square``, ``eight``, ``flower``) or any
:class:`~ddmr_mj.control.trajectories.Trajectory`; settings are
:class:`~ddmr_mj.sim.config.RunConfig` fields, given as keywords or as a ``config``.
``res.trace`` holds every recorded array (:class:`~ddmr_mj.core.trace.Trace`, leading axis
the robots, one for a single run).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import warnings

import numpy as np

from ddmr_mj.control.trajectories import BUILTIN, Trajectory, builtin
from ddmr_mj.core.trace import Trace
from ddmr_mj.estimation import ESTIMATORS
from ddmr_mj.sim.config import RunConfig
from ddmr_mj.sim.size import past_the_end
from ddmr_mj.study.metrics import tracking_metrics


@dataclasses.dataclass
class Result:
    """A run's (or a batch's) trace, configuration and figures.

    Attributes
    ----------
    trace : Trace
        Every recorded array, leading axis the robots (one for a single run).
    config : RunConfig
        The run's configuration, ``settings`` applied.
    seeds : list of int
        Each robot's seed, in the order of the trace's robot axis.
    single : bool
        True for `run` (figures are floats), False for `run_batch` (arrays).
    """

    trace: Trace
    config: RunConfig
    seeds: list[int]
    single: bool

    @functools.cached_property
    def metrics(self) -> dict:
        """The run's figures.

        The tracking and estimation errors (`ddmr_mj.study.metrics.tracking_metrics`) and,
        for a filter with a covariance, its consistency (`ddmr_mj.study.consistency`: each
        average NEES and NIS and ``overconfident``).

        Returns
        -------
        dict
            Name to value: a float for a single run, an array over the robots for a batch.
        """
        from ddmr_mj.study import consistency

        m = tracking_metrics(self.trace)
        if ESTIMATORS[self.config.estimator].capabilities.get("nees"):
            m.update(consistency.per_robot(self.trace))
        return {k: float(v[0]) for k, v in m.items()} if self.single else m

    def plot(self, robot: int = 0):
        """Plot one robot: its paths, and its errors against time.

        Parameters
        ----------
        robot : int
            The robot's index on the trace's robot axis (0 for a single run).

        Returns
        -------
        matplotlib.figure.Figure
            Two panels: the desired, true and estimated paths (x and y in m), and the
            tracking and estimation position errors (cm) against time (s).
        """
        from ddmr_mj.outputs import plotting

        tr = self.trace
        fig, (ax, ax2) = plotting.figure(1, 2, figsize=(10, 4))
        ax.plot(tr.ref_pose[robot, :, 0], tr.ref_pose[robot, :, 1], "--",
                color=plotting.COLORS["desired"],
                label="desired")
        ax.plot(tr.true_pose[robot, :, 0], tr.true_pose[robot, :, 1],
                color=plotting.COLORS["true"], label="true")
        ax.plot(tr.est_pose[robot, :, 0], tr.est_pose[robot, :, 1],
                color=plotting.COLORS["estimated"], label=f"estimated ({self.config.estimator})")
        ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
               title=f"seed {self.seeds[robot]}: paths")
        ax.legend(loc="best", fontsize=8)
        track = np.hypot(*(tr.true_pose[robot, :, :2] - tr.ref_pose[robot, :, :2]).T)
        est = np.hypot(*(tr.est_pose[robot, :, :2] - tr.true_pose[robot, :, :2]).T)
        ax2.plot(tr.t_hl, 100 * track, color=plotting.COLORS["true"],
                 label="tracking |true - desired|")
        ax2.plot(tr.t_hl, 100 * est, color=plotting.COLORS["estimated"],
                 label="estimation |estimated - true|")
        ax2.set(xlabel="time (s)", ylabel="position error (cm)", title="errors")
        ax2.legend(loc="best", fontsize=8)
        return fig


def _trajectory(scenario, laps: int, speed: float | None = None) -> Trajectory:
    if isinstance(scenario, str):
        if scenario not in BUILTIN:
            raise ValueError(f"unknown scenario {scenario!r}; choose from "
                             f"{', '.join(BUILTIN)}, or pass a Trajectory")
        return builtin(scenario, laps, speed)
    if not isinstance(scenario, Trajectory):
        raise TypeError("scenario must be a name or a Trajectory (name, duration, sample)")
    return scenario


#: Command-line options a user may pass as keywords, with the RunConfig field to use.
_OPTION_FIELDS = {
    "imu": "sensors=SensorConfig.profile('ideal') (ddmr_mj.sensing.sensors)",
    "uncertainty": "ranges=PerturbationRanges.ground() (ddmr_mj.model.perturbation)"}


def _config(traj: Trajectory, config: RunConfig | None, settings: dict) -> RunConfig:
    fields = {f.name for f in dataclasses.fields(RunConfig)}
    for name in settings:
        if name not in fields:
            hint = _OPTION_FIELDS.get(name) or ", ".join(
                difflib.get_close_matches(name, sorted(fields), n=2)) or None
            raise TypeError(f"unknown setting {name!r}: the keywords are RunConfig's fields"
                            + (f"; did you mean {hint}?" if hint else
                               f" ({', '.join(sorted(fields))})"))
    cfg = dataclasses.replace(config or RunConfig(), **settings)
    line = past_the_end(traj, cfg)
    if line:
        warnings.warn(line.removeprefix("warning: "), stacklevel=3)
    return cfg


def run(scenario="eight", config: RunConfig | None = None, *, laps: int = 1,
        speed: float | None = None, **settings) -> Result:
    """One closed-loop run of one robot.

    Parameters
    ----------
    scenario : str or Trajectory
        A built-in path (``"square"``, ``"eight"``, ``"flower"``) or any
        `Trajectory`.
    config : RunConfig, optional
        The run's settings; None for the defaults.
    laps : int
        Laps of a built-in path.
    speed : float, optional
        A built-in path's cruise speed (m/s); None for its own.
    **settings
        `RunConfig` fields over ``config`` (``estimator``,
        ``seed``, ``perturb``, ``model``, ``duration``, ...). A duration past the path's
        end is warned of (the robot stands at the goal for the rest).

    Returns
    -------
    Result
        The run's trace, configuration and figures (floats).
    """
    from ddmr_mj.sim import simulation

    traj = _trajectory(scenario, laps, speed)
    cfg = _config(traj, config, settings)
    res = simulation.run(traj, cfg)
    return Result(res.trace, cfg, [cfg.seed], True)


def run_batch(scenario="eight", seeds=range(8), config: RunConfig | None = None, *,
              laps: int = 1, speed: float | None = None, **settings) -> Result:
    """Many robots at once, each the single run of its own seed, bit for bit.

    Parameters
    ----------
    scenario : str or Trajectory
        As for `run`.
    seeds : iterable of int
        One robot per seed; robot ``i`` is ``run(..., seed=seeds[i])``.
    config : RunConfig, optional
        The runs' settings; None for the defaults.
    laps : int
        Laps of a built-in path.
    speed : float, optional
        A built-in path's cruise speed (m/s); None for its own.
    **settings
        `RunConfig` fields over ``config``.

    Returns
    -------
    Result
        The batch's trace (robot axis in the order of ``seeds``) and figures (arrays).
    """
    from ddmr_mj.sim import simulation

    traj = _trajectory(scenario, laps, speed)
    cfg = _config(traj, config, settings)
    seeds = [int(s) for s in seeds]
    return Result(simulation.run_batch(traj, cfg, seeds).trace, cfg, seeds, False)


def example(name: str):
    """Find a shipped example's file from any working directory.

    Parameters
    ----------
    name : str
        ``run.toml`` (every setting of a run), ``complementary_filter.py``,
        ``pure_pursuit.py``, ``quickstart.py``, ``robots`` or a file under it (for example
        ``robots/turtlebot3_burger/turtlebot3_burger.urdf``); ``ddmr-mj examples`` lists
        them.

    Returns
    -------
    pathlib.Path
        The file in the source checkout when run from one, else in the installed package.
    """
    from ddmr_mj.core.resources import example as shipped

    return shipped(name)


def read_config(path, base: RunConfig | None = None) -> RunConfig:
    """Read the settings of a TOML config file (the format of ``example("run.toml")``).

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file; any key left out keeps its value in ``base``.
    base : RunConfig, optional
        The settings the file's values replace (default: ``RunConfig()``).

    Returns
    -------
    RunConfig
        ``base`` with the file's values; a bad file raises ``UsageError`` naming the key.
    """
    from ddmr_mj.sim.config import from_toml

    return from_toml(path, RunConfig() if base is None else base)


__all__ = ["Result", "RunConfig", "example", "read_config", "run", "run_batch"]
