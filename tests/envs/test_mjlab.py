"""MjlabVecEnv and the mjlab tasks on MuJoCo Warp's CPU device (with mjlab installed, scripts/setup.sh --mjlab).

Slow: Warp compiles its kernels on first use (about 40 s per task on a fresh machine, cached afterwards) and a CPU
step of 4 simulations takes 5-15 ms, so these run in the slow step of ``.ci/run``.
"""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import SMALL_POLICY
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

import sgpo_envs  # noqa: F401  (registers the mjlab ids with Gymnasium)
from sgpo_envs import LatentSteerVecEnv, MjlabVecEnv
from sgpo_envs.mjlab_vec_env import load_task_config, mjlab_available
from sgpo_envs.tasks import MJLAB_TASKS
from sgpo_sb3 import GenPO, SteerGenPO

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not mjlab_available(), reason="mjlab is not installed (bash scripts/setup.sh --mjlab)"),
]

CARTPOLE = "Mjlab-Cartpole-Balance"
G1 = "Mjlab-Velocity-Flat-Unitree-G1"


def short_episodes(task_id: str, steps: int, num_envs: int = 4, seed: int = 0) -> MjlabVecEnv:
    """``task_id`` with ``steps``-step episodes (its time-out comes within a test)."""
    cfg = load_task_config(task_id, num_envs, seed)
    cfg.episode_length_s = steps * cfg.sim.mujoco.timestep * cfg.decimation
    return MjlabVecEnv(task_id, num_envs=num_envs, seed=seed, env_cfg=cfg)


def rollout(
    env: MjlabVecEnv, steps: int, seed: int = 0
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list[list[dict]]]:
    rng = np.random.default_rng(seed)
    observations, rewards, dones, infos = [env.reset()], [], [], []
    for _ in range(steps):
        obs, reward, done, info = env.step(rng.uniform(-1, 1, (env.num_envs, *env.action_space.shape)).astype(np.float32))
        observations.append(obs)
        rewards.append(reward)
        dones.append(done)
        infos.append(info)
    return observations, rewards, dones, infos


def test_vecenv_conformance_shapes_dtypes_and_time_out_auto_reset():
    env = short_episodes(CARTPOLE, steps=6)
    assert env.num_envs == 4 and env.observation_space.shape == (5,) and env.action_space.shape == (1,)
    assert np.all(np.isfinite(env.action_space.low)) and np.all(np.isfinite(env.action_space.high))
    observations, rewards, dones, infos = rollout(env, steps=8)
    for obs, reward, done, info in zip(observations[1:], rewards, dones, infos):
        assert obs.shape == (4, 5) and obs.dtype == np.float32
        assert reward.shape == (4,) and reward.dtype == np.float32
        assert done.shape == (4,) and done.dtype == bool
        assert isinstance(info, list) and len(info) == 4
    # every simulation times out at step 6: the terminal observation is in info, the returned one starts an episode
    assert not np.any(dones[:5]) and np.all(dones[5]) and not np.any(dones[6:])
    for index, info in enumerate(infos[5]):
        assert info["TimeLimit.truncated"] is True
        terminal = info["terminal_observation"]
        assert terminal.shape == (5,) and terminal.dtype == np.float32
        assert not np.allclose(terminal, observations[6][index])
    assert all(not info for info in infos[0])
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 1), dtype=np.float32))
    assert env.get_attr("step_dt") == [env.step_dt] * 4 and env.env_is_wrapped(gym.Wrapper) == [False] * 4
    with pytest.raises(NotImplementedError, match="batched"):
        env.env_method("reset")
    env.close()


def test_a_termination_is_not_a_truncation():
    from mjlab.managers.termination_manager import TerminationTermCfg

    cfg = load_task_config(CARTPOLE, 2, seed=0)
    cfg.terminations["fell"] = TerminationTermCfg(func=lambda env: env.episode_length_buf >= 3)  # not a time-out
    env = MjlabVecEnv(CARTPOLE, num_envs=2, seed=0, env_cfg=cfg)
    _, _, dones, infos = rollout(env, steps=4)
    assert not np.any(dones[:2]) and np.all(dones[2]) and not np.any(dones[3])
    for info in infos[2]:
        assert info["TimeLimit.truncated"] is False and "terminal_observation" in info
    env.close()


def test_seeded_runs_repeat_and_other_seeds_differ():
    first = rollout(short_episodes(CARTPOLE, steps=5, seed=3), steps=7)
    second = rollout(short_episodes(CARTPOLE, steps=5, seed=3), steps=7)
    other = rollout(short_episodes(CARTPOLE, steps=5, seed=4), steps=7)
    for a, b in zip(first[0], second[0]):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(first[1], second[1]):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(first[0][0], other[0][0])
    env = short_episodes(CARTPOLE, steps=5, seed=0)
    assert env.seed(3) == [3] * 4  # one generator for all simulations
    np.testing.assert_array_equal(env.reset(), first[0][0])


