"""A plain ``pip install .`` (no extras) runs every command, or says which extra it needs before it starts."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    """A virtual environment holding sgpo with its base dependencies only (the versions CI pins)."""
    venv = tmp_path_factory.mktemp("plain") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "-c", str(ROOT / "constraints" / "ci.txt")]
    done = subprocess.run([*pip, str(ROOT)], capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    return venv


def sgpo(venv: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return subprocess.run([str(venv / "bin" / "sgpo"), *args], capture_output=True, text=True, timeout=900, cwd=cwd, env=env)


@pytest.mark.e2e
def test_a_plain_install_trains_steers_evaluates_and_runs_a_study(plain, tmp_path):
    for module in ("matplotlib", "scipy", "onnx"):  # the extras are really absent
        probe = subprocess.run([str(plain / "bin" / "python"), "-c", f"import {module}"], capture_output=True, timeout=60)
        assert probe.returncode != 0, f"{module} is installed in the plain environment"
    flags = ["--seed", "0", "--no-progress", "--eval-freq", "-1", "-f", "logs"]
    assert sgpo(plain, "train", "--algo", "genpo", "--env", "Pendulum-v1", "-n", "2048", *flags, cwd=tmp_path).returncode == 0
    steer = sgpo(
        plain, "steer", "--env", "Pendulum-v1", "--base", "logs/genpo/Pendulum-v1_1", "-n", "2048", *flags, cwd=tmp_path
    )
    assert steer.returncode == 0 and "validation" in steer.stdout, steer.stderr[-2000:]
    run = "logs/steergenpo/Pendulum-v1_1"
    assert sgpo(plain, "eval", "--env", "Pendulum-v1", "--run", run, "--episodes", "1", cwd=tmp_path).returncode == 0
    shutil.copy(ROOT / "studies" / "smoke.yml", tmp_path / "smoke.yml")
    study = sgpo(plain, "study", "smoke.yml", "--workers", "1", cwd=tmp_path)
    assert study.returncode == 0 and "0 failed" in study.stdout, study.stdout[-2000:] + study.stderr[-2000:]


@pytest.mark.e2e
@pytest.mark.parametrize(
    "args, extra",
    [
        (["export", "logs/steergenpo/Pendulum-v1_1", "--env", "Pendulum-v1", "-o", "c.onnx"], "export"),
        (["study", "smoke.yml", "--report"], "report"),
        (["plot", "--algo", "genpo", "--env", "Pendulum-v1", "-f", "logs"], "report"),
    ],
)
def test_a_plain_install_names_the_extra_a_command_needs(plain, tmp_path, args, extra):
    flags = ["--seed", "0", "--no-progress", "--eval-freq", "-1", "-f", "logs"]
    assert sgpo(plain, "train", "--algo", "genpo", "--env", "Pendulum-v1", "-n", "512", *flags, cwd=tmp_path).returncode == 0
    base = "logs/genpo/Pendulum-v1_1"
    assert (
        sgpo(
            plain, "steer", "--env", "Pendulum-v1", "--base", base, "-n", "512", "--last-checkpoint", *flags, cwd=tmp_path
        ).returncode
        == 0
    )
    shutil.copy(ROOT / "studies" / "smoke.yml", tmp_path / "smoke.yml")
    done = sgpo(plain, *args, cwd=tmp_path)
    assert done.returncode == 2 and f"sgpo[{extra}]" in done.stderr, done.stderr[-2000:]
