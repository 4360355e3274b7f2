r"""The configuration's schema: one frozen dataclass per component, nested in :class:`Config`.

A field that takes one of a fixed set of values is typed with a ``Literal`` (:data:`Modalities`,
:data:`Representation`, ...); each dataclass checks those fields when it is built and raises
``ValueError`` naming the field, the value and the valid choices. Checks across fields are
:func:`selfprior_mj.config.validate`'s.

>>> ActorCriticConfig(inputs="both")
Traceback (most recent call last):
...
ValueError: actor_critic.inputs must be one of stochastic, full, not 'both'
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

__all__ = [
    "ActorCriticConfig",
    "ActorGradient",
    "ActorInputs",
    "Config",
    "EFEConfig",
    "EncoderConfig",
    "FreeNatsOver",
    "Modalities",
    "RSSMConfig",
    "SelfPriorConfig",
    "SelfPriorEpisodes",
    "TrainingConfig",
    "choices",
]

FreeNatsOver = Literal["step", "batch"]
"""Where the free nats clamp the KL (``RSSMConfig.free_nats_over``)."""
SelfPriorEpisodes = Literal["all", "random"]
"""Which replay episodes the self-prior learns from (``SelfPriorConfig.episodes``)."""
Modalities = Literal["touch+proprioception", "touch", "proprioception"]
"""What a self-prior can see (``SelfPriorConfig.modalities``)."""
Latent = Literal["gaussian", "categorical"]
"""The stochastic state's distribution (``RSSMConfig.latent``)."""
ActorInputs = Literal["stochastic", "full"]
"""What the actor and the utility see (``ActorCriticConfig.inputs``)."""
ActorGradient = Literal["dynamics", "reinforce"]
"""How the actor learns (``ActorCriticConfig.gradient``)."""


def choices(section: type, name: str) -> tuple[str, ...]:
    """The valid values of a ``Literal`` field (empty for any other field).

    >>> choices(ActorCriticConfig, "inputs")
    ('stochastic', 'full')
    """
    hint = _hints(section).get(name)
    return typing.get_args(hint) if typing.get_origin(hint) is Literal else ()


@functools.cache
def _hints(section: type) -> dict[str, Any]:
    return typing.get_type_hints(section)


def _check_choices(section: Any) -> None:
    """Raises ``ValueError`` for a ``Literal`` field of ``section`` outside its choices."""
    for f in dataclasses.fields(section):
        valid = choices(type(section), f.name)
        value = getattr(section, f.name)
        if valid and value not in valid:
            raise ValueError(
                f"{section.SECTION}.{f.name} must be one of {', '.join(valid)}, not {value!r}"
            )


@dataclass(frozen=True)
class EncoderConfig:
    """Observation embedding (Table 3, "Observation Embedding"; the Appendix's "Embedding
    Transformation Architecture")."""

    SECTION: ClassVar[str] = "encoder"

    channels: tuple[int, ...] = (4, 8, 16, 16)
    """Tactile CNN output channels per layer (Table 3, "CNN encoder channels"; the decoder's
    "16, 8, 4, 3" mirror them)."""
    kernels: tuple[int, ...] = (4, 4, 4, 2)
    """Tactile CNN kernel sizes, stride 2 everywhere (Table 3, "CNN encoder kernel sizes" and
    "CNN stride"); the decoder mirrors them."""
    mlp_hidden: int = 32
    """Proprioception MLP units per hidden layer (Table 3, "MLP hidden layer size")."""
    mlp_layers: int = 2
    """Proprioception MLP hidden layers (Table 3, "MLP hidden layers")."""
    embedding: int = 64
    """Integrated embedding size o_t (Table 3, "Integrated embedding size"): the two modalities'
    embeddings are summed."""
    tactile_given_pose: bool = False
    """Whether the tactile decoder also sees the decoded joint positions: the tactile image of
    Eq. 20's likelihood p(o^tac | h, s) is then decoded from the latent state and from the
    proprioception the same state decodes (its gradient stopped), summed into the
    deconvolution's seed as the encoder sums its two modalities. A hand's own touch follows from
    the arm's pose, so the latent is left to carry what the pose does not explain, a sticker.
    The paper decodes each modality from the state alone (``False``)."""

    def __post_init__(self) -> None:
        _check_choices(self)


