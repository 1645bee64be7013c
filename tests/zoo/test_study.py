"""sgpo study: validation before anything runs, the smoke study end to end, resuming after a kill."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from sgpo_sb3.cli import main
from sgpo_sb3.zoo.study import StudyError, claim_results_folder, load_study

SMOKE = Path(__file__).resolve().parents[2] / "studies" / "smoke.yml"
MINIMAL = {"study": "bad", "tasks": ["Pendulum-v1"], "seeds": [0], "methods": {"genpo": {"n_timesteps": 1024}}}


def write_study(folder: Path, **changes) -> Path:
    spec = {**MINIMAL, **changes}
    path = folder / "study.yml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.parametrize(
    "changes, named",
    [
        ({"tasks": ["NoSuchTask-v9"]}, "NoSuchTask-v9"),
        ({"methods": {"sac": {"n_timesteps": 10}}}, "sac"),
        ({"methods": {"genpo": {"n_timesteps": 10, "settings": {"warp_factor": 9}}}}, "warp_factor"),
        ({"methods": {"genpo": {"n_timesteps": 10, "sweep": {"policy_kwargs.colour": ["red"]}}}}, "colour"),
        ({"methods": {"genpo": {"n_timesteps": 10, "settings": {"latent_penalty": 0.1}}}}, "latent_penalty"),
        (
            {
                "methods": {
                    "genpo": {"n_timesteps": 10},
                    "steergenpo": {"n_timesteps": 10, "sweep": {"latent_init_std": [0.1, -1]}},
                }
            },
            "latent_init_std",
        ),
        ({"methods": {"steergenpo": {"n_timesteps": 10}}}, "genpo"),
        ({"budget": 5}, "budget"),
        ({"methods": {"genpo": {"n_timesteps": 10, "repeats": 2}}}, "repeats"),
        ({"seeds": [0, "1"]}, "seeds"),
        ({"seeds": [0.5]}, "seeds"),
        ({"seeds": [True]}, "seeds"),
        ({"methods": {"genpo": {"n_timesteps": -5}}}, "n_timesteps"),
        ({"episodes": 0}, "episodes"),
        ({"tasks": ["Pendulum-v1", "Pendulum-v1"]}, "repeats"),
        ({"methods": {"genpo": {"n_timesteps": 1e300}}}, "n_timesteps"),
        (
            {"methods": {"genpo": {"n_timesteps": 10, "settings": {"policy_kwargs": "__import__('os').system('exit 3')"}}}},
            "Call expressions",
        ),
        ({"methods": {"genpo": {"n_timesteps": 10, "settings": {"n_steps": 2.5}}}}, "n_steps"),
        ({"methods": {"genpo": {"n_timesteps": 10, "settings": {"gamma": 1.5}}}}, "gamma"),
        (
            {"methods": {"genpo": {"n_timesteps": 10}, "steergenpo": {"n_timesteps": 10, "settings": {"latent_bound": 0}}}},
            "latent_bound",
        ),
        (
            {
                "methods": {
                    "genpo": {"n_timesteps": 10},
                    "steergenpo": {"n_timesteps": 10, "settings": {"latent_penalty": 1e308}},
                }
            },
            "latent_penalty",
        ),
        ({"task_seeds": {"Hopper-v5": [1]}}, "Hopper-v5"),
        ({"task_seeds": {"Pendulum-v1": [1, 1]}}, "task_seeds"),
        (
            {"methods": {"ppo_zoo": {"n_timesteps": 10, "settings": {"policy_kwargs.activation_fn": "os.system"}}}},
            "activation",
        ),
        ({"methods": {"genpo": {"n_timesteps": 10, "validation": {"episodes": 2}}}}, "validation"),
        (
            {"methods": {"genpo": {"n_timesteps": 10}, "steergenpo": {"n_timesteps": 10, "validation": {"episodes": 0}}}},
            "validation.episodes",
        ),
        (
            {"methods": {"genpo": {"n_timesteps": 10}, "steergenpo": {"n_timesteps": 10, "validation": {"runs": 2}}}},
            "validation",
        ),
        ({"eval_seed": 900_005}, "overlaps the validation start states"),
        ({"eval_env_kwargs": {"Hopper-v5": {}}}, "Hopper-v5"),
        ({"eval_env_kwargs": {"Pendulum-v1": {"gravity": 9.8}}}, "gravity"),
        ({"eval_env_kwargs": {"Pendulum-v1": 9.8}}, "eval_env_kwargs"),
    ],
)
def test_bad_study_files_are_refused_naming_the_entry(tmp_path, capsys, changes, named):
    path = write_study(tmp_path, **changes)
    with pytest.raises(StudyError, match=named):
        load_study(path)
    # the command says so and exits 2 before anything runs
    assert (
        main(["study", str(path), "--results-folder", str(tmp_path / "results"), "--runs-folder", str(tmp_path / "runs")]) == 2
    )
    assert named in capsys.readouterr().err
    assert not (tmp_path / "results").exists() and not (tmp_path / "runs").exists()


def test_a_study_file_with_a_repeated_key_is_refused(tmp_path):
    path = tmp_path / "study.yml"
    path.write_text("study: s\ntasks: [Pendulum-v1]\nseeds: [0]\nseeds: [1]\nmethods: {genpo: {n_timesteps: 10}}\n")
    with pytest.raises(StudyError, match="duplicate key 'seeds'"):
        load_study(path)
    path.write_text(
        "study: s\ntasks: !!python/object/apply:os.system ['exit 3']\nseeds: [0]\nmethods: {genpo: {n_timesteps: 10}}\n"
    )
    with pytest.raises(StudyError, match="no tags"):
        load_study(path)


def test_sweep_builds_one_cell_per_value_each_on_its_own_seed_base(tmp_path):
    path = write_study(
        tmp_path,
        seeds=[3, 4],
        methods={"genpo": {"n_timesteps": 1024}, "steergenpo": {"n_timesteps": 512, "sweep": {"latent_init_std": [0.1, 0.3]}}},
    )
    study = load_study(path)
    steer = [cell for cell in study.cells if cell.method == "steergenpo"]
    assert len(study.cells) == 2 + 4 and len(steer) == 4
    assert {(cell.seed, cell.base.seed) for cell in steer} == {(3, 3), (4, 4)}
    assert len({cell.name for cell in study.cells}) == 6 and len({cell.key() for cell in study.cells}) == 6
    assert "latent_init_std=0.3" in steer[1].name


def test_only_stage_two_cells_have_a_base(tmp_path):
    """A PPO cell trains from scratch: it neither waits for its seed's GenPO cell nor counts that cell's steps or wall
    time as its own (its learning curve starts at zero)."""
    methods = {"genpo": {"n_timesteps": 1024}, "steergenpo": {"n_timesteps": 512}, "ppo": {"n_timesteps": 1536}}
    study = load_study(write_study(tmp_path, seeds=[3], methods={**methods, "ppo_zoo": {"n_timesteps": 1536}}))
    bases = {cell.method: cell.base for cell in study.cells}
    assert bases["steergenpo"] is not None and bases["steergenpo"].method == "genpo"
    assert bases["genpo"] is None and bases["ppo"] is None and bases["ppo_zoo"] is None


def test_a_results_folder_of_another_study_is_refused_untouched(tmp_path):
    results = tmp_path / "results"
    claim_results_folder(load_study(write_study(tmp_path)), results)
    (results / "cells").mkdir()
    (results / "cells" / "kept.json").write_text("{}")
    before = {p: p.read_bytes() for p in results.rglob("*") if p.is_file()}
    other = write_study(tmp_path, seeds=[0, 1])
    with pytest.raises(StudyError, match="different study"):
        claim_results_folder(load_study(other), results)
    assert {p: p.read_bytes() for p in results.rglob("*") if p.is_file()} == before


def test_a_study_whose_zoo_config_changed_is_refused_naming_the_cells_and_settings(tmp_path, monkeypatch):
    configs = tmp_path / "zoo_configs"
    configs.mkdir()
    for name in ("ppo.yml", "genpo.yml", "steergenpo.yml"):
        (configs / name).write_text((Path(__file__).resolve().parents[2] / "zoo_configs" / name).read_text())
    monkeypatch.setenv("SGPO_ZOO_CONFIGS", str(configs))
    path = write_study(tmp_path, seeds=[0, 1])
    results = tmp_path / "results"
    claim_results_folder(load_study(path), results)
    claim_results_folder(load_study(path), results)  # unchanged: accepted again
    genpo = yaml.safe_load((configs / "genpo.yml").read_text())
    genpo["Pendulum-v1"]["learning_rate"] = 0.123
    (configs / "genpo.yml").write_text(yaml.safe_dump(genpo))
    before = (results / "study.json").read_bytes()
    with pytest.raises(StudyError, match=r"Pendulum-v1__genpo__seed0 .*learning_rate: .* -> 0.123") as error:
        claim_results_folder(load_study(path), results)
    assert "Pendulum-v1__genpo__seed1" in str(error.value) and (results / "study.json").read_bytes() == before


@pytest.mark.parametrize(
    "name",
    [
        "latent_std",
        "paper_tables",
        "stage2_recipe",
        "latent_penalty",
        "fetch_reach",
        "heldout",
        "stage2_confirmation",
        "stage2_diagnosis",
        "robots_spot",
        "robots_go1",
    ],
)
def test_committed_studies_reproduce_their_cells_settings(name):
    """Each committed study file, run on a fresh runs folder, trains its cells with the settings they recorded."""
    from sgpo_sb3.zoo.study import drifted_cells

    root = Path(__file__).resolve().parents[2]
    study = load_study(root / "studies" / f"{name}.yml")
    recorded = json.loads((root / "docs" / "results" / name / "study.json").read_text())
    assert recorded["fingerprint"] == study.fingerprint() and set(recorded["cells"]) == {cell.name for cell in study.cells}
    assert drifted_cells(study, root / "docs" / "results" / name) == []


def test_ppo_zoo_trains_with_rl_zoo3_s_own_tuned_entry():
    import rl_zoo3

    from sgpo_sb3.zoo.configs import config_path, env_config

    packaged = yaml.safe_load((Path(rl_zoo3.__file__).parent / "hyperparams" / "ppo.yml").read_text())
    assert env_config("ppo_zoo", "HalfCheetah-v5") == packaged["HalfCheetah-v4"]
    assert yaml.safe_load(config_path("ppo_zoo").read_text())["Hopper-v5"] == packaged["Hopper-v4"]


def test_a_cell_in_use_by_another_worker_is_refused(tmp_path):
    from sgpo_sb3.zoo.study_cell import CellInUse, cell_lock

    with cell_lock(tmp_path / "run"):
        with pytest.raises(CellInUse, match="in use by another worker"):
            with cell_lock(tmp_path / "run"):
                pass
    with cell_lock(tmp_path / "run"):  # released with its holder
        pass


def smoke_study(results: Path, runs: Path) -> list[str]:
    """`sgpo study` of the smoke study on two workers, into these folders."""
    folders = ["--results-folder", str(results), "--runs-folder", str(runs)]
    return [sys.executable, "-m", "sgpo_sb3.cli", "study", str(SMOKE), "--workers", "2", *folders]


@pytest.mark.e2e
def test_killing_the_study_process_kills_its_workers(tmp_path):
    """SIGKILL of `sgpo study` alone (not its process group): its workers end too, and the rerun finishes every cell with
    one worker per cell, each cell's steps its own budget's."""
    results, runs = tmp_path / "results", tmp_path / "runs"
    command = smoke_study(results, runs)
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while len(list(runs.rglob("cell.lock"))) < 2 or any(not lock.read_text().strip() for lock in runs.rglob("cell.lock")):
        assert first.poll() is None  # the per-test timeout bounds the wait
        time.sleep(0.1)
    workers = [int(lock.read_text()) for lock in runs.rglob("cell.lock")]
    first.kill()
    first.wait()
    while any(_alive(pid) for pid in workers):  # each dies of its parent-death signal; a survivor times the test out
        time.sleep(0.1)
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    for path in (results / "cells").glob("*.json"):
        cell = json.loads(path.read_text())
        budget = {"ppo": 4096, "genpo": 2048, "steergenpo": 2048}[cell["method"]]
        assert budget <= cell["env_steps"] < budget + 2048, cell["cell"]  # within one rollout, not two runs' worth


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/stat")
    return not (status.is_file() and status.read_text().split()[2] == "Z")  # a zombie has ended


@pytest.mark.slow
def test_smoke_study_resumes_after_a_kill_and_reports(tmp_path):
    results, runs = tmp_path / "results", tmp_path / "runs"
    command = smoke_study(results, runs)
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    cells = results / "cells"
    while not (cells.is_dir() and len(list(cells.glob("*.json"))) >= 2):
        assert first.poll() is None, "the study ended before it could be interrupted"
        time.sleep(0.2)
    os.killpg(first.pid, signal.SIGKILL)  # the scheduler and its workers, mid-run
    first.wait()
    finished = {path.name: (path.stat().st_mtime_ns, path.read_bytes()) for path in cells.glob("*.json")}
    assert 2 <= len(finished) < 6

    rerun = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert f"{len(finished)} done, {6 - len(finished)} to run" in rerun.stdout
    for name, (mtime, content) in finished.items():  # finished cells were skipped, not redone
        assert (cells / name).stat().st_mtime_ns == mtime and (cells / name).read_bytes() == content
    assert len(list(cells.glob("*.json"))) == 6 and not list(cells.glob("*.tmp"))

    report = subprocess.run(
        [*command[:5], "--report", "--results-folder", str(results)], capture_output=True, text=True, timeout=120
    )
    assert report.returncode == 0, report.stderr
    summary = json.loads((results / "summary.json").read_text())
    assert summary["study"] == "smoke" and len(summary["cells"]) == 6
    rules = {"ppo": {"deterministic"}, "genpo": {"random", "zero"}, "steergenpo": {"random", "zero", "steer", "validated"}}
    for cell in summary["cells"]:
        assert set(cell["eval"]) == rules[cell["method"]]
        assert cell["env_steps"] >= 2048 and cell["wall_s"] > 0
        assert all(figures["episodes"] == 2 for figures in cell["eval"].values())
        if cell["method"] == "steergenpo":
            validated = json.loads((cells / f"{cell['cell']}.json").read_text())["eval"]["validated"]
            assert validated["selected"]["rule"] in ("zero", "steer") and validated["validation"][0][:2] == [0, "zero"]
            latent_std = cell["final_latent_std"]
            assert 0 < latent_std["min"] <= latent_std["mean"] <= latent_std["max"]
            assert cell["total_env_steps"] == cell["env_steps"] + next(
                c["env_steps"] for c in summary["cells"] if c["cell"] == cell["base"]
            )
        else:
            assert cell["base"] is None and cell["total_env_steps"] == cell["env_steps"]
    assert all(set(cell["eval_at"]) == {"2048"} for cell in summary["cells"] if cell["method"] == "ppo")
    assert all(cell["cpu_model"] for cell in summary["cells"])
    assert sum(summary["cpu_models"].values()) == 6 and "not recorded" not in summary["cpu_models"]
    markdown = (results / "summary.md").read_text()
    assert "| PPO (4.096k) |" in markdown and "steer − zero" in markdown
    for figure in ("learning_curves.png", "latent_rules.png"):
        assert (results / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_final_latent_std_reads_the_actor_s_std_without_building_the_model(tmp_path):
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import PPO

    from sgpo_sb3.zoo.study_cell import final_latent_std

    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=64, policy_kwargs=dict(net_arch=[8]))
    model.policy.log_std.data = th.log(th.tensor([0.3]))
    model.save(tmp_path / "model.zip")
    assert final_latent_std(tmp_path / "model.zip") == {"mean": 0.3, "min": 0.3, "max": 0.3}


def test_cells_count_by_cpu_model_and_the_wall_time_section_says_when_models_mix():
    from sgpo_sb3.zoo.study_report import _cpu_model_lines, cpu_models

    cells = [{"cpu_model": "AMD EPYC"}, {"cpu_model": "AMD EPYC"}, {"cpu_model": "Intel Xeon"}, {}]
    assert cpu_models(cells) == {"AMD EPYC": 2, "Intel Xeon": 1, "not recorded": 1}
    assert list(cpu_models(cells)) == ["AMD EPYC", "Intel Xeon", "not recorded"]
    assert cpu_models([{"cpu_model": "AMD EPYC"}]) == {"AMD EPYC": 1}
    assert _cpu_model_lines({"AMD EPYC": 1}) == []
    (sentence,) = _cpu_model_lines(cpu_models(cells))[1:]
    assert "AMD EPYC (2 cells), Intel Xeon (1 cell), not recorded (1 cell)" in sentence


def test_iqm_only_where_trimming_removes_seeds():
    from sgpo_sb3.zoo.study_report import _aggregate, iqm

    three = _aggregate([1.0, 2.0, 30.0])  # 25% of 3 seeds trims none: the IQM would be the mean, so none is given
    assert "iqm" not in three and three["mean"] == pytest.approx(11.0)
    assert iqm([1.0, 2.0, 3.0, 10.0]) == pytest.approx(2.5)
    five = _aggregate([1.0, 2.0, 3.0, 4.0, 100.0])  # one seed trimmed at each end
    assert five["iqm"] == pytest.approx(3.0) and five["mean"] == pytest.approx(22.0)


@pytest.mark.parametrize("values", [[1.0, 2.0, 4.0], [1.0, 2.0, 3.0, 5.0, 9.0]])
def test_mean_interval_is_the_student_t_interval_of_the_mean(values):
    from scipy.stats import t

    from sgpo_sb3.zoo.study_report import _aggregate, mean_interval

    low, high = _aggregate(values)["mean_ci95"]
    assert low <= np.mean(values) <= high and mean_interval(values) == (low, high)
    reference = t.interval(0.95, len(values) - 1, loc=np.mean(values), scale=np.std(values, ddof=1) / np.sqrt(len(values)))
    assert (low, high) == pytest.approx(reference)
    assert mean_interval(values[:2]) is None and mean_interval([3.0, 3.0, 3.0]) == (3.0, 3.0)


def test_probability_of_improvement_over_pairs_of_seeds():
    from sgpo_sb3.zoo.study_report import probability_of_improvement

    assert probability_of_improvement([3.0, 4.0], [1.0, 2.0]) == 1.0
    assert probability_of_improvement([1.0, 4.0], [2.0, 3.0]) == 0.5
    assert probability_of_improvement([2.0], [2.0]) == 0.5  # a tie counts one half


def test_time_to_the_ppo_return_is_per_seed():
    """Two GenPO seeds on different clocks: the slow one reaches the PPO's final return at 300 s, the fast one never.
    A seed-mean curve would report the fast seed's end, where only the slow seed is still running."""
    from sgpo_sb3.zoo.study_report import time_to_reference

    def cell(method, seed, wall, returns):
        config = {"n_timesteps": 100}
        curve = {"env_steps": [10 * (i + 1) for i in range(len(wall))], "wall_s": wall, "return": returns}
        return {"method": method, "task": "T", "seed": seed, "settings": {}, "config": config, "curve": curve}

    cells = [
        cell("ppo", 0, [10.0, 20.0], [50.0, 100.0]),
        cell("ppo", 1, [10.0, 20.0], [50.0, 100.0]),
        cell("genpo", 0, [100.0, 200.0, 300.0], [20.0, 60.0, 120.0]),
        cell("genpo", 1, [10.0, 20.0], [30.0, 40.0]),
    ]
    found = time_to_reference(cells)["T"]
    assert found["reference"] == "PPO (0.1k)" and found["target_return"] == 100.0
    assert found["wall_s"]["GenPO (0.1k)"] == {"per_seed": [300.0, None], "reached": 1, "seeds": 2, "mean": 300.0}
    assert found["wall_s"]["PPO (0.1k)"]["per_seed"] == [20.0, 20.0]


