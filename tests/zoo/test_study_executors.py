"""sgpo study's executors: a killed local worker is retried and resumes; the smoke study on a two-node loopback Ray
cluster gives the local executor's cell results, with and without a shared filesystem, through a killed worker and a
killed driver; without Ray, a clear error."""

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from sgpo_sb3.cli import main

SMOKE = Path(__file__).resolve().parents[2] / "studies" / "smoke.yml"
CELLS = 6


def test_executor_ray_without_ray_names_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    results = tmp_path / "results"
    assert (
        main(
            [
                "study",
                str(SMOKE),
                "--executor",
                "ray",
                "--results-folder",
                str(results),
                "--runs-folder",
                str(tmp_path / "runs"),
            ]
        )
        == 2
    )
    assert 'pip install "sgpo[ray]"' in capsys.readouterr().err
    assert not results.exists() and not (tmp_path / "runs").exists()


def test_ray_options_need_the_ray_executor(tmp_path, capsys):
    assert main(["study", str(SMOKE), "--address", "auto", "--results-folder", str(tmp_path / "results")]) == 2
    assert "apply to --executor ray" in capsys.readouterr().err
    ray_study = ["study", str(SMOKE), "--executor", "ray", "--results-folder", str(tmp_path / "results")]
    assert main([*ray_study, "--workers", "2"]) == 2
    if importlib.util.find_spec("ray") is not None:  # the resource check comes after Ray's import
        assert main([*ray_study, "--cpus-per-cell", "0"]) == 2
        assert "--cpus-per-cell must be > 0" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()


@pytest.fixture(scope="module")
def loopback_cluster():
    """A Ray head and one more node on this machine, one CPU each; Ray's session files and the nodes' scratch folders
    under a temporary folder of a short path (Ray's sockets live there, and a socket path has at most 107 bytes)."""
    ray_cluster = pytest.importorskip("ray.cluster_utils")
    scratch = Path(tempfile.mkdtemp(prefix="sgpo-ray-", dir="/tmp"))
    saved = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = str(scratch)  # the nodes' workers inherit it: their scratch folders land here
    cluster = ray_cluster.Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        yield cluster.address, scratch
    finally:
        cluster.shutdown()
        if saved is None:
            os.environ.pop("TMPDIR")
        else:
            os.environ["TMPDIR"] = saved
        shutil.rmtree(scratch, ignore_errors=True)


def _study(results: Path, runs: Path, *flags: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "sgpo_sb3.cli",
        "study",
        str(SMOKE),
        "--results-folder",
        str(results),
        "--runs-folder",
        str(runs),
        *flags,
    ]


def _returns(results: Path) -> dict[str, dict]:
    """Per cell: its evaluation returns per latent rule and its env steps, what two executors must agree on."""
    cells = {}
    for path in sorted((results / "cells").glob("*.json")):
        cell = json.loads(path.read_text())
        cells[cell["cell"]] = {
            "env_steps": cell["env_steps"],
            "eval": {rule: f["returns"] for rule, f in cell["eval"].items()},
        }
    return cells