@dataclass(frozen=True)
class RSSMConfig:
    """World model (Table 3, "World Model (RSSM)"; Eq. 13), trained by Eq. 20."""

    SECTION: ClassVar[str] = "rssm"

    deterministic: int = 200
    """GRU state size, dim(h_t) (Table 3, "Deterministic state size")."""
    stochastic: int = 30
    """Stochastic state size (Table 3, "Stochastic state size"): dim(s_t) of the Gaussian, or
    the number of one-hot groups of a categorical state (``latent``)."""
    latent: Latent = "gaussian"
    """The distribution of :math:`s_t`: ``"gaussian"``, a diagonal Gaussian (the paper's, Dreamer
    v1's); ``"categorical"``, ``stochastic`` independent one-hot groups of ``classes`` classes
    each, sampled with straight-through gradients and mixed with ``unimix`` of the uniform
    distribution (DreamerV3's state). A categorical prior can put its mass on two distinct
    futures (a hidden sticker still there, or gone) where a Gaussian's mean falls between them."""
    classes: int = 16
    """Classes of each one-hot group of a categorical state (``latent``); unused by a Gaussian."""
    unimix: float = 0.01
    """Share of the uniform distribution mixed into each categorical group's probabilities, so
    that no class's probability reaches 0 and the KL stays finite (DreamerV3's 1%); unused by a
    Gaussian."""
    hidden: int = 200
    """Units of the hidden layers (Table 3, "Hidden layer size")."""
    min_std: float = 0.1
    """Lower bound of the stochastic state's standard deviation, so the KL of Eq. 20 stays
    finite. The paper does not give it; 0.1 is Dreamer's."""
    free_nats: float = 3.0
    """KL below this many nats is not penalised (Table 3, "Free nats"; per step or over the
    batch: ``free_nats_over``)."""
    free_nats_over: FreeNatsOver = "step"
    """Where the free nats clamp the KL: ``"step"``, each step's KL on its own (free bits, as
    DreamerV3), so a step under ``free_nats`` gives neither prior nor posterior a KL gradient;
    ``"batch"``, the KL's mean over the batch and its steps (Dreamer v1, on which the paper
    builds), so every step has a gradient once the mean exceeds ``free_nats``. The paper's
    table gives the value only."""
    kl_scale: float = 2.0
    """beta, the weight of the KL term of Eq. 20 (Table 3, "KL scale")."""
    kl_balance: float = 0.5
    """How the KL term's gradient is shared (its value is unchanged): the prior gets
    ``2 * kl_balance`` of it, the posterior ``2 * (1 - kl_balance)``. 0.5 is the plain KL of
    Eq. 20; Dreamer-v2's balancing is 0.8 (the prior learns to predict faster than the
    posterior is pulled towards it)."""
    tactile_std: float = 1.0
    """Standard deviation of the Gaussian likelihood of each taxel in Eq. 20 (intensities in
    [0, 1]). The paper does not give it; 1.0 is the unit variance of Dreamer's decoders."""
    proprioception_std: float = 1.0
    """Standard deviation of the Gaussian likelihood of proprioception in Eq. 20, in normalised
    units ([-1, 1] over each joint's range). The paper does not give it; 1.0 is the unit
    variance of Dreamer's decoders."""
    lr: float = 1e-3
    """AdamW learning rate alpha_phi (Table 3, "Learning rate" and "Network optimizer")."""

    def __post_init__(self) -> None:
        _check_choices(self)
        if self.latent == "categorical" and self.classes < 2:
            raise ValueError(
                f"rssm.classes must be at least 2 for a categorical state, not {self.classes}"
            )
        if not 0.0 <= self.unimix < 1.0:
            raise ValueError(f"rssm.unimix must be in [0, 1), not {self.unimix}")

    @property
    def state_size(self) -> int:
        """dim(s_t): ``stochastic``, or ``stochastic * classes`` for a categorical state."""
        return self.stochastic * (self.classes if self.latent == "categorical" else 1)


@dataclass(frozen=True)
class SelfPriorConfig:
    """The self-prior: a zuko neural spline flow (Table 3, "Self-Prior (Neural Spline Flow)"),
    trained by Eq. 14."""

    SECTION: ClassVar[str] = "self_prior"

    transforms: int = 3
    """Spline transforms (Table 3, "Number of spline transforms")."""
    hidden: int = 64
    """Units of each transform's hidden layers, two layers, ReLU (Table 3, "Hidden layer size"
    and "Activation layer")."""
    lr: float = 1e-3
    """AdamW learning rate alpha_xi (Table 3, "Learning rate")."""
    sticker_fraction: float = 0.05
    """Weight of frames from sticker episodes in its training data (about 5%, §4.2), so that a
    sticker stays unfamiliar."""
    episodes: SelfPriorEpisodes = "all"
    """Which replay episodes it learns from: ``all`` (the paper's text does not restrict them) or
    ``random``, babbling episodes only, as the authors' later code does: the familiar self stays
    the one of motor babbling rather than drifting to wherever the policy keeps the hand."""
    modalities: Modalities = "touch+proprioception"
    """What the self-prior sees (``WorldModel.self_prior_input``): ``touch+proprioception``, the
    likelihood's joint embedding (the paper's multimodal self-prior); ``touch`` or
    ``proprioception`` alone, for the ablation §4.2 argues but does not run."""

    def __post_init__(self) -> None:
        _check_choices(self)