def test_cells_selects_by_name_with_each_stage_two_cell_s_base():
    from sgpo_sb3.zoo.scheduler import select_cells

    study = load_study(SMOKE)
    names = [cell.name for cell in select_cells(study, ["*__steergenpo__seed1"])]
    assert names == ["Pendulum-v1__genpo__seed1", "Pendulum-v1__steergenpo__seed1"]  # its base comes with it
    assert [c.name for c in select_cells(study, ["*__ppo__*"])] == ["Pendulum-v1__ppo__seed0", "Pendulum-v1__ppo__seed1"]
    assert select_cells(study, []) == list(study.cells)
    with pytest.raises(StudyError, match="'Humanoid-v5__\\*'\\] match no cell"):
        select_cells(study, ["*__ppo__*", "Humanoid-v5__*"])


def test_a_cells_pattern_that_matches_nothing_is_refused_before_anything_is_written(tmp_path, capsys):
    folders = ["--results-folder", str(tmp_path / "results"), "--runs-folder", str(tmp_path / "runs")]
    assert main(["study", str(SMOKE), "--cells", "Hopper*", *folders]) == 2
    assert "match no cell" in capsys.readouterr().err
    assert not (tmp_path / "results").exists() and not (tmp_path / "runs").exists()
    assert main(["study", str(SMOKE), "--report", "--cells", "*", *folders]) == 2
    assert "--cells selects cells to run" in capsys.readouterr().err


