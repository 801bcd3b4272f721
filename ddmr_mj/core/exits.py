"""Exit codes and signals, shared by every command and experiment.

Every command's ``main`` runs its body through :func:`run_main`, which gives each outcome
one exit status and no traceback:

====  ==================================================================================
0     success
1     a simulation diverged (the message names the robot's seed and the simulated time)
2     bad input or an unusable environment: a bad option or input file, an unwritable
      output, a full disk, a run too large for this machine (the message names the path
      or the limit)
3     an internal error: a bug, reported with its traceback
4     ``calibrate --check`` or ``tyre --check``: the committed file differs from a fresh one
130   interrupted (SIGINT, Ctrl-C)
143   terminated (SIGTERM, as sent by ``kill``, ``timeout`` or a CI cancellation)
====  ==================================================================================

SIGTERM is turned into :class:`Terminated`, a ``KeyboardInterrupt``, so that every place
that stops cleanly on Ctrl-C (the loop keeps what was done; temporary files are removed)
does the same on SIGTERM. :func:`deferred` holds both signals while a set of outputs is
published, so that a signal never leaves half of it; a second signal inside it aborts at
once (the temporary files are still removed).

This module imports only the standard library, so that a command can install its handlers
before it imports NumPy and MuJoCo (a Ctrl-C during those imports is then one line too).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterator

OK = 0
DIVERGED = 1
USAGE = 2
INTERNAL = 3
#: ``calibrate --check`` or ``tyre --check``: a fresh file differs from the committed one.
STALE = 4
INTERRUPTED = 130
TERMINATED = 143

HELP = """exit status:
  0    success
  1    a simulation diverged (the message names the seed and the simulated time)
  2    bad input or unusable environment: bad option or file, unwritable output, full
       disk, a run too large for this machine (the message names the path or limit)
  3    internal error (a bug; the traceback is printed)
  4    calibrate --check, tyre --check: the committed file differs from a fresh one
  130  interrupted (Ctrl-C)       143  terminated (SIGTERM)"""


class UsageError(Exception):
    """Bad input or an unusable environment; printed on one line, exit status 2."""


class PluginError(UsageError):
    """A user's plugin (estimator or controller) raised, or returned what the loop cannot
    use: the user's to fix, so one line naming the plugin, its class, the call and the
    plugin's own line, and exit status 2."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that both stop the same way."""


def one_line(message: object) -> str:
    return " ".join(str(message).split())


_NOTED: set[str] = set()


def note_once(line: str) -> None:
    """Print ``line`` to stderr the first time this process asks (a study loads and
    designs its robot once per robot: its notes are said once)."""
    if line not in _NOTED:
        _NOTED.add(line)
        print(line, file=sys.stderr)


def fail(message: object) -> int:
    """Print ``error: message`` on one line to stderr; returns exit status 2."""
    print(f"error: {one_line(message)}", file=sys.stderr)
    return USAGE


def interrupt_code(exc: BaseException) -> int:
    return TERMINATED if isinstance(exc, Terminated) else INTERRUPTED


def interrupt_word(exc: BaseException) -> str:
    return "terminated" if isinstance(exc, Terminated) else "interrupted"


_state = {"deferring": 0, "pending": None}


def _on_signal(signum: int, _frame) -> None:
    if _state["deferring"] and _state["pending"] is None:
        _state["pending"] = signum  # honoured when the deferred block ends
        return
    _state["pending"] = None
    if signum == signal.SIGTERM:
        raise Terminated()
    raise KeyboardInterrupt()


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends, then raise the first one held.

    The held signal is raised with ``held = True``: the block completed. A second signal
    during the block raises at once (without ``held``): a user who presses Ctrl-C twice is
    not kept waiting.
    """
    _state["deferring"] += 1
    try:
        yield
    finally:
        _state["deferring"] -= 1
    pending = _state["pending"]
    if pending is not None and not _state["deferring"]:
        _state["pending"] = None
        exc = Terminated() if pending == signal.SIGTERM else KeyboardInterrupt()
        exc.held = True  # the block completed before it was raised
        raise exc


#: The address space the commands need: their libraries (OpenBLAS's per-thread buffers,
#: MuJoCo, Arrow under Rerun) map about 2.5 GiB as they load. Measured on 2 cores: a run
#: works under ``ulimit -v`` of 2.5 GiB and more, and below it fails some way or other (a
#: segmentation fault at 0.5 GiB, an OpenBLAS abort at 0.9, an ImportError at 1.5 and 2.0).
MIN_ADDRESS_SPACE = 3 * 2**30


def check_address_space() -> None:
    """Exit 2 with one line, before any heavy library loads, if the process may map less
    than :data:`MIN_ADDRESS_SPACE` (``ulimit -v``)."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY and soft < MIN_ADDRESS_SPACE:
        os.write(2, (f"error: the address-space limit (ulimit -v) is {soft / 2**30:.2f} GiB; "
                     f"ddmr_mj needs {MIN_ADDRESS_SPACE / 2**30:.0f} GiB (its libraries map "
                     f"about 2.5 GiB as they load): raise it, for example ulimit -v "
                     f"unlimited\n").encode())
        raise SystemExit(USAGE)


def quit_on_signal_while_starting() -> dict:
    """For a ``__main__`` module, before its heavy imports: SIGINT or SIGTERM during them
    prints one line and exits 130 (143) instead of a 40-line import traceback. Returns the
    handlers it replaced (for :func:`restore_handlers`).

    :func:`run_main` replaces these handlers with its own once the command starts.
    """

    def handler(signum: int, _frame) -> None:
        os.write(2, b"error: interrupted while starting; nothing was done\n")
        os._exit(TERMINATED if signum == signal.SIGTERM else INTERRUPTED)

    check_address_space()
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}


def restore_handlers(previous: dict) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def run_main(body: Callable[[], int | None]) -> int:
    """Run a command's body with the signal handlers installed; map outcomes to exit codes.

    ``body`` returns its own exit status (or None for 0). Exceptions that escape it are
    mapped: UsageError and OSError to 2 (one line), interrupts to 130 and
    143 (one line), a closed stdout (``| head``) to 0, anything else to 3 with its
    traceback.
    """
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {}
    if main_thread:
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, _on_signal)
    try:
        code = body()
        sys.stdout.flush()
        return OK if code is None else int(code)
    except UsageError as exc:
        return fail(exc)
    except BrokenPipeError:
        # The reader of stdout went away (``| head``): what it wanted it has; the outputs
        # were written before the table was printed.
        _silence_stdout()
        return OK
    except KeyboardInterrupt as exc:
        print(f"error: {interrupt_word(exc)}; no file was left half-written",
              file=sys.stderr)
        return interrupt_code(exc)
    except MemoryError:
        return fail("out of memory; shorten the run or use fewer robots")
    except ImportError as exc:
        if "failed to map" not in str(exc) and "allocate memory" not in str(exc):
            raise
        return fail(f"out of memory while loading a library ({exc}); is the address space "
                    "limited (ulimit -v)?")
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        return fail(f"{where}{exc.strerror or exc}")
    except SystemExit as exc:  # argparse's --help and --version
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else USAGE)
    except Exception:
        traceback.print_exc()
        print("internal error: this is a bug in ddmr_mj; please report it with the "
              "traceback above", file=sys.stderr)
        return INTERNAL
    finally:
        _state["deferring"], _state["pending"] = 0, None
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's exit flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