@pytest.fixture(scope="module")
def local_results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("local")
    run = subprocess.run(
        _study(folder / "results", folder / "runs", "--workers", "2"), capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stdout + run.stderr
    cells = _returns(folder / "results")
    assert len(cells) == CELLS
    return cells


def _kill_a_worker_after_its_checkpoint(process: subprocess.Popen, runs: Path, results: Path) -> str:
    """SIGKILL the worker of a cell that has written a checkpoint but no result; returns the cell's run folder name."""
    while True:  # the per-test timeout bounds the wait
        assert process.poll() is None, "the study ended before a worker could be killed"
        for checkpoint in runs.rglob("rl_model_*_steps.manifest.json"):
            folder = checkpoint.parents[2]  # <runs>/<task>/<method>/<seed>-<key>/<algo>/<ENV>_<id>/
            lock = folder / "cell.lock"
            pid = lock.read_text().strip() if lock.is_file() else ""
            finished = [
                path for path in (results / "cells").glob("*.json") if folder.name in json.loads(path.read_text())["run"]
            ]
            if pid and not finished:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except ProcessLookupError:
                    continue
                return folder.name
        time.sleep(0.05)


@pytest.mark.e2e
def test_local_executor_retries_a_killed_worker_which_resumes(tmp_path, local_results):
    results, runs = tmp_path / "results", tmp_path / "runs"
    study = subprocess.Popen(
        _study(results, runs, "--workers", "2"), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    killed = _kill_a_worker_after_its_checkpoint(study, runs, results)
    output, _ = study.communicate(timeout=600)
    assert study.returncode == 0, output
    assert "retrying" in output and "died of signal 9" in output and f"{CELLS}/{CELLS} cells done, 0 failed" in output
    assert _returns(results) == local_results
    resumed = [
        json.loads(p.read_text()) for p in (results / "cells").glob("*.json") if killed in json.loads(p.read_text())["run"]
    ]
    assert len(resumed) == 1 and resumed[0]["resumed_from_steps"]


@pytest.mark.e2e
def test_ray_executor_with_a_shared_filesystem_matches_local_through_a_killed_worker(
    tmp_path, loopback_cluster, local_results
):
    address, _ = loopback_cluster
    results, runs = tmp_path / "results", tmp_path / "runs"
    study = subprocess.Popen(
        _study(results, runs, "--executor", "ray", "--address", address),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    killed = _kill_a_worker_after_its_checkpoint(study, runs, results)
    output, _ = study.communicate(timeout=600)
    assert study.returncode == 0, output
    assert f"{CELLS}/{CELLS} cells done, 0 failed" in output and "(ray)" in output
    assert _returns(results) == local_results
    resumed = [
        json.loads(p.read_text()) for p in (results / "cells").glob("*.json") if killed in json.loads(p.read_text())["run"]
    ]
    assert len(resumed) == 1 and resumed[0]["resumed_from_steps"], "the retried cell did not resume from its checkpoint"


@pytest.mark.e2e
def test_ray_executor_without_a_shared_filesystem_matches_local_through_a_killed_driver(
    tmp_path, loopback_cluster, local_results
):
    address, scratch = loopback_cluster
    results, runs = tmp_path / "results", tmp_path / "runs"
    command = _study(results, runs, "--executor", "ray", "--address", address, "--no-shared-fs")
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not (results / "cells").is_dir() or not list((results / "cells").glob("*genpo*.json")):
        assert first.poll() is None  # the per-test timeout bounds the wait
        time.sleep(0.1)
    first.kill()  # the driver, mid-study: Ray ends its tasks
    first.wait()
    finished = {path.name: path.read_bytes() for path in (results / "cells").glob("*.json")}
    assert 1 <= len(finished) < CELLS
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert f"{len(finished)} done, {CELLS - len(finished)} to run" in rerun.stdout
    assert {name: (results / "cells" / name).read_bytes() for name in finished} == finished  # skipped, not redone
    assert _returns(results) == local_results
    # nothing of the study was trained in the driver's runs folder: the GenPO bases came back from the nodes, unpacked
    trained = list(runs.rglob("rl_model_*_steps.zip"))
    assert not trained and len(list(runs.rglob("genpo/*/training.json"))) == 2
    assert len(list(scratch.glob("sgpo-ray/smoke/*"))) >= 1


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.e2e
def test_the_route_users_take_ray_start_with_a_token_then_a_study_through_its_address(tmp_path):
    """docs/clusters.md's route, on loopback: a token generated as Ray asks (`ray get-auth-token --generate`), a head
    and a worker started with the `ray start` command line, the smoke study through `--address`."""
    pytest.importorskip("ray")
    ray_cli = Path(sys.executable).with_name("ray")
    scratch = Path(tempfile.mkdtemp(prefix="sgpo-rs-", dir="/tmp"))  # Ray's socket paths must stay short
    # a home of its own: the token lands at its default path, <home>/.ray/auth_token, where every node then finds it
    env = {**os.environ, "HOME": str(scratch), "TMPDIR": str(scratch), "RAY_AUTH_MODE": "token"}
    env.pop("RAY_AUTH_TOKEN", None)
    env.pop("RAY_AUTH_TOKEN_PATH", None)
    port = _free_port()
    address = f"127.0.0.1:{port}"
    temp = ["--temp-dir", str(scratch / "ray")]

    def ray(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(ray_cli), *args], capture_output=True, text=True, timeout=300, env=env)

    try:
        token = ray("get-auth-token", "--generate")
        assert token.returncode == 0 and (scratch / ".ray" / "auth_token").is_file(), token.stdout + token.stderr
        head = ray("start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port), "--num-cpus", "1",
                   "--include-dashboard", "false", "--disable-usage-stats", *temp)  # fmt: skip
        assert head.returncode == 0, head.stdout + head.stderr
        worker = ray("start", "--address", address, "--node-ip-address", "127.0.0.1", "--num-cpus", "1")
        assert worker.returncode == 0, worker.stdout + worker.stderr
        results, runs = tmp_path / "results", tmp_path / "runs"
        study = subprocess.run(
            [*_study(results, runs, "--executor", "ray", "--address", address)],
            capture_output=True,
            text=True,
            timeout=900,
            env=env,
        )
        assert study.returncode == 0 and f"{CELLS}/{CELLS} cells done, 0 failed" in study.stdout, study.stdout + study.stderr
    finally:
        _stop_processes_under(scratch)  # not `ray stop`: it would end the other tests' loopback cluster too
        shutil.rmtree(scratch, ignore_errors=True)


def _stop_processes_under(folder: Path) -> None:
    """End every process whose command line names ``folder`` (the Ray nodes started with their files there)."""
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            command = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(folder) in command:
            try:
                os.kill(int(proc.name), signal.SIGKILL)
            except ProcessLookupError:
                pass
