r"""Several runs side by side: ``trep-pin compare RECIPE... [--resolvers ...] [--out DIR]``.

The runs are simulated in-process, one after the other, and written into one
folder (default ``runs/compare/``, or ``runs/compare-<recipe>/`` when all
runs come from one recipe):

==================  =========================================================
``compare.png``     the Figs. 6/7-style figure, one line per run
                    (:func:`trep_pin.figures.plot_runs`)
``comparison.md``   the summary table (as ``trep-pin run`` prints it), how
                    each run ended, the figure
``comparison.csv``  one row per run: ``run``, ``recipe``, ``recipe_file``,
                    ``resolver``, ``completed``, ``diverged``,
                    ``interrupted``, ``reason``, the metrics of
                    :func:`trep_pin.metrics.summarize` (SI units) and
                    ``sim_wall_time_s``
``comparison.rrd``  one Rerun recording of all runs on one ``time``
                    timeline: the robots side by side, their end-tip paths,
                    and one line per run in shared plots
                    (:mod:`trep_pin.recording.multi`)
==================  =========================================================

A run that diverges is kept and marked; after a run interrupted with Ctrl-C
(or SIGTERM) no further run starts, and the files hold the runs so far.
The folder is written whole (:class:`~trep_pin.folders.OutputFolder`:
locked, written beside it and renamed into place, an earlier comparison
kept until then).

``--resolvers`` runs every recipe once per resolver; without it, a recipe
with a ``compare.resolvers`` section runs once per resolver listed there
(:func:`recipe_resolvers`), any other once.  Each entry is
``NAME`` or ``NAME:KEY=VALUE;KEY=VALUE``, entries separated by commas;
values are read like YAML in a recipe (``3e-5`` is a number, ``[1, 2]`` a
list).  ``NAME`` is a registry name or an import path, as in a recipe (a
``file.py:Class`` relative to the current folder).  The recipe's own
resolver given without parameters keeps the recipe's parameters; any other
resolver, or parameters given here, replace them (``resolver.params`` and
``gains.b_b``)::

    trep-pin compare recipes/trep_r_pinv_sc.yaml --resolvers pinv,pinv_sc,exact,qp
    trep-pin compare recipes/trep_r_pinv.yaml --resolvers 'pinv,pinv_sc:mode=damped;lam=3e-5'

In the recording (:func:`trep_pin.recording.write_comparison_recording`,
entity paths in :mod:`trep_pin.recording.multi`) each run is under
``/runs/<key>/``, its label made safe for entity paths.
"""

from __future__ import annotations

import csv
import math
import re
import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from .exceptions import TrepPinError
from .experiment import Experiment
from .folders import COMPARE_MARKER, OutputFolder
from .job import convergence_of, run_summary
from .outputs import summary_table, warning_lines
from .recipe import Recipe, build_experiment, load_recipe, load_yaml
from .resolvers import resolver_class
from .run import simulate
from .signals import deferred, exit_status, interrupted_by
from .trajectory import Trajectory

__all__ = [
    "FILES",
    "MARKER",
    "CompareResult",
    "ResolverSpec",
    "add_subcommand",
    "cmd_compare",
    "compare",
    "compare_folder",
    "comparison_table",
    "default_out_dir",
    "parse_resolvers",
    "recipe_resolvers",
    "run_labels",
    "with_resolver",
]

#: Marker file of a folder written by a compare.
MARKER = COMPARE_MARKER
FILES = ("compare.png", "comparison.md", "comparison.csv", "comparison.rrd")


@dataclass(frozen=True)
class CompareResult:
    """Where a comparison went and one summary row per run (in run order).

    Attributes:
        stop_signal: The signal (SIGINT, SIGTERM) that interrupted a run or
            arrived while the files were written, or None.
    """

    out_dir: Path
    rows: list[dict]
    replaced: bool = False
    stop_signal: int | None = None

    @property
    def interrupted(self) -> bool:
        return any(row["interrupted"] for row in self.rows)