def _cell(method, seed, n_timesteps, eval_, eval_at=None, base_n_timesteps=None):
    return {
        "task": "T",
        "method": method,
        "seed": seed,
        "settings": {},
        "config": {"n_timesteps": n_timesteps},
        "eval": {rule: {"mean": value} for rule, value in eval_.items()},
        "eval_at": {steps: {"deterministic": {"mean": v}} for steps, v in (eval_at or {}).items()},
        "base_n_timesteps": base_n_timesteps,
    }


def test_claims_are_judged_by_one_rule_at_equal_budgets():
    """zero > random holds on every seed; steer - zero straddles 0 (not shown); GenPO-zero is compared with PPO's
    1k-step evaluation (its eval_at), SteerGenPO with PPO's final 1.5k; the rl-zoo3 PPO has two seeds: too few."""
    from sgpo_sb3.zoo.study_report import claims

    cells = []
    for seed, (random, zero, steer) in enumerate([(1.0, 5.0, 9.0), (2.0, 6.0, 3.0), (1.5, 7.0, 8.0)]):
        cells.append(_cell("genpo", seed, 1000, {"random": random, "zero": zero}))
        cells.append(_cell("steergenpo", seed, 500, {"random": random, "zero": zero, "steer": steer}, base_n_timesteps=1000))
        cells.append(_cell("ppo", seed, 1500, {"deterministic": 20.0 + seed}, {"1000": 10.0 + seed}))
    cells += [_cell("ppo_zoo", seed, 1500, {"deterministic": 0.0}, {"1000": 0.0}) for seed in (0, 1)]
    by_claim = {entry["claim"]: entry for entry in claims(cells)}
    assert by_claim["GenPO: zero > random"]["verdict"] == "holds" and by_claim["GenPO: zero > random"]["wins"] == 3
    steer = by_claim["SteerGenPO (1k+0.5k): steer > zero"]
    assert steer["wins"] == 2 and steer["difference"] == pytest.approx(2 / 3) and steer["verdict"] == "not shown"
    assert steer["variant"] == "SteerGenPO (1k+0.5k)" and by_claim["GenPO: zero > random"]["variant"] is None
    genpo_vs_ppo = by_claim["GenPO-zero > PPO (1k)"]
    assert genpo_vs_ppo["difference"] == pytest.approx(6.0 - 11.0) and genpo_vs_ppo["verdict"] == "reversed"
    assert by_claim["SteerGenPO (1k+0.5k) > PPO (1.5k)"]["difference"] == pytest.approx(20 / 3 - 21.0)
    assert by_claim["GenPO-zero > PPO rl-zoo3 (1k)"]["verdict"] == "too few seeds"
    assert len(by_claim) == 6


