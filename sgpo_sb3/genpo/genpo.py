"""GenPO (stage 1 of SteerGenPO): PPO on a flow policy with the GenPO update."""

from typing import Any, ClassVar, Literal, TypeVar

import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, PyTorchObs, Schedule
from stable_baselines3.common.utils import explained_variance, update_learning_rate

from sgpo_sb3.common.flow.buffers import augmented_buffer_class
from sgpo_sb3.common.flow.policies import GenPOPolicy
from sgpo_sb3.common.kl_adaptive import kl_adaptive_learning_rate
from sgpo_sb3.genpo.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

SelfGenPO = TypeVar("SelfGenPO", bound="GenPO")

CompressNorm = Literal["l2", "squared"]


def compression_loss(augmented_action: th.Tensor, norm: CompressNorm) -> th.Tensor:
    """Dummy-action compression E||x - y||: (n, 2d) -> scalar.

    ``"squared"`` is the paper's E||x - y||^2; ``"l2"`` the reference code's E||x - y||. The norm is
    ``vector_norm``, whose gradient at x = y is 0: sqrt of the squared distance has an infinite derivative
    there, and one sample with x == y in float32 (it happens: d = 1, ~1e6 samples) turns every weight NaN.
    """
    x, y = augmented_action.chunk(2, dim=-1)
    if norm == "squared":
        return ((x - y) ** 2).sum(dim=-1).mean()
    return th.linalg.vector_norm(x - y, dim=-1).mean()


def first_rows(obs: PyTorchObs, n: int) -> PyTorchObs:
    """The first n observations of a batch (a tensor or a dict of tensors)."""
    if isinstance(obs, dict):
        return {key: value[:n] for key, value in obs.items()}
    return obs[:n]


def clipped_value_loss(values: th.Tensor, old_values: th.Tensor, returns: th.Tensor, clip_range_vf: float | None) -> th.Tensor:
    """rsl_rl's value loss: mean of max((V - R)^2, (V_clipped - R)^2), or plain MSE without a clip."""
    unclipped = (values - returns) ** 2
    if clip_range_vf is None:
        return unclipped.mean()
    values_clipped = old_values + th.clamp(values - old_values, -clip_range_vf, clip_range_vf)
    return th.max(unclipped, (values_clipped - returns) ** 2).mean()