# ------------------------------------------------------------- resolvers
@dataclass(frozen=True)
class ResolverSpec:
    """One entry of ``--resolvers``: a resolver name and, if given, its parameters."""

    name: str
    params: dict | None = None


def _split(text: str, sep: str) -> list[str]:
    """Split at ``sep`` outside brackets, so that list values keep their commas."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return parts


def _parse_entry(item: str) -> ResolverSpec:
    usage = "expected NAME or NAME:KEY=VALUE;KEY=VALUE, e.g. 'pinv_sc:mode=damped;lam=3e-5'"
    eq = item.find("=")
    params = None
    if eq < 0:
        name = item.rstrip(":")
    else:
        colon = item.rfind(":", 0, eq)
        if colon < 0:
            raise TrepPinError(f"--resolvers: {item!r}: {usage}")
        name, params = item[:colon].strip(), {}
        for pair in _split(item[colon + 1 :], ";"):
            if not pair.strip():
                continue
            key, sep, value = (s.strip() for s in pair.partition("="))
            if not sep or not key or not value:
                raise TrepPinError(f"--resolvers: {item!r}: parameter {pair.strip()!r}: {usage}")
            try:
                params[key] = load_yaml(value)
            except yaml.YAMLError:
                raise TrepPinError(
                    f"--resolvers: {item!r}: parameter {key}: {value!r} is not a value"
                ) from None
    if not name:
        raise TrepPinError(f"--resolvers: {item!r}: no resolver name; {usage}")
    target, colon, attr = name.rpartition(":")
    if colon and target.endswith(".py") and not Path(target).is_absolute():
        name = f"{Path(target).resolve()}:{attr}"  # relative to where the command runs
    return ResolverSpec(name, params)


def parse_resolvers(text: str) -> list[ResolverSpec]:
    """Parse ``NAME[:KEY=VALUE;...],NAME...``; checks that every resolver exists.

    Raises:
        TrepPinError: Bad syntax, an unknown resolver or one that cannot be
            imported.
    """
    specs = []
    for item in _split(text, ","):
        if not item.strip():
            raise TrepPinError(f"--resolvers {text!r}: empty entry between commas")
        spec = _parse_entry(item.strip())
        try:
            resolver_class(spec.name)
        except TrepPinError as exc:
            raise TrepPinError(f"--resolvers: {exc}") from None
        specs.append(spec)
    return specs


def recipe_resolvers(recipe: Recipe) -> list[ResolverSpec]:
    """The resolvers of the recipe's ``compare.resolvers`` section (checked at load), or [].

    Each entry is a name (the recipe's own resolver keeps its parameters) or
    ``{name: NAME, params: {...}}``; a ``file.py:Class`` is relative to the
    recipe, as ``resolver.name`` is.
    """
    entries = recipe.data["compare"]["resolvers"] or []
    out = []
    for entry in entries:
        if isinstance(entry, str):
            out.append(ResolverSpec(entry))
        else:
            out.append(ResolverSpec(entry["name"], dict(entry.get("params") or {})))
    return out


def with_resolver(recipe: Recipe, spec: ResolverSpec) -> Recipe:
    """The recipe run with another resolver (see the module docstring for the parameters)."""
    if spec.name == recipe.data["resolver"]["name"] and spec.params is None:
        return recipe
    overrides: dict[str, object] = {"resolver.name": spec.name, "resolver.params": spec.params}
    if "b_b" in (recipe.raw.get("gains") or {}):
        overrides["gains.b_b"] = None
    return recipe.with_overrides(overrides)


def _resolver_label(recipe: Recipe) -> str:
    """``pinv_sc(mode=damped, lam=3e-05)``: registry name or class, and parameters."""
    res = recipe.data["resolver"]
    name = re.split(r"[:.]", res["name"])[-1] if ":" in res["name"] else res["name"]
    params = dict(res["params"] or {})
    if recipe.data["gains"]["b_b"] is not None:
        params["b_b"] = recipe.data["gains"]["b_b"]
    if not params:
        return name
    text = ", ".join(
        f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items()
    )
    return f"{name}({text})"


def run_labels(recipes: Sequence[Recipe]) -> list[str]:
    """Distinct labels of runs, for legends and entity paths.

    The recipe name.  Where runs of one name have different resolvers, the
    resolver is added (or, when all runs have one name, used alone); labels
    still equal get ``(2)``, ``(3)``, ...
    """
    names = [r.name for r in recipes]
    resolvers = [_resolver_label(r) for r in recipes]
    told_apart = {  # names shared by runs whose resolvers differ
        n for n in names if len({res for m, res in zip(names, resolvers) if m == n}) > 1
    }
    if len(set(names)) == 1 and told_apart:
        labels = resolvers
    else:
        labels = [f"{n} · {res}" if n in told_apart else n for n, res in zip(names, resolvers)]
    return _numbered(labels, " ({})")


def _numbered(labels: list[str], suffix: str) -> list[str]:
    out, seen = [], set(labels)
    count: dict[str, int] = {}
    for label in labels:
        count[label] = count.get(label, 0) + 1
        new = label
        if count[label] > 1:
            n = count[label]
            while (new := label + suffix.format(n)) in seen:
                n += 1
            seen.add(new)
        out.append(new)
    return out


def _keys(labels: list[str]) -> list[str]:
    """Entity-path-safe names of the runs."""
    keys = [re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_") or "run" for label in labels]
    return _numbered(keys, "_{}")


# ------------------------------------------------------------- the folder
def compare_folder(path: Path) -> OutputFolder:
    """The output folder of a comparison, to be written whole.

    A folder written by an earlier compare (it holds ``.trep-pin-compare``)
    is replaced once the new one is complete; any other non-empty folder, a
    run folder included, is refused (see :class:`~trep_pin.folders.OutputFolder`).
    """
    return OutputFolder(path, MARKER)


# ---------------------------------------------------------------- compare
def compare(
    recipes: list[Recipe],
    out_dir: Path,
    progress: Callable[[str, int, int], None] | None = None,
    *,
    labels: list[str] | None = None,
    title: str | None = None,
    deflection_scale: float | None = None,
    check_convergence: bool | None = None,
) -> CompareResult:
    """Run the recipes one after the other and write the comparison into ``out_dir``.

    Every recipe is built first: a bad one stops everything before any run.

    Args:
        recipes: Validated recipes (e.g. from :func:`with_resolver`).
        out_dir: Output folder (see :func:`prepare_compare_dir`).
        progress: Called as ``progress(label, step, steps)`` during each run.
        labels: One distinct label per run (default: :func:`run_labels`).
        title: Figure title (default: the recipe name if there is one).
        deflection_scale: Factor on the base deflection in the recording's 3D
            view (default: automatic, see
            :func:`~trep_pin.recording.write_comparison_recording`).
        check_convergence: Check each run against the reference integration
            (:func:`trep_pin.job.convergence_of`; progress labels end in
            ``(reference)``); default from each recipe's
            ``validity.convergence.check``.
    """
    if not recipes:
        raise TrepPinError("compare: no recipes given")
    labels = run_labels(recipes) if labels is None else list(labels)
    if len(labels) != len(recipes) or len(set(labels)) != len(labels):
        raise TrepPinError(f"compare: expected {len(recipes)} distinct labels, got {labels}")
    experiments = [build_experiment(r) for r in recipes]
    names = {r.name for r in recipes}
    if title is None:
        title = names.pop() if len(names) == 1 else ""
    out_dir = Path(out_dir)
    with compare_folder(out_dir) as folder:
        rows, done, stop = [], [], None
        for recipe, exp, label in zip(recipes, experiments, labels):
            step = None if progress is None else (lambda i, n, label=label: progress(label, i, n))
            tr = simulate(exp, progress=step)
            stop = interrupted_by(tr)
            check = check_convergence
            if check is None:
                check = recipe.data["validity"]["convergence"]["check"]
            report = None
            if check and tr.status in ("completed", "diverged") and stop is None:
                ref = None if progress is None else (
                    lambda i, n, label=label: progress(f"{label} (reference)", i, n)
                )  # fmt: skip
                report = convergence_of(recipe, exp, tr, ref)
            rows.append(_row(label, recipe, exp, tr, report))
            done.append((label, tr, exp))
            if tr.interrupted:
                break
        try:
            with deferred("the files of the comparison"):
                _write_files(folder, rows, done, recipes, title, deflection_scale)
                replaced = folder.commit()
        except KeyboardInterrupt as exc:  # held back until the folder was complete
            stop = stop or getattr(exc, "signum", signal.SIGINT)
    return CompareResult(out_dir, rows, replaced, stop)


def _write_files(
    folder: OutputFolder,
    rows: list[dict],
    done: list[tuple[str, Trajectory, Experiment]],
    recipes: list[Recipe],
    title: str,
    deflection_scale: float | None,
) -> None:
    """``compare.png``, ``comparison.md``, ``comparison.csv`` and ``comparison.rrd``."""
    # matplotlib and rerun are imported only when needed
    from .figures import plot_runs
    from .recording import RecordedRun, write_comparison_recording

    with folder.writing("compare.png") as path:
        plot_runs(path, done, title)
    markdown = comparison_table(rows)
    with folder.writing("comparison.md") as path:
        path.write_text(_markdown_file(title, rows, markdown))
    with folder.writing("comparison.csv") as path:
        _write_csv(path, rows)
    keys = _keys([label for label, _, _ in done])
    recorded = [
        RecordedRun(label, key, tr, exp, recipe.text)
        for (label, tr, exp), key, recipe in zip(done, keys, recipes)
    ]
    # Rerun's file writer reports a failed write (a full disk) as a RuntimeError
    with folder.writing("comparison.rrd", (RuntimeError,), hold_log=True) as path:
        write_comparison_recording(
            path,
            recorded,
            markdown,
            name=folder.target.name,
            deflection_scale=deflection_scale,
        )


def _row(label: str, recipe: Recipe, exp: Experiment, tr: Trajectory, convergence=None) -> dict:
    """One run's summary: the fields of ``summary.json`` a run folder has, plus ``run``."""
    return {"run": label, **run_summary(recipe, exp, tr, convergence)}


def comparison_table(rows: list[dict]) -> str:
    """The Markdown table of ``trep-pin run``, with a ``run`` column first when runs
    are not told apart by their recipe names."""
    table = summary_table(rows)
    if all(row["run"] == row["recipe"] for row in rows):
        return table
    lines = table.split("\n")
    out = ["| run " + lines[0], "|---" + lines[1]]
    out += [f"| {row['run']} " + line for row, line in zip(rows, lines[2:])]
    return "\n".join(out)


def _markdown_file(title: str, rows: list[dict], table: str) -> str:
    heading = f"# Comparison: {title}" if title else f"# Comparison of {len(rows)} runs"
    lines = [heading, "", table, ""]
    stopped = [row for row in rows if not row["completed"]]
    if stopped:
        lines += ["Runs that stopped early:", ""]
        lines += [f"- **{row['run']}**: {row['reason']}" for row in stopped]
        lines.append("")
    warned = warning_lines(rows, "run")
    if warned:
        lines += ["Warnings (these runs' figures are not a clean result):", "", *warned, ""]
    lines += ["Runs:", ""]
    lines += [
        f"- **{row['run']}**: recipe `{row['recipe_file']}`, resolver `{row['resolver']}`"
        for row in rows
    ]
    lines += ["", "![Comparison](compare.png)", ""]
    return "\n".join(lines)


def _csv_value(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def _csv_row(row: dict) -> dict:
    """A summary row flat for CSV: ``warnings`` as its codes joined by ``;``, ``converged``
    (true, false or empty: not checked) for the convergence check, no ``validity``."""
    flat = {k: v for k, v in row.items() if k not in ("validity", "convergence")}
    flat["warnings"] = ";".join(w["code"] for w in row.get("warnings") or ())
    check = row.get("convergence")
    flat["converged"] = None if check is None else check["converged"]
    return flat


def _write_csv(path: Path, rows: list[dict]) -> None:
    """One row per run; SI units; floats written exactly (``repr``), nan as empty;
    ``warnings`` the codes of the run's warnings, separated by ``;``."""
    rows = [_csv_row(row) for row in rows]
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(list(rows[0]))
        for row in rows:
            writer.writerow([_csv_value(v) for v in row.values()])


# ------------------------------------------------------------ command line
_RESOLVERS_HELP = (
    "run every recipe once per resolver: NAME or NAME:KEY=VALUE;KEY=VALUE, entries separated "
    "by commas (quote ';' in the shell), e.g. 'pinv,pinv_sc:mode=damped;lam=3e-5'; may be "
    "repeated. The recipe's own resolver without parameters keeps the recipe's parameters; "
    "others replace them"
)


def add_subcommand(subparsers) -> None:
    """Add ``compare`` to an argparse sub-parsers object (``func=cmd_compare``)."""
    p = subparsers.add_parser(
        "compare",
        help="run recipes one after the other and compare them in one figure, table and recording",
        description=(
            "Run recipes (or one recipe with several resolvers) in-process and write "
            "compare.png, comparison.md, comparison.csv and comparison.rrd into one folder."
        ),
    )
    p.add_argument("recipes", nargs="+", type=Path, help="YAML recipe files")
    p.add_argument("--resolvers", action="append", metavar="SPEC", help=_RESOLVERS_HELP)
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: runs/compare, or runs/compare-<recipe> for one recipe)",
    )
    from .cli import add_deflection_scale  # cli imports this module

    add_deflection_scale(p)
    p.add_argument(
        "--check-convergence",
        action="store_true",
        help="check every run against a reference integration (RK4, finer): a not_converged "
        "warning where a summary figure moves beyond its tolerance",
    )
    p.set_defaults(func=cmd_compare)