def test_claims_of_two_studies_at_other_budgets_meet_on_their_orderings():
    """The held-out and the earlier study judge the same orderings at their own budgets: one row per (ordering, task),
    each study's verdict in its column, a dash where a study has no such cells (the earlier one ran no rl-zoo3 PPO)."""
    from sgpo_sb3.zoo.study_report import claims, claims_side_by_side

    def study(budget, zero_gain, with_zoo):
        cells = []
        for seed in range(3):
            cells.append(_cell("genpo", seed, budget, {"random": 1.0, "zero": 1.0 + zero_gain + seed}))
            cells.append(_cell("ppo", seed, budget, {"deterministic": 5.0}))
            if with_zoo:
                cells.append(_cell("ppo_zoo", seed, budget, {"deterministic": 50.0}))
        return claims(cells)

    held_out, earlier = study(1_000_000, 2.0, True), study(100_000, -9.0, False)
    assert {e["ordering"] for e in held_out} == {"zero > random", "GenPO-zero > PPO", "GenPO-zero > PPO rl-zoo3"}
    rows = [line.split(" | ") for line in claims_side_by_side([("heldout", held_out), ("earlier", earlier)]).splitlines()]
    table = {(row[0].lstrip("| "), row[1]): row[2:] for row in rows if len(row) == 4 and row[1] == "T"}
    assert table["zero > random", "T"][0].endswith("3/3: **holds**")
    assert table["zero > random", "T"][1].endswith("0/3: **reversed** |")
    assert table["GenPO-zero > PPO", "T"][0].startswith("-1.000 [")  # zero 3, 4, 5 against 5.0
    assert table["GenPO-zero > PPO rl-zoo3", "T"][1] == "– |"


