"""SteerGenPO: the deployable controller a = D(s, mu(s)) of a frozen GenPO and a latent PPO actor."""

from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import get_device
from stable_baselines3.common.vec_env import VecNormalize

from sgpo_sb3.common.flow.policies import GenPOPolicy
from sgpo_sb3.common.normalization import (
    Normalizer,
    ObservationNormalizer,
    check_normalizer_fits,
    flat_normalizer,
    normalize_observation,
)
from sgpo_sb3.steer.frozen_genpo import BaseSource, zip_path
from sgpo_sb3.steer.latent_mdp import LatentSteering
from sgpo_sb3.steer.observation_batch import Observation, observation_tensor, space_shape
from sgpo_sb3.steer.space_checks import check_same_space

if TYPE_CHECKING:
    from sgpo_sb3.common.export import ExportFormat


class LatentRule(str, Enum):
    """The paper's rules for the latent z fed to the frozen generator (its Table 9), in the table's order."""

    RANDOM = "random"  # z ~ N(0, sigma^2 I): GenPO-random
    ZERO = "zero"  # z = 0: GenPO-zero
    STEER = "steer"  # z = mu(s) of the stage-2 latent actor: SteerGenPO


LATENT_RULES = tuple(rule.value for rule in LatentRule)
NormalizationSource = VecNormalize | Normalizer | str | Path | None


def _load_latent_policy(latent: BaseAlgorithm | ActorCriticPolicy | str | Path, device: th.device) -> ActorCriticPolicy:
    if isinstance(latent, (str, Path)):
        from stable_baselines3 import PPO

        path = zip_path(latent)
        if not path.is_file():
            raise FileNotFoundError(f"no saved latent PPO model at {latent}")
        latent = PPO.load(path, device=device)
    policy = latent.policy if isinstance(latent, BaseAlgorithm) else latent
    if not isinstance(policy, ActorCriticPolicy) or not isinstance(policy.action_dist, DiagGaussianDistribution):
        raise TypeError("latent must be a PPO model (or ActorCriticPolicy) with a Gaussian policy and use_sde=False")
    if not isinstance(policy.action_space, spaces.Box):
        raise TypeError(f"the latent policy acts in a Box of latents, got {policy.action_space}")
    policy = policy.to(device)
    policy.set_training_mode(False)
    policy.requires_grad_(False)
    return policy


FLOAT32_MAX = float(np.finfo(np.float32).max)


