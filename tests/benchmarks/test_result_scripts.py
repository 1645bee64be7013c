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


def test_learning_curve_every_n_steps_cuts_rows_at_the_same_marks(tmp_path):
    """--every N: one row per N env steps, each the mean of the episodes that ended within it."""
    for env in range(2):
        rows = "".join(f"{env * 10 + episode},100,{episode + 1}\n" for episode in range(5))
        (tmp_path / f"{env}.monitor.csv").write_text('#{"t_start": 0.0, "env_id": "x"}\nr,l,t\n' + rows)
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "learning_curve.py"), str(tmp_path), "--every", "400"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    table = [line.split() for line in done.stdout.splitlines()[2:]]
    # episodes by end time: (0, 10) end at t=1, (1, 11) at t=2, ...: four episodes (400 steps) a row
    assert [(row[0], row[2], row[3]) for row in table] == [("400", "4", "5.50"), ("800", "4", "7.50")]
