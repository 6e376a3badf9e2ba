"""Mutation testing of the core modules with cosmic-ray: each module against the tests
that should catch a wrong number in it.

    python scripts/mutation.py trep_pin/metrics.py            # one module
    python scripts/mutation.py --changed [REV]                # the core modules changed since REV
    python scripts/mutation.py --list                         # the modules and their tests
    python scripts/mutation.py trep_pin/simulation.py --jobs 2  # on two cores

Each module is mutated in a copy of the working tree (cosmic-ray changes the file in place),
one mutant at a time, in random order (comparison, arithmetic and unary operator flips, constants moved by
one, booleans swapped, ``break``/``continue`` swapped, ...), and its test subset below is run
against each.  A mutant no test fails *survives*; the survivors are written to
``runs/mutation/<module>.txt`` with their diffs (the session, ``<module>.sqlite`` beside
it, resumes a stopped run), to be reviewed: each is either a missing
test or an equivalent mutant (the same behaviour, e.g. ``<`` for ``<=`` on values that
never tie), listed with the reason in ``tests/mutation-equivalent.md``.  The score is
killed / (mutants - equivalent).  Needs cosmic-ray (``pip install -e ".[test]"``).
"""

from __future__ import annotations

import argparse
import shutil
import sqlite3
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The batch's modules' tests: the lockstep tests but the full paper run (25 s; the shorter
#: runs in lockstep cover the same lines).
BATCH_TESTS = [
    "tests/test_batch.py",
    "tests/test_batch_edges.py",
    "--deselect",
    "tests/test_batch.py::test_the_full_paper_run_is_bit_for_bit_the_run_alone",
]

#: module -> the tests that should catch a wrong number in it (fast: run once per mutant)
MODULES = {
    "trep_pin/robot.py": [
        "tests/test_robot.py",
        "tests/test_mujoco.py",
        "tests/test_redundancy.py",  # the cofactor fast path of n_b and det J_vs
        "tests/test_task.py",  # oriented tasks
    ],  # fmt: skip
    "trep_pin/mount.py": ["tests/test_mount.py"],
    "trep_pin/servo.py": ["tests/test_servo.py"],
    **{
        f"trep_pin/validity/{name}.py": ["tests/test_validity.py", "tests/test_loop.py"]
        for name in ("__init__", "criteria", "limits", "tracking", "base")
    },
    "trep_pin/step_rule.py": ["tests/test_step_rule.py", "tests/test_simulation.py"],
    "trep_pin/reach.py": ["tests/test_reach.py"],
    "trep_pin/metrics.py": ["tests/test_metrics.py", "tests/test_run_files.py"],
    "trep_pin/outputs.py": ["tests/test_outputs.py", "tests/test_run_files.py"],
    "trep_pin/run.py": [
        "tests/test_loop.py",
        "tests/test_outputs.py",
        "tests/test_run_files.py",
        "tests/test_task.py::test_an_oriented_task_refuses_a_path_without_an_orientation_reference",
    ],  # fmt: skip
    "trep_pin/simulation.py": [
        "tests/test_servo.py",
        "tests/test_simulation.py",
        "tests/test_equilibrium.py",  # the gravity feed-forward's condition
        # the slow ones (7.6, 3.7 s) cover nothing the others do not (the RK4 end-stop
        # test, 2.4 s, is the one that weighs the stops' work by RK4's stage weights)
        "--deselect",
        "tests/test_simulation.py::test_euler_and_rk4_agree_on_the_paper_run",
        "--deselect",
        "tests/test_simulation.py::test_default_integrator_energy_drift_over_ten_seconds[panda]",
    ],  # fmt: skip
    "trep_pin/contacts.py": ["tests/test_servo.py", "tests/test_simulation.py"],
    "trep_pin/resolvers/qp.py": ["tests/test_resolvers.py"],
    "trep_pin/resolvers/pseudoinverse.py": ["tests/test_resolvers.py", "tests/test_redundancy.py"],
    "trep_pin/resolvers/exact.py": ["tests/test_resolvers.py", "tests/test_redundancy.py"],
    "trep_pin/resolvers/forms.py": ["tests/test_resolvers.py", "tests/test_redundancy.py"],
    "trep_pin/resolvers/base.py": ["tests/test_resolvers.py"],
    "trep_pin/resolvers/registry.py": ["tests/test_resolvers.py"],
    "trep_pin/resolvers/dls.py": ["tests/test_literature_laws.py", "tests/test_resolvers.py"],
    "trep_pin/resolvers/priority.py": ["tests/test_literature_laws.py", "tests/test_resolvers.py"],
    "trep_pin/resolvers/scales.py": [
        "tests/test_resolvers.py",
        "tests/test_scale_free.py",
        "tests/test_preview.py::test_preview_shows_the_scale_free_parameters_it_would_choose",
    ],
    "trep_pin/batch/loop.py": BATCH_TESTS,
    "trep_pin/batch/resolvers.py": BATCH_TESTS,
    "trep_pin/batch/members.py": BATCH_TESTS,
    "trep_pin/batch/guard.py": BATCH_TESTS,
    "trep_pin/batch/physics.py": BATCH_TESTS,
    "trep_pin/equilibrium.py": ["tests/test_equilibrium.py"],
    "trep_pin/recipe/checks.py": ["tests/test_recipe.py"],
}

CONFIG = """[cosmic-ray]
module-path = "{module}"
timeout = {timeout}
excluded-modules = []
test-command = "{python} -m pytest -x -q -n 0 -p no:cacheprovider {tests}"

[cosmic-ray.distributor]
name = "local"
"""


def changed(rev: str) -> list[str]:
    """The core modules that differ from ``rev`` (committed or not)."""
    out = subprocess.run(["git", "diff", "--name-only", rev, "--"], cwd=ROOT, text=True,
                         capture_output=True, check=True).stdout.split()  # fmt: skip
    return [m for m in MODULES if m in out]


def copy_tree(dest: Path) -> None:
    """The working tree as it is (tracked and new files, not ignored ones) into ``dest``."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           text=True, capture_output=True, check=True).stdout.split("\n")  # fmt: skip
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def results(db: Path) -> tuple[int, int, list[str]]:
    """(mutants run, killed, survivors' descriptions with their diffs) of a session; a mutant
    that times out or breaks the import (``incompetent``) counts as killed."""
    con = sqlite3.connect(db)
    rows = con.execute(
        "select m.operator_name, m.start_pos_row, r.test_outcome, r.diff "
        "from mutation_specs m join work_results r on r.job_id = m.job_id "
        "order by m.start_pos_row"
    ).fetchall()
    survived = [r for r in rows if (r[2] or "").lower() == "survived"]
    text = [f"line {line}: {op}\n{diff}" for op, line, _, diff in survived]
    return len(rows), len(rows) - len(survived), text


def forget_survivors(db: Path) -> int:
    """Mark a session's survivors as not run, so that they run again (against new tests)."""
    con = sqlite3.connect(db)
    count = con.execute("delete from work_results where test_outcome = 'SURVIVED'").rowcount
    con.commit()
    return count


def pending(db: Path) -> list[str]:
    """The session's mutants not run yet."""
    con = sqlite3.connect(db)
    rows = con.execute("select job_id from work_items where job_id not in "
                       "(select job_id from work_results) order by job_id").fetchall()  # fmt: skip
    con.close()
    return [r[0] for r in rows]


def shard(db: Path, dest: Path, keep: set[str]) -> None:
    """A copy of session ``db`` at ``dest`` whose pending mutants are those in ``keep``."""
    shutil.copy2(db, dest)
    con = sqlite3.connect(dest)
    drop = [(j,) for j in pending(dest) if j not in keep]
    con.executemany("delete from mutation_specs where job_id = ?", drop)
    con.executemany("delete from work_items where job_id = ?", drop)
    con.commit()
    con.close()


def merge(db: Path, part: Path) -> None:
    """The results of session copy ``part`` into ``db``."""
    con = sqlite3.connect(db)
    con.execute("attach database ? as part", (str(part),))
    con.execute("insert or replace into work_results select * from part.work_results")
    con.commit()
    con.close()


def exec_side_by_side(cr: Path, db: Path, works: list[tuple[Path, Path, dict]]) -> None:
    """``cosmic-ray exec`` in each tree of ``works`` on its share of the pending mutants;
    every share's results merged into ``db`` when it stops, however it stops."""
    todo, procs = pending(db), []
    try:
        for i, (work, config, env) in enumerate(works):
            part = work / "session.sqlite"
            shard(db, part, set(todo[i :: len(works)]))
            procs.append((subprocess.Popen([str(cr), "exec", str(config), str(part)],
                                           cwd=work, env=env), part))  # fmt: skip
        for proc, _ in procs:
            proc.wait()
    finally:
        for proc, part in procs:
            proc.terminate()
            proc.wait()
            merge(db, part)
    failed = [proc.returncode for proc, _ in procs if proc.returncode]
    if failed:
        raise subprocess.CalledProcessError(failed[0], "cosmic-ray exec")


def mutate(
    module: str,
    out: Path,
    timeout: float,
    restart: bool = False,
    recheck: bool = False,
    jobs: int = 1,
) -> tuple[int, int, int]:
    """Run cosmic-ray on ``module``; write ``out/<module>.txt``; (mutants run, killed,
    survived).  The session is kept as ``out/<module>.sqlite``: a stopped run resumes where
    it was (``restart``: from the start).  ``jobs`` > 1 splits the mutants not run yet
    over that many copies of the tree run side by side, their results merged into the
    session as they stop (also when interrupted)."""
    cr = Path(sys.executable).with_name("cosmic-ray")
    out.mkdir(parents=True, exist_ok=True)
    name = module.replace("/", ".").removesuffix(".py")
    db = (out / f"{name}.sqlite").resolve()
    if restart:
        db.unlink(missing_ok=True)
    elif recheck and db.exists():
        forget_survivors(db)
    tests = " ".join(MODULES[module])
    with tempfile.TemporaryDirectory(prefix="trep-pin-mutation-") as tmp:
        works = []
        for i in range(max(jobs, 1)):
            work = Path(tmp) / f"tree{i}"
            work.mkdir()
            copy_tree(work)
            config = work / "mutation.toml"
            config.write_text(CONFIG.format(module=module, timeout=timeout, tests=tests,
                                            python=sys.executable))  # fmt: skip
            env = {"PYTHONPATH": str(work), "PATH": "/usr/bin:/bin", "HOME": tmp}
            works.append((work, config, env))
        work, config, env = works[0]
        if not db.exists():
            subprocess.run([str(cr), "init", str(config), str(db)], cwd=work, check=True, env=env)
        if jobs <= 1:
            subprocess.run([str(cr), "exec", str(config), str(db)], cwd=work, check=True, env=env)
        else:
            exec_side_by_side(cr, db, works)
    total, killed, survivors = results(db)
    (out / f"{name}.txt").write_text(
        f"{module}: {total} mutants, {killed} killed, {len(survivors)} survived\n"
        f"tests: {' '.join(MODULES[module])}\n\n" + "\n".join(survivors)
    )
    return total, killed, len(survivors)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help="modules to mutate (keys of MODULES)")
    parser.add_argument("--changed", nargs="?", const="main", metavar="REV",
                        help="the core modules changed since REV (default main)")  # fmt: skip
    parser.add_argument("--list", action="store_true", help="list the modules and their tests")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "mutation")
    parser.add_argument("--timeout", type=float, default=120.0, help="per mutant [s]")
    parser.add_argument("--restart", action="store_true", help="forget earlier sessions")
    parser.add_argument("--jobs", type=int, default=1,
                        help="copies of the tree mutated side by side (e.g. the cores)")  # fmt: skip
    parser.add_argument("--recheck", action="store_true",
                        help="run the survivors of the kept session again")  # fmt: skip
    args = parser.parse_args(argv)
    if args.list:
        for module, tests in MODULES.items():
            print(f"{module}: {' '.join(tests)}")
        return 0
    modules = list(args.modules) + (changed(args.changed) if args.changed else [])
    unknown = [m for m in modules if m not in MODULES]
    if args.jobs < 1:
        parser.error(f"--jobs: expected a number of trees >= 1, got {args.jobs}")
    if unknown or not modules:
        parser.error(f"expected modules among {list(MODULES)}, got {unknown or 'none'}")
    for module in modules:
        total, killed, survived = mutate(module, args.out, args.timeout, args.restart,
                                         args.recheck, args.jobs)  # fmt: skip
        print(f"{module}: {total} mutants, {killed} killed, {survived} survived "
              f"({100 * killed / max(total, 1):.1f} % before review)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