@dataclass(frozen=True)
class EFEConfig:
    """Expected free energy (Eq. 4, decomposed as Eq. 6, with the self-prior of Eq. 7): each
    term weighted; 0 turns a term off."""

    SECTION: ClassVar[str] = "efe"

    self_prior: float = 1.0
    """-log p_self(o): familiarity under the learned self-prior (Eq. 7)."""
    extrinsic: float = 0.0
    """-log p_pref(o) under a fixed preferred prior the user supplies (extrinsic value, Eq. 4)."""
    information_gain: float = 0.0
    """-E[KL(q(s|o) || q(s))]: novelty (heterostatic; intrinsic value, Eq. 4)."""
    action_entropy: float = 1e-4
    """Entropy temperature of the policy (Table 3, "Entropy temperature")."""
    privileged_reward: bool = False
    """Pipeline validation only: selects the learned cost ``selfprior_mj.efe.PrivilegedDistance``
    in the EFE, a head that regresses the true hand-sticker distance in cm while a sticker is on,
    0 without one (so removal ends the cost, as it ends the self-prior's surprise, and a hand
    hiding the sticker does not look like "no sticker" to the learned head; see
    ``docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here``)."""

    def __post_init__(self) -> None:
        _check_choices(self)


@dataclass(frozen=True)
class ActorCriticConfig:
    """Policy q(a|s) and utility g(s) (Table 3, "Policy & Value Networks"; Eq. 15, trained by
    Eq. 21, the Appendix's "Policy and Value Network Training")."""

    SECTION: ClassVar[str] = "actor_critic"

    hidden: int = 200
    """Units of the hidden layers of both networks (Table 3, "Hidden layer size")."""
    layers: int = 3
    """Hidden layers of both networks (Table 3, "Number of hidden layers")."""
    lr: float = 1e-3
    """Actor learning rate alpha_theta (Table 3, "Learning rate")."""
    utility_lr: float = 1e-3
    """Utility learning rate alpha_psi (Table 3, "Learning rate")."""
    discount: float = 0.99
    """gamma of the lambda-return, Eq. 21 (Table 3, "Discount factor")."""
    lambda_: float = 0.95
    """lambda of the lambda-return, Eq. 21 (Table 3, "GAE lambda")."""
    horizon: int = 15
    """Imagined horizon H (Table 3, "Planning horizon")."""
    inputs: ActorInputs = "stochastic"
    """What the actor and the utility see: ``stochastic`` (s_t, as in the paper's Appendix)
    or ``full`` ([h_t, s_t], which also carries what the deterministic state remembers)."""
    gradient: ActorGradient = "dynamics"
    """How the actor learns: ``dynamics`` (backpropagation through the imagined trajectory, the
    world model and the self-prior, as Dreamer does for continuous actions) or ``reinforce``
    (score function with the utility as baseline; no gradient through the models, cheaper)."""
    start_states: int = 0
    """Imagination start states per update drawn from the batch (0: all B x L)."""
    updates: int = 1
    """Actor-and-utility updates per world-model update (the paper: 1), each imagining from a
    fresh draw of ``start_states`` from the same batch's posterior: more actor training at the
    cost of more imagination."""
    target_update: float = 0.02
    """Rate of the slow utility network used for bootstrapping the lambda-returns (Eq. 21). The
    paper does not give it."""

    def __post_init__(self) -> None:
        _check_choices(self)


