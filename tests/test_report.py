"""`trep-pin report`: the paper reproduced, verdicts computed from the runs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from trep_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out)]) == 0
    return out


def test_files(report):
    for f in ("report.md", "fig2_singularities.png", "fig2_start.png", "fig6_pinv.png",
              "fig7_pinv_sc.png", "all_resolvers.png", "fig2_singularities.csv"):  # fmt: skip
        assert (report / f).stat().st_size > 0, f
    for name in ("trep_r_pinv", "trep_r_pinv_sc", "trep_r_exact", "trep_r_qp"):
        assert (report / "runs" / name / "recording.rrd").is_file()


def claims(text: str) -> dict[str, str]:
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if len(cells) == 4 and cells[3] in ("agrees", "**differs**"):
            rows[cells[1]] = cells[3]
    return rows


def test_verdicts_follow_the_runs(report):
    text = (report / "report.md").read_text()
    rows = claims(text)
    assert len(rows) == 8
    agree = sum(v == "agrees" for v in rows.values())
    assert f"**{agree} of 8 claims agree.**" in text
    constant = json.loads(
        (report / "runs" / "trep_r_pinv_sc_constant" / "summary.json").read_text()
    )
    verdict = next(v for k, v in rows.items() if k.startswith("b_b set to a nonzero constant"))
    assert (verdict == "agrees") == (constant["completed"] and constant["rms_xi_last_2s"] < 1e-3)
    exp2 = json.loads((report / "runs" / "trep_r_pinv_sc" / "summary.json").read_text())
    assert f"{exp2['max_e_track'] * 1e3:.3g} mm" in text
    # every claim that differs is explained in its own section
    section = text.split("## Where the simulation differs")[1]
    for claim, verdict in rows.items():
        if verdict != "agrees":
            assert claim.replace("\\|", "|") in section
