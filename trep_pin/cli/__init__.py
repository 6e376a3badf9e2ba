"""Command line: ``trep-pin run RECIPE... [--out DIR]`` and friends.

:mod:`~trep_pin.cli.main` holds the parser and :func:`main`; one module per
command (:mod:`~trep_pin.cli.run`, :mod:`~trep_pin.cli.check`,
:mod:`~trep_pin.cli.resolvers`, :mod:`~trep_pin.cli.compare`,
:mod:`~trep_pin.cli.view`), each with an
``add_subcommand(subparsers)``; ``singularities``, ``sweep`` and ``report``
add theirs from their own packages.

Exit statuses (every command):

===  ====================================================================
0    done (diverged runs included: a divergence is a result)
1    a run stopped by an error in the code (a resolver's bug, shown with
     its traceback; a solve() that returned no command, a one-line error):
     the run's files are written (a comparison's, a report's); or sweep
     points whose worker failed
2    bad input or a refused output folder (a recipe error, a folder
     trep-pin did not write, one being written by another process):
     nothing was run or written
3    an output could not be written (read-only or full disk, a path that
     is not a folder): the earlier folder is kept
130  stopped by SIGINT (Ctrl-C), 143 by SIGTERM, 129 by SIGHUP: what was
     recorded is written, marked ``interrupted``
===  ====================================================================
"""

from .main import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_WRITE_ERROR, build_parser, main

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_WRITE_ERROR", "build_parser", "main"]