@dataclass(frozen=True)
class TrainingConfig:
    """Data collection and schedule (Table 3, "Environment & Data Collection" and "Training
    Schedule"; §4.2)."""

    SECTION: ClassVar[str] = "training"

    task: str = "sticker_reach"
    """The registered task (a key of ``selfprior_mj.tasks.SUITE``)."""
    episode_length: int = 1000
    """Time steps per episode (Table 3, "Episode length")."""
    initial_episodes: int = 100
    """Random episodes before training (Table 3, "Initial random episodes")."""
    episodes: int = 2000
    """Episodes in all, including the initial ones (§4.2: 2,000 episodes before the sticker
    test)."""
    envs: int = 1
    """Environments stepped together (episodes collected at once)."""
    policy_fraction: float = 0.5
    """Share of episodes driven by the policy, the rest babble (§4.2: equal probability)."""
    sticker_fraction: float = 0.5
    """Share of episodes with a sticker (§4.2: half of the episodes)."""
    sticker_attach: tuple[int, int] = (0, 0)
    """Sticker episodes attach it at a step drawn uniformly from this range (inclusive)."""
    babbling_bias: tuple[float, ...] = ()
    """Per-action-dimension shift of uniform babbling (empty: none); see ``babbling.py``."""
    exploration_noise: float = 0.3
    """Gaussian noise added to the policy's actions (Table 3, "Exploration noise")."""
    replay_episodes: int = 450
    """Episodes the replay keeps, the oldest dropped first (Table 3, "Replay buffer size")."""
    pretrain_updates: int = 0
    """World-model and self-prior updates on the initial episodes before any actor update."""
    pretrain_checkpoint_every: int = 1000
    """Pretraining updates between checkpoints (0: none until pretraining ends), so that a run
    stopped during a long pretraining resumes inside it."""
    updates_per_episode: int = 100
    """Updates after each episode (Table 3, "Training epochs per episode"; per batch of ``envs``
    episodes: ``updates_per_episode * envs``)."""
    batch: int = 50
    """B: trajectories per update (Table 3, "Batch size")."""
    length: int = 50
    """L: steps per trajectory (Table 3, "Trajectory length")."""
    grad_clip: float = 100.0
    """Maximum gradient norm (Table 3, "Gradient clipping")."""
    checkpoint_every: int = 50
    """Episodes between checkpoints."""
    eval_every: int = 100
    """Episodes between evaluations (0: never)."""
    eval_episodes: int = 4
    """Episodes of each periodic evaluation."""
    threads: int = 0
    """torch threads (0: leave torch's default)."""
    device: str = "cpu"
    """The torch device of the networks (``cpu``, ``cuda``, ``cuda:1``, ...)."""
    compile: bool = False
    """Run the heavy pieces of an update through ``torch.compile`` (``SelfPriorAgent``): the
    same model and losses, faster once compiled; ``false`` runs them eagerly, for debugging."""

    def __post_init__(self) -> None:
        _check_choices(self)
        if self.pretrain_checkpoint_every < 0:
            raise ValueError(
                "training.pretrain_checkpoint_every must be 0 (no checkpoint inside pretraining) "
                f"or a number of updates, not {self.pretrain_checkpoint_every}"
            )


@dataclass(frozen=True)
class Config:
    """Everything a run needs; saved as ``config.json`` in the run directory."""

    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    rssm: RSSMConfig = field(default_factory=RSSMConfig)
    self_prior: SelfPriorConfig = field(default_factory=SelfPriorConfig)
    efe: EFEConfig = field(default_factory=EFEConfig)
    actor_critic: ActorCriticConfig = field(default_factory=ActorCriticConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    preset: str = "paper"
    """The name of the preset the run started from (a label; overrides do not change it)."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Config:
        """The config a ``to_dict`` stored (a run's ``config.json``). Fields added since take
        their defaults; a field removed since (:data:`REMOVED`) is dropped where it holds the
        value the code now always uses, and refused where it does not, since this code cannot
        rebuild that run."""
        sections = {}
        for f in dataclasses.fields(cls):
            if f.name == "preset":
                continue
            section_type = type(getattr(cls(), f.name))
            names = {g.name for g in dataclasses.fields(section_type)}
            section = {}
            for key, value in values.get(f.name, {}).items():
                if key not in names:
                    _check_removed(f.name, key, value)
                    continue
                default = getattr(section_type(), key)
                section[key] = tuple(value) if isinstance(default, tuple) else value
            sections[f.name] = section_type(**section)
        return cls(**sections, preset=values.get("preset", "paper"))


REMOVED: dict[tuple[str, str], Any] = {
    ("training", "babbling"): "uniform",
    ("training", "babbling_rests"): (),
    ("self_prior", "representation"): "likelihood",
    ("rssm", "likelihood_std"): "fixed",
    ("rssm", "min_likelihood_std"): 0.01,
    ("training", "replay_mix"): "uniform",
    ("actor_critic", "slow_regulariser"): 0.0,
    ("rssm", "overshooting"): 0,
    ("rssm", "overshooting_starts"): 32,
}
"""Fields measured, not adopted and removed (``docs/experiments.md#options-removed``), each with
the value the code has used ever since."""


def _check_removed(section: str, key: str, value: Any) -> None:
    if (section, key) not in REMOVED:
        raise ValueError(f"unknown field {section}.{key} in a stored config")
    kept = REMOVED[section, key]
    if (tuple(value) if isinstance(kept, tuple) else value) != kept:
        raise ValueError(
            f"{section}.{key} = {value!r} was removed (docs/experiments.md#options-removed); "
            f"this code runs only {section}.{key} = {kept!r}"
        )