@pytest.mark.slow  # reports the committed held-out cells and draws their figures
def test_report_beside_another_study_writes_claims_md_and_refuses_a_study_without_results(tmp_path, capsys, monkeypatch):
    """The committed held-out cells reported into a copy, beside the committed paper_tables cells; a study whose
    results folder is missing is refused by name before any file of the report is rewritten."""
    import shutil

    root = SMOKE.parents[1]
    monkeypatch.chdir(root)  # --beside finds the other study's results in docs/results/<study>
    results = tmp_path / "heldout"
    shutil.copytree(root / "docs" / "results" / "heldout", results, ignore=shutil.ignore_patterns("*.png", "claims.md"))
    (results / "summary.md").write_text("untouched")
    report = ["study", "studies/heldout.yml", "--report", "--results-folder", str(results)]
    assert main([*report, "--beside", "studies/smoke.yml"]) == 2
    assert "docs/results/smoke holds no results of studies/smoke.yml" in capsys.readouterr().err
    assert (results / "summary.md").read_text() == "untouched" and not (results / "claims.md").exists()
    assert main([*report, "--beside", "studies/paper_tables.yml"]) == 0
    claims_md = (results / "claims.md").read_text()
    assert "| steer > zero | Hopper-v5 |" in claims_md and "`heldout` beside `paper_tables`" in claims_md
    assert main(["study", "studies/heldout.yml", "--beside", "studies/paper_tables.yml"]) == 2
    assert "--beside applies to --report" in capsys.readouterr().err