def test_bad_input_gives_clear_errors():
    with pytest.raises(ValueError, match=r"unknown mjlab task 'Mjlab-Velocity-Flat-Unitree-G2'.*did you mean"):
        MjlabVecEnv("Mjlab-Velocity-Flat-Unitree-G2", num_envs=2)
    for num_envs in (0, -3, 2.5):
        with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
            MjlabVecEnv(CARTPOLE, num_envs=num_envs)
    with pytest.raises(ValueError, match="observation group 'policy'"):
        MjlabVecEnv(CARTPOLE, num_envs=1, observation_group="policy")
    with pytest.raises(ValueError, match="clip_actions"):
        MjlabVecEnv(CARTPOLE, num_envs=1, clip_actions=float("inf"))
    if not th.cuda.is_available():
        with pytest.raises(RuntimeError, match="no CUDA device"):
            MjlabVecEnv(CARTPOLE, num_envs=1, device="cuda")


def test_every_registered_id_is_an_mjlab_task():
    from mjlab.tasks.registry import list_tasks

    assert set(MJLAB_TASKS) <= set(list_tasks())


@pytest.fixture(scope="module")
def cartpole_genpo() -> GenPO:
    env = MjlabVecEnv(CARTPOLE, num_envs=4, seed=0)
    model = GenPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=2, policy_kwargs=SMALL_POLICY, seed=0)
    model.learn(128)
    return model


def test_genpo_and_ppo_train_on_mjlab(cartpole_genpo):
    assert cartpole_genpo.num_timesteps == 128 and cartpole_genpo._n_updates == 2 * 2
    assert all(th.isfinite(p).all() for p in cartpole_genpo.policy.parameters())
    ppo = PPO("MlpPolicy", MjlabVecEnv(CARTPOLE, num_envs=4, seed=0), n_steps=16, batch_size=32, n_epochs=2, seed=0)
    before = [p.detach().clone() for p in ppo.policy.parameters()]
    ppo.learn(128)
    assert ppo.num_timesteps == 128 and any(not th.equal(a, b) for a, b in zip(before, ppo.policy.parameters()))


def test_stage_two_over_mjlab_and_steergenpo_predict(cartpole_genpo):
    latent_env = VecNormalize(LatentSteerVecEnv(MjlabVecEnv(CARTPOLE, num_envs=4, seed=1), cartpole_genpo))
    assert latent_env.action_space.shape == (2,)
    latent = PPO("MlpPolicy", latent_env, n_steps=16, batch_size=32, n_epochs=2, seed=0)
    latent.learn(64)
    controller = SteerGenPO(cartpole_genpo, latent, latent_normalization=latent_env)
    env = MjlabVecEnv(CARTPOLE, num_envs=4, seed=2)
    obs = env.reset()
    actions, _ = controller.predict(obs, deterministic=True)
    assert actions.shape == (4, 1) and np.all(np.isfinite(actions))
    obs, _rewards, _, _ = env.step(actions)
    mean_z, _ = latent.predict(latent_env.normalize_obs(obs), deterministic=True)
    expected = cartpole_genpo.policy.decode(th.as_tensor(obs), th.as_tensor(mean_z)).detach().numpy()
    np.testing.assert_allclose(controller.predict(obs, deterministic=True)[0], np.clip(expected, -100, 100), atol=1e-6)