def default_out_dir(recipes: Sequence[Recipe]) -> Path:
    """``runs/compare-<recipe>`` when all runs come from one recipe, else ``runs/compare``."""
    names = {r.name for r in recipes}
    return Path("runs") / (f"compare-{names.pop()}" if len(names) == 1 else "compare")


def cmd_compare(args) -> int:
    """``trep-pin compare``: exit status 0, or 130 after Ctrl-C (143 after SIGTERM)."""
    from .cli import Progress

    specs = [spec for text in args.resolvers or [] for spec in parse_resolvers(text)]
    recipes = [load_recipe(path) for path in args.recipes]
    runs = []
    for recipe in recipes:  # --resolvers, else the recipe's compare.resolvers, else itself
        own = specs or recipe_resolvers(recipe)
        runs += [with_resolver(recipe, s) for s in own] if own else [recipe]
    out_dir = args.out if args.out is not None else default_out_dir(recipes)

    bars: dict[str, Progress] = {}

    def progress(label: str, step: int, steps: int) -> None:
        if label not in bars:
            for bar in bars.values():
                bar.done()
            bars.clear()
            bars[label] = Progress(label)
        bars[label](step, steps)

    try:
        res = compare(
            runs,
            out_dir,
            progress,
            deflection_scale=args.deflection_scale,
            check_convergence=True if args.check_convergence else None,
        )
    finally:
        for bar in bars.values():
            bar.done()
    if res.replaced:
        print(f"  (replaced the earlier comparison in {res.out_dir})")
    for row in res.rows:
        state = row["status"] if row["completed"] else f"{row['status'].upper()} - {row['reason']}"
        warned = f", {len(row['warnings'])} warning(s)" if row["warnings"] else ""
        print(f"  {row['run']}: {state}{warned}")
        for w in row["warnings"]:
            print(f"    warning {w['code']}: {w['message']}")
    print()
    print(comparison_table(res.rows))
    simulated = sum(row["t_end"] for row in res.rows)
    wall = sum(row["sim_wall_time_s"] for row in res.rows)
    print(
        f"\n{len(res.rows)} run(s), {simulated:.1f} s simulated in {wall:.1f} s; "
        f"files in {res.out_dir}/"
    )
    if res.stop_signal and not res.interrupted:
        print("  (stopped while the files were written: they are complete)")
    return exit_status(res.stop_signal) if res.interrupted or res.stop_signal else 0