def test_a_curve_band_breaks_where_no_seed_s_range_reaches():
    """Two seeds on disjoint wall-time ranges: the band follows each inside its range and is NaN between them, so the
    plotted line does not join the first seed's end to the second's start."""
    from sgpo_sb3.zoo.study_report import _curve_band

    curves = [{"wall_s": [0.0, 10.0], "return": [0.0, 10.0]}, {"wall_s": [20.0, 30.0], "return": [5.0, 5.0]}]
    grid, mean, low, high = _curve_band(curves, "wall_s", points=31)
    assert np.allclose(mean[grid <= 10], grid[grid <= 10]) and np.allclose(mean[grid >= 20], 5.0)
    assert np.isnan(mean[(grid > 10) & (grid < 20)]).all() and np.isnan(low[15]) and np.isnan(high[15])


def test_latent_rules_pair_steer_with_zero_and_give_each_rule_s_episode_spread():
    """steer - zero per seed on the same base; each rule's spread over one seed's episodes, averaged over seeds."""
    from sgpo_sb3.zoo.study_report import latent_rule_pairs

    cells = [
        _cell("steergenpo", seed, 500, {"random": 0.0, "zero": zero, "steer": steer}, base_n_timesteps=1000)
        for seed, (zero, steer) in enumerate([(10.0, 12.0), (20.0, 19.0)])
    ]
    for cell, (zero_std, steer_std) in zip(cells, [(8.0, 1.0), (4.0, 3.0)]):
        cell["eval"]["zero"]["std"], cell["eval"]["steer"]["std"] = zero_std, steer_std
    gain = latent_rule_pairs(cells)["SteerGenPO (1k+0.5k)"]["T"]["steer_minus_zero"]
    assert gain["per_seed"] == {"0": 2.0, "1": -1.0} and gain["wins"] == 1
    assert gain["zero_episode_std"] == 6.0 and gain["steer_episode_std"] == 2.0


