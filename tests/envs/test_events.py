"""The disturbed velocity tasks: events and observation noise against their definitions, seeded reproducibility, the
env checkers, and the noise-free tasks unchanged."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sgpo_envs  # noqa: F401  (registers the tasks)
from sgpo_envs.tasks.events import EventTerm, UniformNoise, apply_push, push_by_adding_velocity
from sgpo_envs.tasks.robots import MJLAB_OBSERVATION_NOISE

H1 = "sgpo_envs/Velocity-Flat-H1-v1"
G1 = "sgpo_envs/Velocity-Flat-G1-Legs-v2"


def clean_observation(env) -> np.ndarray:
    return np.concatenate([term.func(env) for term in env.observation_terms], dtype=np.float32)


def test_a_push_adds_the_velocity_it_says_and_stays_in_its_range():
    env = gym.make(H1).unwrapped
    env.reset(seed=0)
    before = env.data.qvel[0:3].copy()
    record = apply_push(env, [0.3, -0.2, 0.0])
    assert np.allclose(env.data.qvel[0:3], before + np.array([0.3, -0.2, 0.0]))
    assert record["after"] == env.data.qvel[0:3].tolist()
    pushes = []
    for _ in range(400):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if "push_robot" in info.get("events", {}):
            pushes.append(info["events"]["push_robot"])
        if terminated or truncated:
            env.reset()
    assert pushes, "no push in 8 s of pushes every 1-3 s"
    for push in pushes:
        assert all(abs(v) <= 0.5 for v in push["delta"][:2]) and push["delta"][2] == 0.0
        assert np.allclose(np.subtract(push["after"], push["before"]), push["delta"])


def test_event_params_replace_a_terms_parameters_and_are_checked():
    rough_push = {"push_robot": {"velocity_range": {"x": (-1.0, 1.0), "y": (0.9, 1.0)}}}
    env = gym.make(H1, events=["push_robot"], event_params=rough_push).unwrapped
    assert env.robot.events["push_robot"].params["velocity_range"]["x"] == (-0.5, 0.5)  # the spec itself unchanged
    env.reset(seed=0)
    pushes = []
    for _ in range(300):
        info = env.step(np.zeros(env.action_space.shape))[4]
        pushes += [info["events"]["push_robot"]["delta"]] if "push_robot" in info.get("events", {}) else []
    assert pushes and all(-1.0 <= dx <= 1.0 and 0.9 <= dy <= 1.0 for dx, dy, _ in pushes)
    with pytest.raises(ValueError, match="does not run"):
        gym.make(H1, events=["foot_friction"], event_params=rough_push)
    with pytest.raises(ValueError, match="no parameter"):
        gym.make(H1, event_params={"push_robot": {"speed": 1.0}})
    for bad in ((1.0, -1.0), (float("nan"), 1.0)):
        with pytest.raises(ValueError, match="finite ranges"):
            gym.make(H1, event_params={"push_robot": {"velocity_range": {"x": bad}}})


def test_pushes_come_every_one_to_three_seconds():
    env = gym.make(H1, events=["push_robot"]).unwrapped
    env.reset(seed=1)
    times, steps = [], 0
    for _ in range(600):
        steps += 1
        if "push_robot" in env.step(env.action_space.sample() * 0.0)[4].get("events", {}):
            times.append(steps * env.dt)
    gaps = np.diff([0.0, *times])
    assert len(times) >= 4 and np.all(gaps >= 1.0 - 1e-9) and np.all(gaps <= 3.0 + env.dt + 1e-9)


@pytest.mark.parametrize("task", [H1, G1])
@pytest.mark.parametrize("scale", [1.0, 2.0])
def test_noise_has_its_stated_range_on_the_noisy_terms_and_none_on_the_others(task, scale):
    env = gym.make(task, events=[], noise_scale=scale).unwrapped
    env.reset(seed=2)
    spread = {name: [] for name in env.observation_slices}
    for _ in range(200):
        noise = env._get_obs() - clean_observation(env)  # the same state, twice: the difference is the noise alone
        for name, where in env.observation_slices.items():
            spread[name].append(noise[where])
    for name, values in spread.items():
        values = np.concatenate(values)
        if name in MJLAB_OBSERVATION_NOISE:
            low, high = scale * MJLAB_OBSERVATION_NOISE[name].low, scale * MJLAB_OBSERVATION_NOISE[name].high
            tolerance = 1e-5 * max(1.0, high)  # float32 rounding of the observation
            assert values.min() >= low - tolerance and values.max() <= high + tolerance, name
            assert values.min() < low + 0.1 * (high - low) and values.max() > high - 0.1 * (high - low), name  # fills it
        else:
            assert np.all(values == 0.0), name


def test_no_noise_at_scale_zero():
    env = gym.make(H1, noise_scale=0.0).unwrapped
    obs, _ = env.reset(seed=3)
    assert np.array_equal(obs, clean_observation(env))


@pytest.mark.parametrize("task, geoms", [(H1, ("left_foot1", "right_foot3")), (G1, ("left_foot", "right_foot"))])
def test_foot_friction_lands_in_the_model(task, geoms):
    env = gym.make(task).unwrapped
    _, info = env.reset(seed=4)
    drawn = info["events"]["foot_friction"]["friction"]
    model = env.model
    for name in geoms:
        geom = model.geom(name).id
        assert 0.3 <= drawn[name] <= 1.2 and model.geom_friction[geom, 0] == pytest.approx(drawn[name])
        assert model.geom_priority[geom] > model.geom_priority[model.geom("floor").id]  # the foot's friction is the contact's
        floor = model.geom("floor").id
        pairs = ((model.pair_geom1 == geom) & (model.pair_geom2 == floor)) | (
            (model.pair_geom2 == geom) & (model.pair_geom1 == floor)
        )
        assert np.allclose(model.pair_friction[pairs, 0:2], drawn[name])  # G1's feet collide through explicit pairs
        assert pairs.any() or model.npair == 0
    assert "foot_friction" not in env.reset(seed=5)[1].get("events", {})  # a startup event: once per env


def test_the_reset_event_moves_and_turns_the_base_by_what_it_records():
    env = gym.make(H1).unwrapped
    _, info = env.reset(seed=6)
    pose = info["events"]["reset_base"]
    assert abs(pose["x"]) <= 0.5 and abs(pose["y"]) <= 0.5 and abs(pose["yaw"]) <= math.pi
    assert env.data.qpos[0] == pytest.approx(env.default_qpos[0] + pose["x"])
    assert env.data.qpos[1] == pytest.approx(env.default_qpos[1] + pose["y"])
    assert env._base_yaw() == pytest.approx(pose["yaw"], abs=1e-6)
    assert np.linalg.norm(env.data.qpos[3:7]) == pytest.approx(1.0)


@pytest.mark.parametrize("task", [H1, G1])
def test_seeded_episodes_replay_with_their_events_and_noise(task):
    def episode(env):
        obs, info = env.reset(seed=7)
        trace = [obs, info.get("events")]
        for _ in range(150):
            obs, reward, terminated, truncated, info = env.step(np.full(env.action_space.shape, 0.1, dtype=np.float32))
            trace += [obs, reward, info.get("events")]
            if terminated or truncated:
                break
        return trace

    first, second = gym.make(task), gym.make(task)
    a, b, again = episode(first), episode(second), episode(first)  # two envs alike; one env reset to the seed again
    for x, y in ((a, b), (a[2:], again[2:])):
        assert len(x) == len(y)
        for u, v in zip(x, y):
            assert np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v


@pytest.mark.parametrize("task", [H1, G1])
def test_both_env_checkers_pass(task):
    check_env(gym.make(task).unwrapped, skip_render_check=True)
    sb3_check_env(gym.make(task), warn=False)


@pytest.mark.parametrize("v0, disturbed", [("sgpo_envs/Velocity-Flat-H1-v0", H1), ("sgpo_envs/Velocity-Flat-G1-Legs-v1", G1)])
def test_the_noise_free_task_is_the_disturbed_one_with_everything_off(v0, disturbed):
    plain, quiet = gym.make(v0), gym.make(disturbed, events=[], noise_scale=0.0)
    assert plain.unwrapped.robot.events == {} and plain.unwrapped.robot.observation_noise == {}
    for env_a, env_b in ((plain, quiet),):
        obs_a, _ = env_a.reset(seed=8)
        obs_b, _ = env_b.reset(seed=8)
        assert np.array_equal(obs_a, obs_b)
        rng = np.random.default_rng(0)
        for _ in range(100):
            action = rng.uniform(-1, 1, env_a.action_space.shape).astype(np.float32)
            step_a, step_b = env_a.step(action), env_b.step(action)
            assert np.array_equal(step_a[0], step_b[0]) and step_a[1] == step_b[1]
            if step_a[2] or step_a[3]:
                break


def test_bad_event_and_noise_settings_are_refused():
    with pytest.raises(ValueError, match="unknown event"):
        gym.make(H1, events=["earthquake"])
    for scale in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="noise_scale"):
            gym.make(H1, noise_scale=scale)
    with pytest.raises(ValueError, match="interval_range_s"):
        EventTerm(push_by_adding_velocity, "interval", None, {"velocity_range": {}})
    with pytest.raises(ValueError, match="mode"):
        EventTerm(push_by_adding_velocity, "sometimes")
    with pytest.raises(ValueError, match="low <= high"):
        UniformNoise(1.0, -1.0)
