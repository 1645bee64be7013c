"""Did steering help? Stage 2 judged on validation start states, and the winner kept.

Stage 2 gives no guarantee that the deployed controller a = D(s, mu(s)) beats the frozen base's zero latent
a = D(s, 0): PPO optimises the *stochastic* latent policy's return, its deterministic mean can be worse, and
one seed's stage 2 can end below where it started. So the candidates are compared on the same validation
episodes (reset seeds ``VALIDATION_SEED + i``, a range no evaluation of sgpo uses):

- step 0: the base's zero-latent controller (under ``LatentWarmStart``, mu = 0: where stage 2 starts);
- every checkpoint k: the deterministic steered controller with that checkpoint's latent actor.

The candidate with the highest mean validation return is deployed (ties go to the earlier one, so the zero
latent wins a tie); when that is step 0, the controller's rule is ``"zero"``. The figures that decide it are
the validation table (``validation.json``); they are in-sample for the choice, so a claim about the selected
controller needs episodes of its own (``sgpo eval``, the studies' evaluation seeds).
"""

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

VALIDATION_SEED = 900_000  # validation episode i resets with seed VALIDATION_SEED + i
MAX_VALIDATION_EPISODES = 1000
DEFAULT_VALIDATION_EPISODES = 10
VALIDATION_FILE = "validation.json"

Controller = Callable[[np.ndarray], np.ndarray]