def test_summary_md_gives_each_finished_cell_s_score_by_seed():
    """One table per task: a row per seed, a column per method, a dash where that seed's cell has not finished."""
    from sgpo_sb3.zoo.study_report import _per_seed_lines, final_return_table

    cells = [_cell("genpo", seed, 1000, {"random": seed - 99.0, "zero": seed - 90.0}) for seed in (100, 101)]
    cells.append(_cell("ppo", 101, 1500, {"deterministic": 30.4}))
    lines = _per_seed_lines(final_return_table(cells), ["T", "absent"])
    header = next(line for line in lines if line.startswith("| T, seed |"))
    assert header == "| T, seed | GenPO-zero (1k) | GenPO-random (1k) | PPO (1.5k) |"
    assert "| 100 | 10.0 | 1.0 | – |" in lines and "| 101 | 11.0 | 2.0 | 30.4 |" in lines
    assert not any("absent" in line for line in lines)


def test_latent_rules_give_the_final_latent_std_only_where_every_seed_recorded_it():
    from sgpo_sb3.zoo.study_report import latent_rule_pairs

    def steer_cell(task, seed, latent_std):
        cell = _cell("steergenpo", seed, 500, {"random": 1.0, "zero": 2.0, "steer": 3.0}, base_n_timesteps=1000)
        cell["task"], cell["final_latent_std"] = task, latent_std
        for figures in cell["eval"].values():
            figures["std"] = 0.5
        return cell

    cells = [steer_cell("A", 0, {"mean": 0.2}), steer_cell("A", 1, {"mean": 0.4})]
    cells += [steer_cell("B", 0, {"mean": 0.2}), steer_cell("B", 1, None)]  # a cell from before it was recorded
    (table,) = latent_rule_pairs(cells).values()
    assert table["A"]["final_latent_std"] == pytest.approx(0.3) and table["B"]["final_latent_std"] is None


@pytest.mark.slow
def test_a_cell_another_study_holds_is_waited_for_not_failed(tmp_path, monkeypatch, capsys):
    """A second study meets a cell the first holds (its lock): it waits and tries again, and the stage-2 cell on that
    base is not skipped."""
    import builtins
    import threading

    from sgpo_sb3.zoo import scheduler
    from sgpo_sb3.zoo.study import cell_result_path
    from sgpo_sb3.zoo.study_cell import cell_lock

    monkeypatch.setattr(scheduler, "IN_USE_RETRY_S", 0.5)
    study = load_study(SMOKE)
    base = next(c for c in study.cells if c.method == "genpo" and c.seed == 0)
    runs, results = tmp_path / "runs", tmp_path / "results"
    held, release = threading.Event(), threading.Event()

    def hold() -> None:
        with cell_lock(base.run_folder(runs)):
            held.set()
            release.wait(60)

    def reported(*args, **kwargs) -> None:  # the "other study" lets go once this one has said it waits
        builtins.print(*args, **kwargs)
        if args and "is in use by another study" in str(args[0]):
            release.set()

    monkeypatch.setattr(scheduler, "print", reported, raising=False)
    holder = threading.Thread(target=hold)
    holder.start()
    held.wait(60)
    failed = scheduler.run_study(SMOKE, 1, runs, results, only=["Pendulum-v1__steergenpo__seed0"])
    holder.join()
    out = capsys.readouterr().out
    assert failed == 0 and "is in use by another study; trying again" in out and "skipped" not in out
    assert cell_result_path(results, base).is_file()
    assert cell_result_path(results, next(c for c in study.cells if c.base == base)).is_file()


