"""scripts/mutation.py: its module table, and the split of a session over copies of the
tree (``--jobs``) and the merge of their results (no mutant is run here)."""

from __future__ import annotations

import importlib.util
import sqlite3

import pytest
from conftest import ROOT

spec = importlib.util.spec_from_file_location("mutation", ROOT / "scripts" / "mutation.py")
mutation = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mutation)

SCHEMA = """
create table work_items (job_id varchar not null primary key);
create table mutation_specs (module_path varchar, operator_name varchar, start_pos_row integer,
    job_id varchar not null primary key references work_items (job_id));
create table work_results (worker_outcome varchar, output text, test_outcome varchar, diff text,
    job_id varchar not null primary key references work_items (job_id));
"""


def session(path, jobs, done):
    con = sqlite3.connect(path)
    con.executescript(SCHEMA)
    for j in jobs:
        con.execute("insert into work_items values (?)", (j,))
        con.execute("insert into mutation_specs values ('m.py', 'op', 1, ?)", (j,))
    for j, outcome in done.items():
        con.execute("insert into work_results values ('normal', '', ?, 'd', ?)", (outcome, j))
    con.commit()
    con.close()


def outcomes(path):
    con = sqlite3.connect(path)
    rows = dict(con.execute("select job_id, test_outcome from work_results").fetchall())
    con.close()
    return rows


def test_every_module_and_test_file_named_exists():
    for module, tests in mutation.MODULES.items():
        assert (ROOT / module).is_file(), module
        for t in tests:
            if t.startswith("tests/"):
                assert (ROOT / t.split("::")[0]).is_file(), t


def test_a_session_split_in_shares_and_merged_back(tmp_path):
    db = tmp_path / "s.sqlite"
    jobs = [f"j{i}" for i in range(7)]
    session(db, jobs, {"j0": "KILLED", "j3": "SURVIVED"})
    assert mutation.pending(db) == ["j1", "j2", "j4", "j5", "j6"]
    todo = mutation.pending(db)
    parts = []
    for i in range(2):
        part = tmp_path / f"part{i}.sqlite"
        mutation.shard(db, part, set(todo[i::2]))
        parts.append(part)
    # each share keeps the finished mutants and its own pending ones only
    assert mutation.pending(parts[0]) == ["j1", "j4", "j6"]
    assert mutation.pending(parts[1]) == ["j2", "j5"]
    assert outcomes(parts[0]) == outcomes(parts[1]) == {"j0": "KILLED", "j3": "SURVIVED"}
    # as cosmic-ray exec would: results for its share (one of part0's not reached)
    for part, ran in ((parts[0], ["j1", "j4"]), (parts[1], ["j2", "j5"])):
        con = sqlite3.connect(part)
        for j in ran:
            con.execute("insert into work_results values ('normal', '', 'KILLED', '', ?)", (j,))
        con.commit()
        con.close()
    for part in parts:
        mutation.merge(db, part)
    assert mutation.pending(db) == ["j6"]  # resumed next time
    assert outcomes(db) == {"j0": "KILLED", "j3": "SURVIVED", "j1": "KILLED", "j4": "KILLED",
                            "j2": "KILLED", "j5": "KILLED"}  # fmt: skip
    total, killed, survivors = mutation.results(db)
    assert (total, killed, len(survivors)) == (6, 5, 1)


def test_jobs_below_one_refused(capsys):
    with pytest.raises(SystemExit):
        mutation.main(["trep_pin/metrics.py", "--jobs", "0"])
    assert "--jobs: expected a number of trees >= 1, got 0" in capsys.readouterr().err
