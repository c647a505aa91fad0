"""Every script in examples/ runs (in a fresh interpreter, writing only into its own
folder) and prints what its docstring promises; examples use only the public API."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("*.py"))

EXPECTED = {
    "analyze_jacobian.py": ["r_i = [0.7071 0.7071 0.7071 0.7071]", "worst pair: joints [1, 3], r_F = 0",
                            "r_i = [0.5774 0.5774 0.5774]"],
    "run_scenario.py": ["planar3r-hold: strategy relative-maximin, task completed: True", "summary.json has"],
    "custom_strategy.py": ["climb-r1", "climb-r1 ends with a higher r_1 than min-norm: True", "min_r.png"],
    "custom_limit.py": ["joint-velocity cap holds on every command: True", "max_joint_speed (physics)",
                        "joint-velocity cap holds in the physics: True",
                        "min-sum holds q2 + q3 >= 0.3: True"],
    "small_campaign.py": ["8 cells", "3 failure cells", "report.md"],
    "read_recording.py": ["same values as the run's trace: True", "event: joint j1 locked",
                          "replayed recording holds the same series: True"],
}


def test_every_example_is_tested() -> None:
    assert sorted(p.name for p in EXAMPLES) == sorted(EXPECTED)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_uses_public_api(path: Path) -> None:
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ftcontrol"):
            assert not any(part.startswith("_") for part in node.module.split(".")), node.module
            assert not any(a.name.startswith("_") for a in node.names), [a.name for a in node.names]


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(path: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, str(path), str(out)], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    for text in EXPECTED[path.name]:
        assert text in res.stdout, (text, res.stdout)
    assert {p.name for p in tmp_path.iterdir()} <= {"out"}  # nothing written outside the folder given
