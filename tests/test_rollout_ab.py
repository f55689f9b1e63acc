"""benchmarks/rollout_ab.py against this repository's own HEAD: the same code gives the same bits."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # four fresh interpreters and a git worktree
def test_the_same_commit_is_the_same_bits_and_a_bad_ref_is_one_line(tmp_path: Path) -> None:
    """P2P at HEAD against the working tree, whose package code is HEAD's in CI: every episode the
    same to the bit; an unknown ref is argparse's one line with exit status 2."""
    script = str(ROOT / "benchmarks" / "rollout_ab.py")
    run = subprocess.run([sys.executable, script, "--ref", "HEAD", "--controllers", "p2p", "--episodes", "4",
                          "--rounds", "1"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    rows = [line for line in run.stdout.splitlines() if line.startswith("| p2p |")]
    assert len(rows) == 1 and rows[0].rstrip().endswith("| yes |"), run.stdout
    bad = subprocess.run([sys.executable, script, "--ref", "no-such-ref-xyz"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "--ref='no-such-ref-xyz'" in bad.stderr and "allowed a commit" in bad.stderr
    assert "Traceback" not in bad.stderr