def rollout_episodes(controller: Controller, env: gym.Env, episodes: int, seed: int) -> tuple[list[float], list[float]]:
    """(return, mean ||a_t - a_{t-1}||^2) of each of ``episodes`` episodes of ``controller`` on raw observations;
    episode i is reset with seed ``seed + i``, so every controller meets the same start states."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    returns, smoothness = [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, previous, jumps, done = 0.0, None, [], False
        while not done:
            action = controller(obs)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            if previous is not None:
                jumps.append(float(np.sum((action - previous) ** 2)))
            previous, done = action, terminated or truncated
        returns.append(total)
        smoothness.append(float(np.mean(jumps)) if jumps else 0.0)
    return returns, smoothness


@dataclass(frozen=True)
class ValidationEntry:
    """One candidate: the controller at ``steps`` stage-2 env steps under ``rule`` (``"zero"`` at step 0, else
    ``"steer"``) and its validation returns."""

    steps: int
    rule: str
    mean_return: float
    returns: tuple[float, ...]


def validation_entry(steps: int, rule: str, controller: Controller, env: gym.Env, episodes: int, seed: int) -> ValidationEntry:
    returns = rollout_episodes(controller, env, episodes, seed)[0]
    return ValidationEntry(steps, rule, float(np.mean(returns)), tuple(round(r, 4) for r in returns))


def select(entries: list[ValidationEntry]) -> ValidationEntry:
    """The candidate with the highest mean validation return; the earliest of equals (step 0 first)."""
    if not entries:
        raise ValueError("no validation entries to select from")
    ordered = sorted(entries, key=lambda entry: entry.steps)
    return max(ordered, key=lambda entry: entry.mean_return)  # max keeps the first of equal keys


def validation_table(entries: list[ValidationEntry], episodes: int, seed: int) -> dict[str, Any]:
    """The JSON form of a validation (``validation.json``): every candidate, the zero latent's return, the winner and
    whether steering beat the zero latent."""
    winner = select(entries)
    zero = next((entry for entry in entries if entry.rule == "zero"), None)
    return {
        "episodes": episodes,
        "seeds": [seed, seed + episodes - 1],
        "zero_latent_return": None if zero is None else zero.mean_return,
        "entries": [{**asdict(entry), "returns": list(entry.returns)} for entry in sorted(entries, key=lambda e: e.steps)],
        "selected": {"steps": winner.steps, "rule": winner.rule, "mean_return": winner.mean_return},
        "steering_helped": winner.rule == "steer",
    }


def verdict_line(table: dict[str, Any]) -> str:
    """One plain sentence: did steering beat the zero latent on validation, and what is deployed."""
    selected, zero = table["selected"], table["zero_latent_return"]
    where = f"on {table['episodes']} validation episodes (seeds {table['seeds'][0]}..{table['seeds'][1]})"
    if table["steering_helped"]:
        gain = "" if zero is None else f" by {selected['mean_return'] - zero:+.2f} return"
        return f"steering beat the zero latent {where}{gain}: the controller deployed is the one at {selected['steps']} steps"
    return (
        f"steering did NOT beat the zero latent {where}: no checkpoint's steered controller scored above "
        f"{selected['mean_return']:.2f}; the controller deployed uses the zero latent (the frozen base)"
    )


def format_validation(table: dict[str, Any]) -> str:
    lines = [f"{'steps':>9} {'rule':<6} {'validation return':>18}"]
    for entry in table["entries"]:
        mark = "  <- selected" if entry["steps"] == table["selected"]["steps"] else ""
        lines.append(f"{entry['steps']:>9} {entry['rule']:<6} {entry['mean_return']:>18.2f}{mark}")
    return "\n".join(lines)


class SteerValidation(BaseCallback):
    """Stage 2 that checks itself, for Python users: at the start of training (the zero latent) and every
    ``eval_freq`` calls of ``env.step``, run the deterministic controller on the validation episodes of
    ``make_env()``'s env, and keep the best latent actor's parameters. After ``learn``, ``table`` is the
    validation table and :meth:`controller` the deployed SteerGenPO (the winner; rule ``"zero"`` if step 0 won).

    :param make_env: builds one env of the original task (raw observations, the base's action space)
    :param eval_freq: validate every this many ``env.step`` calls of the training VecEnv (each is ``n_envs`` steps)
    :param episodes: validation episodes per candidate
    """

    def __init__(
        self,
        make_env: Callable[[], gym.Env],
        eval_freq: int,
        episodes: int = DEFAULT_VALIDATION_EPISODES,
        seed: int = VALIDATION_SEED,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if eval_freq < 1 or not 1 <= episodes <= MAX_VALIDATION_EPISODES:
            raise ValueError(f"eval_freq must be >= 1 and episodes in [1, {MAX_VALIDATION_EPISODES}]")
        self.make_env, self.eval_freq, self.episodes, self.seed = make_env, eval_freq, episodes, seed
        self.entries: list[ValidationEntry] = []
        self._best: dict[str, Any] | None = None
        self._env: gym.Env | None = None

    def _current(self):
        from sgpo_sb3.steer.steer_genpo import SteerGenPO
        from sgpo_sb3.steer.warm_start import find_latent_steering

        latent_env = find_latent_steering(self.training_env)
        if latent_env is None:
            raise ValueError("SteerValidation needs a LatentSteerVecEnv in the training env")
        steering = latent_env.steering
        return SteerGenPO(
            base=steering.generator,
            latent=self.model.policy,  # a Gaussian ActorCriticPolicy: checked by SteerGenPO
            base_normalization=latent_env.base_normalization,
            latent_normalization=self.model.get_vec_normalize_env(),
            latent_bound=steering.latent_bound,
            device=self.model.device,
        )

    def _validate(self, steps: int, rule: str) -> None:
        import copy

        controller = self._current()
        controller.latent_rule = rule
        assert self._env is not None
        entry = validation_entry(
            steps, rule, lambda obs: controller.predict(obs, deterministic=True)[0], self._env, self.episodes, self.seed
        )
        self.entries.append(entry)
        if select(self.entries) is entry:
            self._best = {"entry": entry, "controller": copy.deepcopy(controller)}
        self.model.policy.set_training_mode(True)  # SteerGenPO froze the live policy for inference
        self.model.policy.requires_grad_(True)
        if self.verbose:
            print(f"validation at {steps} steps ({rule}): {entry.mean_return:.2f}")

    def _on_training_start(self) -> None:
        self._env = self.make_env()
        if not self.entries:
            self._validate(self.num_timesteps, "zero")

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq == 0:
            self._validate(self.num_timesteps, "steer")
        return True

    def _on_training_end(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None

    @property
    def table(self) -> dict[str, Any]:
        return validation_table(self.entries, self.episodes, self.seed)

    def controller(self):
        """The winner as a SteerGenPO (a copy taken when it was validated)."""
        if self._best is None:
            raise ValueError("SteerValidation has validated nothing yet (call learn first)")
        return self._best["controller"]
