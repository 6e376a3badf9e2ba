r"""``package://`` URIs: find the folders of URDF packages (ROS and cmeel wheels).

URDFs name their meshes, and recipes may name their URDF, as
``package://<package>/<path>``.  :func:`resolve` turns such a URI into a file
path by looking for a folder ``<package>`` in the package roots, in order:

1. the folders of the environment variable ``TREP_PIN_PACKAGE_PATH``
   (``os.pathsep``-separated), for packages of your own;
2. the folders of ``ROS_PACKAGE_PATH`` (as ROS tools do: a folder is a root
   if it contains the package folder, or is the package folder itself);
3. the ``share`` folders of this Python environment: ``<prefix>/share`` and
   the ``cmeel.prefix/share`` of the installed wheels, where
   ``example-robot-data`` (``pip install 'trep-pin[robots]'``) puts
   ``example-robot-data/robots/<arm>_description/...``.

So the Franka Panda of example-robot-data is
``package://example-robot-data/robots/panda_description/urdf/panda.urdf``.
"""

from __future__ import annotations

import functools
import os
import sys
import sysconfig
from pathlib import Path, PurePath

from .exceptions import ModelError

__all__ = ["PREFIX", "package_roots", "resolve", "is_package_uri"]

PREFIX = "package://"


def _text(uri: str | PurePath) -> str:
    """A URI's text; a path whose text starts ``package:/`` is a ``package://`` URI that
    went through :mod:`pathlib`, which folds the double slash."""
    text = str(uri)
    if isinstance(uri, PurePath) and text.startswith("package:/") and not text.startswith(PREFIX):
        return PREFIX + text[len("package:/") :]
    return text


def is_package_uri(text: str | PurePath) -> bool:
    """Whether ``text`` is a ``package://`` URI (also as a ``Path``, see :func:`resolve`)."""
    return _text(text).startswith(PREFIX)


def package_roots() -> list[Path]:
    """The folders searched for packages, in order (existing folders only)."""
    env = tuple(os.environ.get(var, "") for var in ("TREP_PIN_PACKAGE_PATH", "ROS_PACKAGE_PATH"))
    return list(_roots(env))


@functools.lru_cache(maxsize=8)
def _roots(env: tuple[str, ...]) -> tuple[Path, ...]:
    """:func:`package_roots` for given values of the two variables (cached: a URDF's
    meshes ask once each)."""
    roots: list[Path] = []
    for value in env:
        roots += [Path(p) for p in value.split(os.pathsep) if p]
    prefixes = [sys.prefix, sys.base_prefix]
    for key in ("purelib", "platlib"):
        site = sysconfig.get_paths().get(key)
        if site:
            prefixes.append(os.path.join(site, "cmeel.prefix"))
    roots += [Path(p) / "share" for p in prefixes]
    seen, out = set(), []
    for r in roots:
        if r.is_dir() and r.resolve() not in seen:
            seen.add(r.resolve())
            out.append(r)
    return tuple(out)


def _package_dir(package: str) -> Path | None:
    for root in package_roots():
        if root.name == package:
            return root
        if (root / package).is_dir():
            return root / package
    return None


def resolve(uri: str | PurePath, what: str = "file") -> Path:
    """The file a ``package://<package>/<path>`` URI names.

    Args:
        uri: The URI (a plain path is returned unchanged, as a ``Path``).  A
            ``Path`` made from a URI is taken as that URI, although
            :mod:`pathlib` writes it ``package:/...``.
        what: What the file is, for the error message ("URDF", "mesh").

    Raises:
        ModelError: The package is not found in :func:`package_roots`, or
            the file is not in it; the message lists where it looked.
    """
    if not is_package_uri(uri):
        return Path(uri)
    uri = _text(uri)
    rest = uri[len(PREFIX) :]
    package, _, inner = rest.partition("/")
    folder = _package_dir(package)
    if folder is None:
        roots = [str(r) for r in package_roots()]
        hint = (
            " (install it with: pip install 'trep-pin[robots]')"
            if package == "example-robot-data"
            else " (add its parent folder to TREP_PIN_PACKAGE_PATH)"
        )
        raise ModelError(f"{uri}: package {package!r} not found{hint}; looked in {roots}")
    path = folder / inner
    if path.is_dir():
        raise ModelError(f"{uri}: {path} is a folder; expected a {what} file")
    if not path.is_file():
        raise ModelError(f"{uri}: {what} not found: no file {path}")
    return path
