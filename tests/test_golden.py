"""Golden runs: fixed-seed runs of the shipped plans, every dataset as recorded (tests/golden.py).

The default selection (every scenario and controller on the straight plan, one case of each
other plan) runs in CI; ``pytest -m slow`` runs the whole grid. After a deliberate change of
behaviour, re-record with ``python -m tests.golden record`` and say why in the commit.
"""

import json

import pytest

from . import golden

GOLDEN = json.loads(golden.GOLDEN.read_text())
QUICK = [c for c in golden.cases() if c[0] == "straight_pass.yaml"] + [
    ("curved_pass.yaml", "nominal", "ltv_mpc"),
    ("pick_and_place.yaml", "obstacle_path", "ltv_mpc"),
    ("straight_pass.csv", "payload", "classical"),
]
REST = [c for c in golden.cases() if c not in QUICK]


def _check(cases, tmp_path):
    results = golden.record_all(tmp_path, cases)
    report = {key: golden.differences(GOLDEN, key, now) for key, now in results.items()}
    assert not any(report.values()), json.dumps({k: v for k, v in report.items() if v}, indent=1)


def test_golden_grid_is_complete():
    assert sorted(GOLDEN["cases"]) == sorted(golden.case_key(*c) for c in golden.cases())


def test_golden_runs_quick(tmp_path):
    _check(QUICK, tmp_path)


@pytest.mark.slow
def test_golden_runs_rest(tmp_path):
    _check(REST, tmp_path)