class GenPO(PPO):
    """GenPO: Proximal Policy Optimization of a generative flow policy with an exact likelihood.

    Differences from :class:`~stable_baselines3.PPO` (all from the GenPO paper / rsl_rl):

    - the policy is a :class:`~sgpo_sb3.GenPOPolicy` ("MlpPolicy"; "CnnPolicy" and "MultiInputPolicy" for image
      and Dict observations) and rollouts go to an :class:`~sgpo_sb3.AugmentedRolloutBuffer` (Dict observations:
      :class:`~sgpo_sb3.AugmentedDictRolloutBuffer`; the default);
    - a compression loss ``compress_coef * E||x - y||`` (or squared) on a fresh reparameterised
      sample ``F(s, z)`` with z from the policy's latent distribution, with gradient (on the first
      ``compress_batch_size`` states of each minibatch: a Monte-Carlo estimate of the same expectation);
    - the KL-adaptive learning rate (``desired_kl``), applied every minibatch with
      ``kl = mean(old_log_prob - new_log_prob)``; ``desired_kl=None`` uses ``learning_rate``
      as a normal SB3 schedule;
    - the max-form clipped value loss (``clip_range_vf``; None gives plain MSE);
    - advantages normalised over the whole rollout, not per minibatch.

    The entropy term is PPO's estimator ``-mean(log pi(a~_old | s))`` (the flow's exact entropy is
    a constant); ``ent_coef`` weights it as usual.

    Other parameters are those of :class:`~stable_baselines3.PPO` (``use_sde`` is not available).

    :param compress_coef: weight of the compression loss (paper: 0.01)
    :param compress_norm: ``"l2"`` (reference code) or ``"squared"`` (paper's formula)
    :param compress_batch_size: fresh samples per minibatch for the compression loss; None (the
        reference code) uses the whole minibatch. The sample costs as much as the likelihood's inverse
        pass, so a fraction of the minibatch makes an update cheaper (docs/benchmarks.md)
    :param desired_kl: KL target of the adaptive learning rate, or None to disable it
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
        "GenPOPolicy": GenPOPolicy,
    }
    policy: GenPOPolicy

    def __init__(
        self,
        policy: str | type[GenPOPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        n_steps: int = 2048,
        batch_size: int = 64,
        n_epochs: int = 5,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float | Schedule = 0.2,
        clip_range_vf: float | Schedule | None = 0.2,
        normalize_advantage: bool = True,
        ent_coef: float = 0.0,
        vf_coef: float = 1.0,
        max_grad_norm: float = 1.0,
        compress_coef: float = 0.01,
        compress_norm: CompressNorm = "l2",
        compress_batch_size: int | None = None,
        desired_kl: float | None = 0.01,
        rollout_buffer_class: type[RolloutBuffer] | None = None,
        rollout_buffer_kwargs: dict[str, Any] | None = None,
        target_kl: float | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        if compress_norm not in ("l2", "squared"):
            raise ValueError(f"compress_norm must be 'l2' or 'squared', got {compress_norm!r}")
        if compress_batch_size is not None and compress_batch_size < 1:
            raise ValueError(f"compress_batch_size must be a positive integer or None, got {compress_batch_size}")
        if desired_kl is not None and desired_kl <= 0:
            raise ValueError(f"desired_kl must be positive or None, got {desired_kl}")
        if desired_kl is not None and target_kl is not None:
            raise ValueError("use either desired_kl (adaptive learning rate) or target_kl (early stop), not both")
        self.compress_coef = compress_coef
        self.compress_norm = compress_norm
        self.compress_batch_size = compress_batch_size
        self.desired_kl = desired_kl
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            n_steps=n_steps,
            batch_size=batch_size,
            n_epochs=n_epochs,
            gamma=gamma,
            gae_lambda=gae_lambda,
            clip_range=clip_range,
            clip_range_vf=clip_range_vf,
            normalize_advantage=normalize_advantage,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            rollout_buffer_class=rollout_buffer_class,
            rollout_buffer_kwargs=rollout_buffer_kwargs,
            target_kl=target_kl,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        if not (isinstance(self.policy_class, type) and issubclass(self.policy_class, GenPOPolicy)):
            raise TypeError(
                f"GenPO needs a GenPOPolicy (or 'MlpPolicy', 'CnnPolicy', 'MultiInputPolicy'), got {self.policy_class}"
            )
        if self.rollout_buffer_class is None:  # as PPO picks DictRolloutBuffer for Dict observations
            self.rollout_buffer_class = augmented_buffer_class(self.observation_space)
        super()._setup_model()
        # State of the adaptive schedule; saved with the model (and restored before this runs in
        # load()), so a resumed run keeps it.
        if getattr(self, "adaptive_learning_rate", None) is None:
            self.adaptive_learning_rate = float(self.lr_schedule(1.0))

    def _current_learning_rate(self) -> float:
        if self.desired_kl is None:
            self._update_learning_rate(self.policy.optimizer)
            return float(self.lr_schedule(self._current_progress_remaining))
        update_learning_rate(self.policy.optimizer, self.adaptive_learning_rate)
        return self.adaptive_learning_rate

    def train(self) -> None:
        """One GenPO update on the collected rollout."""
        self.policy.set_training_mode(True)
        learning_rate = self._current_learning_rate()
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]  # a schedule after _setup_model
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]

        if self.normalize_advantage:  # over the whole rollout, as rsl_rl does
            rollout_advantages = self.rollout_buffer.advantages
            self.rollout_buffer.advantages = (rollout_advantages - rollout_advantages.mean()) / (
                rollout_advantages.std() + 1e-8
            )

        # logged figures stay on the policy's device until the update ends: one host transfer per figure, not one
        # per minibatch (on CUDA each .item() waits for the GPU); the learning rate's KL is the one read each step
        figures = (
            "policy_gradient_loss",
            "value_loss",
            "entropy_loss",
            "compression_loss",
            "kl",
            "approx_kl",
            "clip_fraction",
        )
        logs: dict[str, list[th.Tensor]] = {key: [] for key in figures}
        continue_training = True
        for epoch in range(self.n_epochs):
            for rollout_data in self.rollout_buffer.get(self.batch_size):
                obs = rollout_data.observations
                values, log_prob, _ = self.policy.evaluate_actions(obs, rollout_data.actions)
                values = values.flatten()
                advantages = rollout_data.advantages

                log_ratio = log_prob - rollout_data.old_log_prob
                ratio = th.exp(log_ratio)
                policy_loss = -th.min(advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)).mean()
                value_loss = clipped_value_loss(values, rollout_data.old_values, rollout_data.returns, clip_range_vf)
                entropy_loss = log_prob.mean()  # = -(Monte-Carlo entropy estimate)
                loss = policy_loss + self.vf_coef * value_loss + self.ent_coef * entropy_loss
                if self.compress_coef:  # the fresh sample costs as much as the inverse: skip it at weight 0
                    # Minibatches come shuffled, so their first rows are a uniform subset of the states.
                    n_fresh = min(len(advantages), self.compress_batch_size or len(advantages))
                    fresh_sample = self.policy.generate(first_rows(obs, n_fresh), self.policy.sample_latent(n_fresh))
                    compress = compression_loss(fresh_sample, self.compress_norm)
                    loss = loss + self.compress_coef * compress
                    logs["compression_loss"].append(compress.detach())

                with th.no_grad():
                    kl = -log_ratio.mean()  # paper's estimator E[log p_old - log p_new]
                    approx_kl = ((ratio - 1) - log_ratio).mean()
                    logs["clip_fraction"].append((th.abs(ratio - 1) > clip_range).float().mean())
                losses = {"policy_gradient_loss": policy_loss, "value_loss": value_loss, "entropy_loss": entropy_loss}
                for key, value in {**losses, "kl": kl, "approx_kl": approx_kl}.items():
                    logs[key].append(value.detach())

                if self.target_kl is not None and float(approx_kl) > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {float(approx_kl):.2f}")
                    break
                if self.desired_kl is not None:
                    learning_rate = kl_adaptive_learning_rate(learning_rate, float(kl), self.desired_kl)
                    update_learning_rate(self.policy.optimizer, learning_rate)

                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()

            self._n_updates += 1
            if not continue_training:
                break
        if self.desired_kl is not None:
            self.adaptive_learning_rate = learning_rate

        for key, values_list in logs.items():
            if values_list:
                self.logger.record(f"train/{key}", th.stack(values_list).float().mean().item())
        self.logger.record("train/learning_rate", learning_rate)
        self.logger.record("train/loss", loss.item())
        self.logger.record(
            "train/explained_variance",
            explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten()),
        )
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)

    def learn(
        self: SelfGenPO,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str = "GenPO",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfGenPO:
        """PPO's ``learn``; the policy's ``compile_flow`` setting decides first whether this run compiles the flow."""
        if self.policy.compile_for_run(total_timesteps) and self.verbose >= 1:
            print(
                f"GenPO: this run updates through the compiled flow (compile_flow={self.policy.compile_flow!r}); the first "
                "update compiles it (minutes)"
            )
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
