"""``trep-pin resolvers``: the registered resolvers."""

from __future__ import annotations

import argparse

from ..resolvers import available_resolvers, resolver_class


def add_subcommand(subparsers) -> None:
    """Add ``resolvers`` to an argparse sub-parsers object (``func=cmd_resolvers``)."""
    s = subparsers.add_parser("resolvers", help="list the registered resolvers")
    s.set_defaults(func=cmd_resolvers)


def cmd_resolvers(args: argparse.Namespace) -> int:
    for name in available_resolvers():
        doc = (resolver_class(name).__doc__ or "").strip().splitlines()[0]
        print(f"{name:<10} {doc}")
    return 0
