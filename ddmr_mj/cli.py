"""The console script ``ddmr-mj``: one command with subcommands.

    ddmr-mj run SCENARIO [options]        one closed-loop run       (python -m ddmr_mj.run)
    ddmr-mj montecarlo SCENARIO --runs N  a Monte Carlo study       (python -m ddmr_mj.montecarlo)
    ddmr-mj calibrate [--model PATH]      identify a robot          (python -m ddmr_mj.calibrate)
    ddmr-mj reproduce [--out DIR]         the paper's Figs. 9-19    (python -m ddmr_mj.reproduce)
    ddmr-mj tyre [--model PATH]           the explicit-tyre MJCF    (python -m ddmr_mj.tyre)
    ddmr-mj estimators                    the registered estimators, one line each
    ddmr-mj controllers                   the registered high- and low-level controllers
    ddmr-mj robots                        the shipped robots
    ddmr-mj examples                      the shipped examples and where they are

``ddmr-mj SUBCOMMAND --help`` gives each one's options.
"""

from __future__ import annotations

import importlib
import sys

from ddmr_mj.core import exits

SUBCOMMANDS = {
    "run": ("ddmr_mj.run", "one scenario on one robot: tracking, estimation, a recording"),
    "montecarlo": ("ddmr_mj.study.montecarlo", "a study over seeded perturbed robots"),
    "calibrate": ("ddmr_mj.study.calibrate", "identify a robot's effective track and slip"),
    "reproduce": ("ddmr_mj.study.reproduce", "the paper's uncertainty study, Figs. 9-19"),
    "tyre": ("ddmr_mj.model.tyre", "write a robot's MJCF on the explicit tyre (no hopping)"),
    "estimators": (None, "list the estimators (--plugin MODULE: with a plugin's)"),
    "controllers": (None, "list the high- and low-level controllers"),
    "robots": (None, "list the shipped robots"),
    "examples": (None, "list the shipped examples (a config, plugins, a notebook, robots) "
                       "and their paths"),
}


#: One line on each shipped robot (``ddmr-mj robots``).
SHIPPED_NOTES = {
    "hbe_robocar": "the HBE-RoboCar, a 1.4 kg four-wheel skid-steer, on the explicit tyre",
    "husky": "a Clearpath Husky A200-class four-wheel skid-steer, on the explicit tyre",
    "ddmr_caster": "a two-wheel differential drive with a caster (TurtleBot3 "
                   "Burger-shaped), on the explicit tyre",
    "hbe_robocar_contact": "the HBE-RoboCar on MuJoCo's contact (the hand-written MJCF)",
    "husky_contact": "the Husky-class robot on MuJoCo's contact (the adapted source)",
    "ddmr_caster_contact": "the two-wheel robot on MuJoCo's contact (the adapted source)"}


def usage() -> str:
    width = max(len(k) for k in SUBCOMMANDS)
    rows = "\n".join(f"  {k:<{width}}  {v[1]}" for k, v in SUBCOMMANDS.items())
    return (f"usage: ddmr-mj [--version] SUBCOMMAND [options]\n\nsubcommands:\n{rows}\n\n"
            f"ddmr-mj SUBCOMMAND --help gives its options.\n\n{exits.HELP}")


def main(argv: list[str] | None = None) -> int:
    # Ctrl-C or SIGTERM while the subcommand's modules import: one line, not a traceback
    # (the subcommand's own handlers replace these once it starts; they are put back after).
    previous = exits.quit_on_signal_while_starting()
    try:
        return _main(argv)
    finally:
        exits.restore_handlers(previous)


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help", "--version"):
        return exits.run_main(lambda: _own_option(argv))
    if argv[0] not in SUBCOMMANDS:
        print(f"error: unknown subcommand {argv[0]!r}; choose from "
              f"{', '.join(SUBCOMMANDS)} (ddmr-mj --help)", file=sys.stderr)
        return exits.USAGE
    if SUBCOMMANDS[argv[0]][0] is None:
        return exits.run_main(lambda: _listing(argv[0], argv[1:]))
    module = importlib.import_module(SUBCOMMANDS[argv[0]][0])
    return module.main(argv[1:])


def _listing(what: str, argv: list[str]) -> int:
    """``ddmr-mj estimators|controllers|robots``: each name with one line."""
    from ddmr_mj.core.options import OneLineParser
    from ddmr_mj.core.registry import load_plugins

    p = OneLineParser(prog=f"ddmr-mj {what}", description=SUBCOMMANDS[what][1])
    if what not in ("robots", "examples"):
        p.add_argument("--plugin", metavar="MODULE", action="append", default=[],
                       help="import this module or .py file first (its registrations too)")
    args = p.parse_args(argv)
    load_plugins(getattr(args, "plugin", []))
    if what == "robots":
        from ddmr_mj.model.robot import DEFAULT_MODEL, SHIPPED

        rows = [(n, SHIPPED_NOTES[n] + (" (the default)" if n == DEFAULT_MODEL else ""))
                for n in SHIPPED]
        groups = [("robots (--model NAME, or the path of your own MJCF)", rows)]
    elif what == "examples":
        from ddmr_mj.core.resources import EXAMPLES, example

        rows = [(n, f"{d}\n    {example(n)}") for n, d in EXAMPLES.items()]
        groups = [("examples (from Python: ddmr_mj.example(NAME) gives the path)", rows)]
    else:
        from ddmr_mj.control.controllers import HIGH_LEVEL, LOW_LEVEL
        from ddmr_mj.estimation import ESTIMATORS

        regs = ([("estimators (--estimator NAME)", ESTIMATORS)] if what == "estimators" else
                [("high-level controllers (--controller NAME)", HIGH_LEVEL),
                 ("low-level controllers (--low-level NAME)", LOW_LEVEL)])
        groups = [(title, [(n, reg[n].description) for n in reg.names()])
                  for title, reg in regs]
    for title, rows in groups:
        width = max(len(n) for n, _ in rows)
        print(f"{title}:\n" + "\n".join(f"  {n:<{width}}  {d}" for n, d in rows))
    return exits.OK


def _own_option(argv: list[str]) -> int:
    """``ddmr-mj``, ``--help`` or ``--version`` (under run_main: ``| head`` exits 0)."""
    if argv and argv[0] == "--version":
        from ddmr_mj import __version__

        print(f"ddmr_mj {__version__}")
        return exits.OK
    print(usage())
    return exits.OK if argv else exits.USAGE


if __name__ == "__main__":
    sys.exit(main())