class SteerGenPO:
    """Deterministic latent steering of a frozen GenPO generator, deployable with ``predict``.

    ``predict(obs)`` takes RAW env observations and applies both normalisers itself:
    ``z = clip(mu(norm_latent(s)))`` and ``a = D(norm_base(s), z)`` (clipped to the env bounds).

    Latent rules (``latent_rule``), on the same generator:

    - ``"steer"``: z = mu(s) when ``deterministic=True``, z ~ N(mu(s), sigma^2) otherwise;
    - ``"zero"``: z = 0 (GenPO-zero), whatever ``deterministic`` says;
    - ``"random"``: z ~ N(0, sigma^2 I), the generator's own latent (GenPO-random), whatever
      ``deterministic`` says.

    :param base: frozen GenPO model, GenPOPolicy, or saved model path
    :param latent: the stage-2 PPO model (or its policy, or saved model path)
    :param base_normalization: the base run's VecNormalize statistics (object or file), if any
    :param latent_normalization: the latent run's VecNormalize statistics, if any
    :param latent_bound: latent clipping bound; by default the latent policy's action-space bound
    :param latent_rule: ``"steer"``, ``"zero"`` or ``"random"``
    :param device: torch device
    """

    def __init__(
        self,
        base: BaseSource,
        latent: BaseAlgorithm | ActorCriticPolicy | str | Path,
        base_normalization: NormalizationSource = None,
        latent_normalization: NormalizationSource = None,
        latent_bound: float | None = None,
        latent_rule: LatentRule | str = "steer",
        device: th.device | str = "auto",
    ):
        self.device = get_device(device)
        self.latent_policy = _load_latent_policy(latent, self.device)
        if latent_bound is None:
            latent_bound = float(np.max(self.latent_policy.action_space.high))  # type: ignore[attr-defined]  # a Box: checked on load
        self.latent_mdp = LatentSteering(base, 0.0, latent_bound, base_normalization, self.device)
        check_same_space(self.latent_mdp.latent_space, self.latent_policy.action_space, "latent action")
        check_same_space(self.latent_mdp.generator.observation_space, self.latent_policy.observation_space, "observation")
        self.latent_mdp.check_env_spaces(
            self.latent_mdp.generator.observation_space, self.latent_mdp.generator.action_space
        )  # base statistics' shape
        self.latent_normalizer = ObservationNormalizer.from_vecnormalize(latent_normalization)
        check_normalizer_fits(self.latent_normalizer, self.observation_space, "latent_normalization")
        self.latent_rule = latent_rule  # validated by the setter
        self._latent_std = th.exp(self.latent_policy.log_std).detach()
        self._traced: dict[str, th.jit.ScriptModule] = {}  # rule -> traced deterministic controller, built on first use
        # the deterministic rules run as one traced graph where the exporter's form applies (flat Box, float32 flow)
        self._graph_path = (
            not isinstance(self.observation_space, spaces.Dict)
            and self.base_policy.flow.velocity_input.weight.dtype == th.float32
        )

    @property
    def latent_rule(self) -> str:
        return self._latent_rule

    @latent_rule.setter
    def latent_rule(self, rule: LatentRule | str) -> None:
        if rule not in LATENT_RULES:
            raise ValueError(f"latent_rule must be one of {LATENT_RULES}, got {rule!r}")
        self._latent_rule = LatentRule(rule).value

    @property
    def base_policy(self) -> GenPOPolicy:
        return self.latent_mdp.generator

    @property
    def observation_space(self):
        return self.base_policy.observation_space

    @property
    def action_space(self):
        return self.base_policy.action_space

    def _observation_batch(self, observation: Observation) -> tuple[Observation, bool]:
        """Raw observation(s) as a batch (n, *shape), per key for Dict observations, and whether a batch was given."""
        if isinstance(self.observation_space, spaces.Dict):
            if not isinstance(observation, dict) or set(observation) != set(self.observation_space.spaces):
                given = sorted(observation) if isinstance(observation, dict) else type(observation).__name__
                raise ValueError(f"observation must be a dict with keys {sorted(self.observation_space.spaces)}, got {given}")
            spaces_by_key = self.observation_space.spaces.items()
            entries = {
                key: self._entry_batch(observation[key], space_shape(space), f"observation[{key!r}]")
                for key, space in spaces_by_key
            }
            sizes = {len(value) for value, _ in entries.values()}
            batched = {flag for _, flag in entries.values()}
            if len(sizes) > 1 or len(batched) > 1:
                raise ValueError(
                    "observation keys disagree on the batch: "
                    f"{{{', '.join(f'{k!r}: {v.shape}' for k, (v, _) in entries.items())}}}"
                )
            return {key: value for key, (value, _) in entries.items()}, batched.pop()
        if isinstance(observation, dict):
            raise ValueError(
                f"observation must be an array of shape {space_shape(self.observation_space)} (or a batch of them), got a dict"
            )
        return self._entry_batch(observation, space_shape(self.observation_space), "observation")

    @staticmethod
    def _entry_batch(observation: np.ndarray, shape: tuple[int, ...], what: str) -> tuple[np.ndarray, bool]:
        # float64 until normalised, as VecNormalize computes it in training: casting first changes the rounding,
        # and on chaotic tasks (HalfCheetah) a 1e-8 action difference is another trajectory
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape == shape:
            return obs[None], False
        if obs.ndim == len(shape) + 1 and obs.shape[1:] == shape:
            return obs, True
        raise ValueError(f"{what} must have shape {shape} or (n, *{shape}), got {obs.shape}")

    @th.no_grad()
    def latent(self, observation: Observation, deterministic: bool = True) -> np.ndarray:
        """The latent z the controller uses for raw observations: ``(n, *obs_shape)`` (or a dict of them) -> (n, 2d)."""
        obs, _ = self._observation_batch(observation)
        return self._latent(obs, deterministic).cpu().numpy()

    def _latent(self, obs: Observation, deterministic: bool) -> th.Tensor:
        n, dim = len(next(iter(obs.values())) if isinstance(obs, dict) else obs), self.latent_mdp.latent_dim
        if self.latent_rule == "zero":
            return th.zeros((n, dim), device=self.device)
        if self.latent_rule == "random":
            return self.base_policy.sample_latent(n)
        latent_obs = normalize_observation(self.latent_normalizer, obs)
        if not all(
            np.all(np.isfinite(value)) for value in (latent_obs.values() if isinstance(latent_obs, dict) else [latent_obs])
        ):
            raise ValueError("observation contains NaN or inf")
        policy = self.latent_policy
        features = policy.extract_features(observation_tensor(latent_obs, self.device), policy.pi_features_extractor)
        assert isinstance(features, th.Tensor)  # one extractor's features
        mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
        z = mean if deterministic else mean + self._latent_std * th.randn_like(mean)
        return th.clamp(z, -self.latent_mdp.latent_bound, self.latent_mdp.latent_bound)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Executable env action(s) for raw observation(s), SB3-style: ``(action, None)``.

        :param observation: ``obs_shape`` or ``(n, *obs_shape)``
        :return: action ``(d,)`` or ``(n, d)``, and None (no recurrent state)
        """
        obs, batched = self._observation_batch(observation)
        rule = "zero" if self.latent_rule == "zero" else "steer" if deterministic and self.latent_rule == "steer" else None
        if rule is not None and self._graph_path:
            # deterministic: the traced graph, the one the exported file holds
            assert isinstance(obs, np.ndarray)  # the graph path serves Box observations only
            self._check_finite(obs)
            with th.inference_mode():  # cheaper than no_grad per operation
                action = self._traced_controller(rule)(th.as_tensor(obs, device=self.device)).cpu().numpy()
        else:
            with th.no_grad():
                z = self._latent(obs, deterministic)
                action = self.base_policy.decode(self.latent_mdp.generator_input(obs), z).cpu().numpy()
        if not np.all(np.isfinite(action)):  # both paths: a finite observation through finite weights can still overflow
            raise ValueError("the controller produced a non-finite action (NaN or inf) from a finite observation")
        return (action if batched else action[0]), None

    def _check_finite(self, obs: np.ndarray) -> None:
        # what the eager path checks: the raw float64 observation, and (unnormalised) its float32 cast; one reduction,
        # since a NaN anywhere makes the maximum NaN and fails the comparison
        largest = np.abs(obs).max() if obs.size else 0.0
        if not (largest < np.inf if self.latent_mdp.normalizer is not None else largest <= FLOAT32_MAX):
            raise ValueError("observation contains NaN or inf (or values beyond float32's range)")

    def _traced_controller(self, rule: str) -> th.jit.ScriptModule:
        """The deterministic controller of ``rule`` as one traced graph: the latent actor's own parameters and the
        frozen flow as :class:`~sgpo_sb3.common.flow.deployment.DeploymentFlow` (its parameters merged into fewer
        operations). One call instead of ~150 Python-level tensor operations per predict; equal to the step-by-step
        path (z = mu(s) or 0, then the policy's decode) to float32 round-off (tested)."""
        cache = self._traced
        if rule not in cache:
            controller = self.deployed_controller(rule, share_parameters=True)
            example = th.zeros(2, *self.observation_space.shape, dtype=th.float64, device=self.device)
            with th.no_grad():
                cache[rule] = th.jit.trace(controller, (example,), check_trace=False)
        return cache[rule]

    def deployed_controller(self, rule: str = "steer", share_parameters: bool = False):
        """The deterministic controller a = D(s, z(s)) as a module taking raw observations (n, obs_dim): z = mu(s) for
        ``"steer"``, z = 0 for ``"zero"``; both normalisers, the latent clip, the flow, h and the action clip inside."""
        from torch import nn

        from sgpo_sb3.common.export import DeployedController, check_exportable

        size = check_exportable(self.observation_space)
        policy = self.latent_policy
        actor = (
            nn.Sequential(policy.pi_features_extractor, policy.mlp_extractor.policy_net, policy.action_net)
            if rule == "steer"
            else None
        )  # mu(s)
        latent_normalizer = self.latent_normalizer if rule == "steer" else None
        base_normalizer = flat_normalizer(self.latent_mdp.normalizer, "the deployed controller")
        latent_normalizer = flat_normalizer(latent_normalizer, "the deployed controller")
        return DeployedController(
            self.base_policy.flow,
            size,
            self.action_space,
            base_normalizer,
            actor,
            latent_normalizer,
            self.latent_mdp.latent_bound,
            share_parameters,
        )

    # ----- deployment -----

    def export(self, path: str | Path, format: "ExportFormat" = "onnx") -> Path:
        """Write the deterministic controller of the current rule as one ONNX or TorchScript file that takes the raw
        observation (both normalisers, the latent clip, the flow, h and the action clip inside): a = D(s, mu(s)) for
        ``"steer"``, a = D(s, 0) for ``"zero"`` (a validated bundle whose stage 2 did not beat its base)."""
        from sgpo_sb3.common.export import export_metadata, write_controller

        if self.latent_rule == LatentRule.RANDOM.value:
            raise ValueError("the random latent rule is stochastic: export a deterministic rule ('steer' or 'zero')")
        controller = self.deployed_controller(self.latent_rule)
        return write_controller(
            controller, export_metadata(controller, self.observation_space, self.action_space, self.latent_rule), path, format
        )

    # ----- one self-contained bundle -----

    def save(self, path: str | Path) -> None:
        """Write both networks, both normalisers and the settings to one zip file: JSON, safetensors and npz only,
        so loading it runs no code. Never writes over a directory; a crash never leaves a half-written bundle."""
        from sgpo_sb3.steer.bundle import write_bundle

        normalizers = {"base": self.latent_mdp.normalizer, "latent": self.latent_normalizer}
        write_bundle(path, self.base_policy, self.latent_policy, normalizers, self.latent_mdp.latent_bound, self.latent_rule)

    @classmethod
    def load(cls, path: str | Path, device: th.device | str = "auto", allow_pickle: bool = False) -> "SteerGenPO":
        """Restore a bundle written by :meth:`save` without running code from it; clear errors for missing,
        truncated, foreign or incomplete files.

        :param allow_pickle: also read version-1 bundles, whose policies are pickles: ONLY for files you made
            yourself or otherwise trust (unpickling can run any code). Re-save them to get a version-2 bundle.
        """
        from sgpo_sb3.steer.bundle import read_bundle

        base, latent, normalizers, settings = read_bundle(path, get_device(device), allow_pickle)
        return cls(
            base,
            latent,
            base_normalization=normalizers.get("base"),
            latent_normalization=normalizers.get("latent"),
            latent_bound=settings["latent_bound"],
            latent_rule=settings["latent_rule"],
            device=get_device(device),
        )