def test_the_validated_stage_two_is_paired_with_its_zero_latent_and_judged_beside_the_last_model():
    from sgpo_sb3.zoo.study_report import _validated_lines, claims, latent_rule_pairs

    cells = []
    for seed, (zero, steer, validated) in enumerate([(10.0, 8.0, 10.0), (20.0, 25.0, 26.0), (30.0, 31.0, 33.0)]):
        cell = _cell(
            "steergenpo",
            seed,
            500,
            {"random": 0.0, "zero": zero, "steer": steer, "validated": validated},
            base_n_timesteps=1000,
        )
        for rule in cell["eval"]:
            cell["eval"][rule]["std"] = 1.0
        cell["eval"]["validated"]["selected"] = {"steps": 0, "rule": "zero"} if seed == 0 else {"steps": 400, "rule": "steer"}
        cells.append(cell)
    entry = latent_rule_pairs(cells)["SteerGenPO (1k+0.5k)"]["T"]
    assert entry["validated_minus_zero"]["per_seed"] == {"0": 0.0, "1": 6.0, "2": 3.0}
    assert entry["validated_minus_zero"]["wins"] == 2 and entry["validated"]["mean"] == pytest.approx(23.0)
    orderings = [c["ordering"] for c in claims(cells)]
    assert orderings.count("validated > zero") == 1 and orderings.count("steer > zero") == 1
    lines = "\n".join(_validated_lines({"latent_rules": latent_rule_pairs(cells)}, ["T"]))
    assert "0: zero, 1: 0.4k, 2: 0.4k" in lines and "| 2/3 |" in lines


def test_a_cell_is_evaluated_under_the_env_wrapper_its_run_trained_with(tmp_path):
    """A zoo entry's ``env_wrapper`` (e.g. FrankaKitchen's FlattenObservation) is part of the task: the cell's
    evaluation episodes run under the one its run recorded."""
    from types import SimpleNamespace

    from sgpo_sb3.zoo.runs import recorded_env_wrapper
    from sgpo_sb3.zoo.study_cell import _rule_figures

    config = tmp_path / "run" / "Pendulum-v1" / "config.yml"
    config.parent.mkdir(parents=True)
    config.write_text(  # as rl-zoo3 writes it
        "!!python/object/apply:collections.OrderedDict\n"
        "- - - env_wrapper\n    - - gymnasium.wrappers.ClipReward:\n          min_reward: -1.0\n          max_reward: 0.0\n"
    )
    cell, study = SimpleNamespace(task="Pendulum-v1"), SimpleNamespace(episodes=2, eval_seed=0, eval_env_kwargs={})
    still = lambda obs: np.zeros(1, dtype=np.float32)  # noqa: E731
    clipped = _rule_figures(still, cell, study, recorded_env_wrapper(tmp_path / "run"))
    plain = _rule_figures(still, cell, study, recorded_env_wrapper(tmp_path / "plain"))  # no config: no wrapper
    assert -200.0 <= clipped["mean"] < 0.0 and plain["mean"] < clipped["mean"]


def test_a_study_s_eval_env_kwargs_build_each_evaluation_episode_s_env(tmp_path):
    """``eval_env_kwargs`` (e.g. a legged task's full command ranges where its training follows a curriculum) build
    the env of every evaluation episode of the task's cells, and are part of the spec (the fingerprint) and of the
    evaluation protocol a run folder caches."""
    from types import SimpleNamespace

    from sgpo_sb3.zoo.study_cell import _rule_figures

    study = load_study(write_study(tmp_path, eval_env_kwargs={"Pendulum-v1": {"g": 0.0}}))
    assert study.eval_env_kwargs == {"Pendulum-v1": {"g": 0.0}} and study.spec["eval_env_kwargs"] == study.eval_env_kwargs
    assert study.fingerprint() != load_study(write_study(tmp_path)).fingerprint()
    cell = SimpleNamespace(task="Pendulum-v1")
    still = lambda obs: np.zeros(1, dtype=np.float32)  # noqa: E731
    weightless = _rule_figures(still, cell, study, None)
    earthly = _rule_figures(
        still, cell, SimpleNamespace(episodes=study.episodes, eval_seed=study.eval_seed, eval_env_kwargs={}), None
    )
    # the same start states: without gravity the pendulum stays where it starts, with it it swings through the bottom
    assert weightless["returns"] != earthly["returns"]
