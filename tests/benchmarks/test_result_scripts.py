"""The robot benchmark scripts refuse to overwrite a result file, before any work is done."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]


@pytest.mark.parametrize(
    "script, args",
    [
        ("success_rate.py", ["--env", "sgpo_envs/Lift-Cube-Franka-v1", "--run", "no-such-run"]),
        ("franka_reach.py", []),
        ("reward_terms.py", ["--env", "sgpo_envs/Velocity-Flat-Go1-v1", "--run", "no-such-run"]),
        ("open_loop_trot.py", []),
        ("stage2_path_candidates.py", ["--env", "sgpo_envs/Velocity-Flat-G1-Legs-v2", "--run", "no-such-run"]),
    ],
)
def test_an_existing_json_is_refused_with_rc_2_and_kept(tmp_path, script, args):
    result_file = tmp_path / "figures.json"
    result_file.write_text("{}\n")
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / script), *args, "--json", str(result_file)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and "exists" in done.stderr, done.stderr
    assert result_file.read_text() == "{}\n"
