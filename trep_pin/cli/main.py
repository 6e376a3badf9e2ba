"""The ``trep-pin`` command: its parser, :func:`main`, the warning format and the pipe guard."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings

from .. import report, singularities, sweep
from ..exceptions import TrepPinError
from ..folders import WriteError
from ..signals import exit_status, last_signal, signal_name, stop_signals
from . import check, compare, preview, resolvers, run, view

EXIT_FAILED = 1  # a run stopped by an error in the code (files written); sweep points that failed
EXIT_BAD_INPUT = 2  # bad input, or a refused output folder: nothing done
EXIT_WRITE_ERROR = 3  # an output could not be written


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; each sets ``func``, the command to call with the arguments."""
    p = argparse.ArgumentParser(
        prog="trep-pin",
        description="Redundant manipulators on compliant bases: run vibration-suppression recipes.",
        epilog="A recipe whose resolver is a Python file (file.py:Class) or a module runs that "
        "code: run, compare and sweep import it; check and singularities read the file without "
        "running it.",
    )
    p.add_argument(
        "--version", action=_Version, nargs=0, help="show program's version number and exit"
    )
    sub = p.add_subparsers(dest="command", required=True)
    run.add_subcommand(sub)
    check.add_subcommand(sub)
    preview.add_subcommand(sub)
    resolvers.add_subcommand(sub)
    singularities.add_subcommand(sub)
    compare.add_subcommand(sub)
    sweep.add_subcommand(sub)
    report.add_subcommand(sub)
    view.add_subcommand(sub)
    return p


class _Version(argparse.Action):
    """``--version``: the installed version, read when asked for (its metadata is slow)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        print(f"trep-pin {__version__}")
        parser.exit()


class _CommandWarnings:
    """``warnings.formatwarning`` of one command: a warning as one line,
    ``trep-pin: warning: <message>`` (no source line), and each message once.

    Python shows a warning once per place it is raised from; a command that
    meets the same condition in several places (a recipe checked, then run;
    the points of a sweep and their workers) shows it once.
    """

    def __init__(self):
        self.shown: set[str] = set()

    def __call__(self, message, category, filename, lineno, line=None) -> str:
        text = " ".join(str(message).split())
        if text in self.shown:
            return ""
        self.shown.add(text)
        return f"trep-pin: warning: {text}\n"


class _PipeGuard:
    """A text stream that drops what is written once it cannot be written.

    ``trep-pin run ... | head`` closes the pipe early: the runs go on and
    their folders are written; what they would print is dropped (the file
    descriptor is pointed at ``os.devnull``) instead of a ``BrokenPipeError``.
    The same for other errors of the stream (a terminal that went away).
    """

    def __init__(self, stream):
        self._stream = stream
        self.closed_early = False

    def write(self, text: str) -> int:
        if not self.closed_early:
            try:
                return self._stream.write(text)
            except OSError:
                self._drop()
        return len(text)

    def flush(self) -> None:
        if not self.closed_early:
            try:
                self._stream.flush()
            except OSError:
                self._drop()

    def _drop(self) -> None:
        self.closed_early = True
        try:  # what is left in the stream's buffer is flushed there at exit
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _swallowed(status: int) -> int:
    """The exit status of a command that ended well though a stop signal came: one raised
    where Python drops what is raised (a garbage collector's callback, in a figure's
    drawing) ran the command to its end; it says so and exits as stopped by it."""
    signum = last_signal()
    if status != 0 or signum is None:
        return status
    print(
        f"trep-pin: {signal_name(signum)} came where it could not stop the command, which "
        "ran to its end: its files are complete",
        file=sys.stderr,
    )
    return exit_status(signum)


def main(argv: list[str] | None = None) -> int:
    """The ``trep-pin`` command; returns its exit status (see :mod:`trep_pin.cli`)."""
    formatwarning, warnings.formatwarning = warnings.formatwarning, _CommandWarnings()
    stdout, stderr = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _PipeGuard(stdout), _PipeGuard(stderr)
    try:
        with stop_signals():  # SIGTERM and SIGHUP stop a run as Ctrl-C does
            args = build_parser().parse_args(argv)
            status = args.func(args)
        return _swallowed(status)
    except WriteError as exc:
        print(f"trep-pin: error: {exc}", file=sys.stderr)
        return EXIT_WRITE_ERROR
    except TrepPinError as exc:
        print(f"trep-pin: error: {exc}", file=sys.stderr)
        for note in getattr(exc, "__notes__", ()):
            print(note, file=sys.stderr)
        # raised in a run (what it returned was not a command, say): its files are written
        return EXIT_FAILED if getattr(exc, "trajectory", None) is not None else EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        how = "interrupted" if signum == signal.SIGINT else f"stopped by {signal_name(signum)}"
        print(f"trep-pin: {how}", file=sys.stderr)
        return exit_status(signum)
    finally:
        sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
        sys.stdout, sys.stderr = stdout, stderr
        warnings.formatwarning = formatwarning