def test_g1_single_env_holds_the_commanded_velocity():
    """gym.make builds one simulation with the command protocol of `sgpo track` / `sgpo paths`."""
    env = gym.make(G1, resample_commands=False)
    obs, info = env.reset(seed=0, options={"command": (0.5, 0.0, 0.2)})
    assert obs.shape == (99,) and env.action_space.shape == (29,)
    assert info["base_position"].shape == (3,) and isinstance(info["base_yaw"], float)
    twist = env.unwrapped.vec_env.env.command_manager.get_term("twist")
    for _ in range(5):
        obs, _reward, _terminated, _truncated, info = env.step(np.zeros(29, dtype=np.float32))
        np.testing.assert_allclose(twist.vel_command_b[0].cpu().numpy(), [0.5, 0.0, 0.2], atol=1e-6)
    task = env.unwrapped
    np.testing.assert_allclose(task.command_low, [-1.0, -1.0, -0.5])
    np.testing.assert_allclose(task.command_high, [1.0, 1.0, 0.5])
    # the observation set_command returns is the last one with the command term rewritten, the rest unchanged
    command_at = task._command_slice()
    np.testing.assert_allclose(obs[command_at], [0.5, 0.0, 0.2], atol=1e-6)
    held = task.set_command(0.0, 0.3, 0.0)
    np.testing.assert_allclose(held[command_at], [0.0, 0.3, 0.0], atol=1e-6)
    np.testing.assert_array_equal(np.delete(held, np.arange(99)[command_at]), np.delete(obs, np.arange(99)[command_at]))
    obs, *_ = env.step(np.zeros(29, dtype=np.float32))
    np.testing.assert_allclose(twist.vel_command_b[0].cpu().numpy(), [0.0, 0.3, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs[command_at], [0.0, 0.3, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="outside the ranges"):
        task.set_command(0.0, 0.0, 0.8)
    with pytest.raises(ValueError, match="resample_commands=False"):
        gym.make(G1).reset(options={"command": (0.5, 0.0, 0.0)})
    env.close()


def quiet_zoo_flags(folder, steps: int) -> list[str]:
    """rl-zoo3 flags of a tiny one-thread run in ``folder``: no evaluations or progress bar, one checkpoint at its end."""
    flags = ["--seed", "0", "-f", str(folder), "--num-threads", "1", "--eval-freq", "-1", "--save-freq", str(steps)]
    return [*flags, "--no-progress", "-n", str(steps)]


def test_zoo_train_steer_and_eval_on_mjlab(tmp_path):
    """`sgpo train` / `sgpo steer` / `sgpo eval` from the zoo configs, shrunk to 4 simulations."""
    shrink = ["-params", "n_envs:4", "n_steps:16", "batch_size:32"]
    common = quiet_zoo_flags(tmp_path, 64)
    run = [sys.executable, "-m", "sgpo_sb3.cli"]
    subprocess.run([*run, "train", "--algo", "genpo", "--env", CARTPOLE, *common, *shrink], check=True, capture_output=True)
    base = tmp_path / "genpo" / f"{CARTPOLE}_1"
    assert (base / f"{CARTPOLE}.zip").is_file() and (base / "0.monitor.csv").is_file()
    steer = [*run, "steer", "--env", CARTPOLE, "--base", str(base), "--validation-episodes", "1", *common, *shrink]
    subprocess.run(steer, check=True, capture_output=True)
    steer_run = tmp_path / "steergenpo" / f"{CARTPOLE}_1"
    result = subprocess.run(
        [*run, "eval", "--env", CARTPOLE, "--run", str(steer_run), "--episodes", "1"],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "steer" in result.stdout and (steer_run / "latent_rules.json").is_file()


def test_zoo_train_track_and_follow_a_path_on_mjlab_g1(tmp_path):
    """`sgpo track` holds a command and `sgpo paths` drives the planner's commands on an mjlab velocity task (MjlabEnv's
    command protocol, the project's tasks' own)."""
    common = quiet_zoo_flags(tmp_path, 48)
    run = [sys.executable, "-m", "sgpo_sb3.cli"]
    shrink = ["-params", "n_envs:2", "n_steps:24", "batch_size:24"]
    subprocess.run([*run, "train", "--algo", "ppo", "--env", G1, *common, *shrink], check=True, capture_output=True)
    ppo_run = tmp_path / "ppo" / f"{G1}_1"
    track = [*run, "track", "--env", G1, "--run", str(ppo_run), "--command", "0.5", "0", "0", "--episodes", "1"]
    result = subprocess.run(track, check=True, capture_output=True, text=True)
    assert "base velocity: forward" in result.stdout
    tracking = json.loads((ppo_run / "command_tracking.json").read_text())
    assert tracking["command"] == [0.5, 0.0, 0.0] and tracking["episodes"] == 1 and np.isfinite(tracking["forward_velocity"])
    line = tmp_path / "line.json"
    line.write_text(json.dumps({"name": "line", "points": [[0, 0], [0.3, 0]], "time_limit_s": 1.0}))
    paths = [*run, "paths", "--env", G1, "--run", str(ppo_run), "--path-file", str(line), "--episodes", "1"]
    followed = subprocess.run([*paths, "-o", str(tmp_path / "paths")], capture_output=True, text=True)
    assert followed.returncode == 0, followed.stderr[-2000:]
    results = json.loads((tmp_path / "paths" / "path_following.json").read_text())
    (entry,) = results["results"]["line"].values()  # one controller
    episode = entry["episodes"][0]
    assert 0 <= episode["progress_pct"] <= 100 and episode["time_s"] > 0
