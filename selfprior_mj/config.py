r"""Configuration of the deep agent: one frozen dataclass per component, nested in :class:`Config`.

Presets are functions returning a :class:`Config`:

- :func:`paper`: the Appendix's hyperparameter table (Table 3) and §4.2's schedule, row by row.
- :func:`cpu` (the default): designed to train on a 2-core CPU within the hour. Every change from
  ``paper`` is listed in its docstring with the reason.
- :func:`debug`: tiny and fast, for tests.
- :func:`privileged`: pipeline validation only. A privileged reward (the negative hand-sticker
  distance, read from the task's evaluation-only state) replaces the expected free energy; it
  must learn to reach quickly, or the learning pipeline has a defect. Never a result.

Command-line overrides use dotted paths: ``training.episodes=200``, ``efe.information_gain=0.1``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

MODALITIES = ("touch+proprioception", "touch", "proprioception")
"""What a self-prior can see (``SelfPriorConfig.modalities``)."""
REPRESENTATIONS = ("likelihood", "decoded")
"""Which embedding of what it sees it models (``SelfPriorConfig.representation``)."""
FREE_NATS_OVER = ("step", "batch")
"""Where the free nats clamp the KL (``RSSMConfig.free_nats_over``)."""

__all__ = [
    "MODALITIES",
    "PRESETS",
    "REPRESENTATIONS",
    "ActorCriticConfig",
    "Config",
    "EFEConfig",
    "EncoderConfig",
    "RSSMConfig",
    "SelfPriorConfig",
    "TrainingConfig",
    "apply_overrides",
    "cpu",
    "debug",
    "paper",
    "preset",
    "privileged",
]


@dataclass(frozen=True)
class EncoderConfig:
    """Observation embedding (Table 3, "Observation Embedding")."""

    channels: tuple[int, ...] = (4, 8, 16, 16)
    """Tactile CNN output channels per layer."""
    kernels: tuple[int, ...] = (4, 4, 4, 2)
    """Tactile CNN kernel sizes (stride 2 everywhere); the decoder mirrors them."""
    mlp_hidden: int = 32
    """Proprioception MLP units per hidden layer."""
    mlp_layers: int = 2
    """Proprioception MLP hidden layers."""
    embedding: int = 64
    """Integrated embedding size: the two modalities' embeddings are summed."""


@dataclass(frozen=True)
class RSSMConfig:
    """World model (Table 3, "World Model (RSSM)"), trained by Eq. 20."""

    deterministic: int = 200
    """GRU state size, dim(h_t)."""
    stochastic: int = 30
    """Gaussian stochastic state size, dim(s_t)."""
    hidden: int = 200
    """Units of the hidden layers."""
    min_std: float = 0.1
    """Lower bound of the stochastic state's standard deviation."""
    free_nats: float = 3.0
    """KL below this many nats is not penalised (per step or over the batch: ``free_nats_over``)."""
    free_nats_over: str = "step"
    """Where the free nats clamp the KL: ``"step"``, each step's KL on its own (free bits, as
    DreamerV3), so a step under ``free_nats`` gives neither prior nor posterior a KL gradient;
    ``"batch"``, the KL's mean over the batch and its steps (Dreamer v1, on which the paper
    builds), so every step has a gradient once the mean exceeds ``free_nats``. The paper's
    table gives the value only."""
    kl_scale: float = 2.0
    """beta, the weight of the KL term."""
    kl_balance: float = 0.5
    """How the KL term's gradient is shared (its value is unchanged): the prior gets
    ``2 * kl_balance`` of it, the posterior ``2 * (1 - kl_balance)``. 0.5 is the plain KL of
    Eq. 20; Dreamer-v2's balancing is 0.8 (the prior learns to predict faster than the
    posterior is pulled towards it)."""
    tactile_std: float = 1.0
    """Standard deviation of the Gaussian likelihood of each taxel (intensities in [0, 1]). The
    paper does not give it; 1.0 is the unit variance of Dreamer's decoders."""
    proprioception_std: float = 1.0
    """Standard deviation of the Gaussian likelihood of proprioception, in normalised units
    ([-1, 1] over each joint's range; one action step is ~0.045 of them). The paper does not give
    it; 1.0 is the unit variance of Dreamer's decoders."""
    lr: float = 1e-3
    """AdamW learning rate."""


@dataclass(frozen=True)
class SelfPriorConfig:
    """The self-prior: a zuko neural spline flow (Table 3, "Self-Prior"), trained by Eq. 14."""

    transforms: int = 3
    """Spline transforms."""
    hidden: int = 64
    """Units of each transform's hidden layers (two layers, ReLU)."""
    lr: float = 1e-3
    """AdamW learning rate."""
    sticker_fraction: float = 0.05
    """Weight of frames from sticker episodes in its training data (about 5%, §4.2)."""
    episodes: str = "all"
    """Which replay episodes it learns from: ``all`` (the paper's text does not restrict them) or
    ``random``, babbling episodes only, as the authors' later code does: the familiar self stays
    the one of motor babbling rather than drifting to wherever the policy keeps the hand."""
    modalities: str = "touch+proprioception"
    """What the self-prior sees (``WorldModel.self_prior_input``): ``touch+proprioception``, the
    likelihood's joint embedding (the paper's multimodal self-prior); ``touch`` or
    ``proprioception`` alone, for the ablation §4.2 argues but does not run."""
    representation: str = "likelihood"
    """Which embedding of the observation the flow models (``WorldModel.self_prior_input``):
    ``likelihood``, :math:`\\hat o_t = \\mathrm{Linear}([h_t, s_t])`, the input of the decoders;
    ``decoded``, the encoder's embedding of the decoded mean observation,
    :math:`e(\\bar o_t)` with :math:`\\bar o_t = \\mathrm{dec}(\\hat o_t)`. Both are functions of the
    latent state, so training (posterior states) and imagination (prior states) see one
    function. ``likelihood`` also carries what the deterministic state remembers and the decoders
    ignore (a sticker the hand now hides); ``decoded`` keeps only what the state predicts the
    skin and joints feel. A single modality always goes through its decoded mean."""


@dataclass(frozen=True)
class EFEConfig:
    """Expected free energy (Eq. 6): each term weighted; 0 turns a term off."""

    self_prior: float = 1.0
    """-log p_self(o): familiarity under the learned self-prior."""
    extrinsic: float = 0.0
    """-log p_pref(o) under a fixed preferred prior the user supplies."""
    information_gain: float = 0.0
    """-E[KL(q(s|o) || q(s))]: novelty (heterostatic)."""
    action_entropy: float = 1e-4
    """Entropy temperature of the policy (Table 3)."""
    privileged_reward: bool = False
    """Pipeline validation only: the cost is the true hand-sticker distance in cm while a sticker
    is on, 0 without one (so removal ends the cost, as it ends the self-prior's surprise). With
    a constant 5 cm instead, a hand hiding the sticker looked like "no sticker" to the learned
    head (predicted ~29 mm at a true 0-5 mm, ~17 mm at 10-15 mm) and the actor hovered ~11 mm
    away, just out of reach."""


@dataclass(frozen=True)
class ActorCriticConfig:
    """Policy q(a|s) and utility g(s) (Table 3, "Policy & Value Networks"; Appendix A.3)."""

    hidden: int = 200
    layers: int = 3
    lr: float = 1e-3
    """Actor learning rate."""
    utility_lr: float = 1e-3
    """Utility learning rate."""
    discount: float = 0.99
    """gamma."""
    lambda_: float = 0.95
    """GAE lambda."""
    horizon: int = 15
    """Imagined horizon H."""
    inputs: str = "stochastic"
    """``stochastic`` (s_t, as in the paper's Appendix) or ``full`` ([h_t, s_t])."""
    gradient: str = "dynamics"
    """How the actor learns: ``dynamics`` (backpropagation through the imagined trajectory, the
    world model and the self-prior, as Dreamer does for continuous actions) or ``reinforce``
    (score function with the utility as baseline; no gradient through the models, cheaper)."""
    start_states: int = 0
    """Imagination start states per update drawn from the batch (0: all B x L)."""
    updates: int = 1
    """Actor-and-utility updates per world-model update (the paper: 1), each imagining from a
    fresh draw of ``start_states`` from the same batch's posterior. More actor training at the
    cost of imagination, which dominates an update of the ``cpu`` preset."""
    target_update: float = 0.02
    """Rate of the slow utility network used for bootstrapping."""


@dataclass(frozen=True)
class TrainingConfig:
    """Data collection and schedule (Table 3, "Environment & Data Collection", "Training")."""

    task: str = "sticker_reach"
    episode_length: int = 1000
    initial_episodes: int = 100
    """Random episodes before training."""
    episodes: int = 2000
    """Episodes in all, including the initial ones."""
    envs: int = 1
    """Environments stepped together (episodes collected at once)."""
    policy_fraction: float = 0.5
    """Share of episodes driven by the policy (the rest babble)."""
    sticker_fraction: float = 0.5
    """Share of episodes with a sticker."""
    sticker_attach: tuple[int, int] = (0, 0)
    """Sticker episodes attach it at a step drawn uniformly from this range (inclusive)."""
    babbling: str = "uniform"
    """Motor babbling: ``uniform`` (white noise) or ``smooth`` (temporally correlated)."""
    babbling_bias: tuple[float, ...] = ()
    """Per-action-dimension shift of uniform babbling (empty: none); see ``babbling.py``."""
    babbling_rests: tuple[float, ...] = ()
    """Rests of uniform babbling, ``(p, shortest, longest)``: with probability ``p`` per step
    the babbler keeps still for ``shortest..longest`` steps (empty: never); see ``babbling.py``."""
    exploration_noise: float = 0.3
    """Gaussian noise added to the policy's actions."""
    replay_episodes: int = 450
    pretrain_updates: int = 0
    """World-model and self-prior updates on the initial episodes before any actor update."""
    updates_per_episode: int = 100
    """Updates after each episode (per batch of ``envs`` episodes: ``updates_per_episode * envs``)."""
    batch: int = 50
    """B: trajectories per update."""
    length: int = 50
    """L: steps per trajectory."""
    grad_clip: float = 100.0
    checkpoint_every: int = 50
    """Episodes between checkpoints."""
    eval_every: int = 100
    """Episodes between evaluations (0: never)."""
    eval_episodes: int = 4
    threads: int = 0
    """torch threads (0: leave torch's default)."""
    device: str = "cpu"
    compile: bool = False
    """Run the heavy pieces of an update through ``torch.compile`` (``SelfPriorAgent``): the
    same model and losses, faster once compiled; ``false`` runs them eagerly, for debugging."""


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

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Config:
        sections = {}
        for f in dataclasses.fields(cls):
            if f.name == "preset":
                continue
            section_type = type(getattr(cls(), f.name))
            section = {}
            for key, value in values.get(f.name, {}).items():
                default = getattr(section_type(), key)
                section[key] = tuple(value) if isinstance(default, tuple) else value
            sections[f.name] = section_type(**section)
        return cls(**sections, preset=values.get("preset", "paper"))


def paper() -> Config:
    """The paper's Table 3 and §4.2 schedule: 2000 episodes of 1000 steps, 100 updates after each
    episode on B = 50 trajectories of L = 50 steps, H = 15. About a week on a 2-core CPU."""
    return Config(preset="paper")


def cpu() -> Config:
    """The CPU default: the paper's networks with a schedule and tricks that fit a 2-core CPU.

    Changes from :func:`paper`, each with its reason:

    - ``training.envs = 8``, ``episode_length = 250``, ``episodes = 800``, ``initial_episodes =
      64``: 8 vectorised environments fill the replay faster at no cost (stepping is <1% of the
      time); shorter episodes give more episode starts and sticker events per step. 800
      episodes (3,680 updates after pretraining, ~76 min here): seed 0 from scratch reaches 16
      and removes 15 of 16 (``runs/e800-seed0``; at 480 episodes 15 and 9, at 640 12 and 10);
      seed 3 trained on from 480 to 800 reaches 13 and removes 12 (at 480: 13 and 8); seed 1
      trained on from 640 to 800 falls to 3 and 3 (at 480: 7 and 4, at 640: 10 and 9).
    - ``training.pretrain_updates = 4000``: the world model and the self-prior first learn from
      the 64 babbling episodes alone. Interleaved from the start, the actor trained on a model
      that did not yet draw the sticker (tactile NLL ~30 nats for the first ~1,500 updates); after
      5,000 model-only updates the self-prior ranks real frames as §4.2 needs (sticker hidden
      under the hand +12.6, sticker within reach +5.2, sticker visible with the hand away -15.3,
      sticker-free frames +21, with or without touch; ``evaluation.diagnostics``).
    - ``rssm.proprioception_std = 0.05``: with the unit variance of Dreamer's decoders a pose
      error of one action step costs ~0.001 nats, and the model kept the hand ~1.4 steps
      (median; ~7-10 mm) off in its posterior and ~2 steps off after 15 imagined steps, too
      coarse for a 10 mm reach. At 0.05 (one step ~0.45 nats per joint): 0.2-0.4 steps and
      < 0.9 steps after 15 imagined steps; planning on that model with the privileged cost
      reaches the sticker in 5 of 8 episodes, against 1 of 4 with unit variance.
    - ``updates_per_episode = 5`` (40 per batch of 8), ``batch = 16``, ``length = 32``: an update at
      the paper's B = 50, L = 50 costs ~10 s here; B x L = 512 frames costs ~0.3 s.
    - ``actor_critic.start_states = 128``: imagination from a random quarter of the batch's
      states; the self-prior costs ~0.14 ms per imagined state on this CPU (zuko's spline
      softmax), so 128 x 15 imagined states are ~0.27 s of a ~0.6 s update.
    - ``actor_critic.lr = 1e-4`` (actor only; the utility keeps 1e-3): at the paper's 1e-3 the
      actor's mean ran into the tanh's flat ends within ~100 updates here and every action stuck at
      a corner of [-1, 1]^3 (measured with the privileged preset). Dreamer uses 8e-5.
    - ``actor_critic.inputs = "full"``: the deterministic state carries what the agent has seen
      (the sticker) across steps; the stochastic state alone forgets it in imagination.
    - ``sticker_attach = (0, 100)``: the caregiver attaches the sticker at a random step, so the
      world model sees stickers appear as well as persist.
    - ``babbling_bias = (0, 0, -0.3)``: the babbling hand rests on the skin under its own weight
      (mean height ~3 mm) instead of hovering (~11 mm): with unbiased white noise only 0.5% of
      frames are full-pressure touches, so a hand pressing the skin, the one touch that looks the
      same with or without a sticker under it, is barely familiar. The bias is the same wherever
      the hand is; it never points at the sticker. (Smooth, correlated babbling was tried: it
      pins the hand against the workspace boundary, on the grid only 11% of the time.)
    - ``rssm.kl_balance = 0.8`` (Dreamer-v2's KL balancing; the KL's value is Eq. 20's, only its
      gradient is shared 1.6 : 0.4 between prior and posterior): with the plain KL the prior
      forgot a sticker within 5-10 imagined steps of keeping still (decoded sticker ~48 -> 6-13
      taxels), so in imagination keeping still looked as familiar as having no sticker; at 0.8
      the sticker stays (28-97 taxels) and the self-prior ranks the frames most sharply of all
      settings measured (sticker alone -63.1 nats, hidden under the hand +19.4).
    - ``training.threads = 2``, ``training.compile = true``: the update on both cores of a
      2-core machine, its heavy pieces through ``torch.compile`` (the same losses; a grid runs
      one thread per trial, and ``training.compile=false`` runs eagerly for debugging). See
      ``benchmarks/train_speed.py``.
    - ``self_prior.episodes = "random"``: the self-prior learns from the babbling episodes
      only (the authors' later code does the same), so the familiar self stays the one of motor
      babbling instead of drifting to wherever the policy keeps the hand.

      With these two, at 480 episodes, on the 16 evaluation seeds: seed 0 reaches 15 and removes 9
      (``runs/cpu-v4``, the same continued from its model-only run: 14 and 6), seed 1 reaches 7
      and removes 4, seed 2 3 and 2, seed 3 13 and 8; without them (``runs/cpu-v2``) 3 and 3;
      random babbling 5 and 4. Seed 2's world model never learned to draw the sticker (decoded
      0.01 on its taxels, seed 3's 0.67), so its self-prior cannot see it; see the README.

    Measured and not adopted: ``rssm.tactile_std = 0.5`` makes seed 2's model draw the sticker
    (decoded 0.81) and, with 640 episodes, seed 2 reaches 15 and removes 12 (sampled 16 and 14);
    it leaves seed 1 as it was (7 and 2 at 640), and from scratch with 640 episodes it makes seeds
    0 and 3 worse (reach 10 and 10, removal 6 and 8): every touch becomes less familiar than none
    (clean touch -6.2 nats against +10.9, seed 0) and the hand keeps off the skin (over the grid
    23% and 11% of steps). ``actor_critic.updates
    = 2`` (two actor updates per world-model update, 1.6x the cost per update) makes seeds 0
    and 1 worse (reach 10 and 6, removal 3 and 6): the stronger actor learns to touch the
    sticker and leave; seed 0's model draws little of a sticker beside the pressed hand, in
    the posterior (0.07) or in imagination (0.03 keeping still, 0.09 moving away;
    ``evaluation.diagnostics.sticker_in_imagination``), so leaving costs it little. The
    paper's ``training.length = 50`` (with ``batch = 10``, the same 500 frames a batch) on seed 0
    reaches 12 and removes 11 (every reach that stays ten steps removes), but on seeds 1 and 2
    the world model never draws the sticker (decoded 0.01 and 0.02) and they reach and remove
    1 and 2;
    ``rssm.tactile_std = 0.7`` on seed 0 reaches 12 and removes 5 (touch and leave). See
    ``docs/experiments.md``.
    """
    base = paper()
    return dataclasses.replace(
        base,
        preset="cpu",
        rssm=dataclasses.replace(base.rssm, proprioception_std=0.05, kl_balance=0.8),
        self_prior=dataclasses.replace(base.self_prior, episodes="random"),
        actor_critic=dataclasses.replace(
            base.actor_critic, inputs="full", start_states=128, lr=1e-4
        ),
        training=dataclasses.replace(
            base.training,
            envs=8,
            episode_length=250,
            episodes=800,
            initial_episodes=64,
            pretrain_updates=4000,
            updates_per_episode=5,
            batch=16,
            length=32,
            sticker_attach=(0, 100),
            babbling_bias=(0.0, 0.0, -0.3),
            checkpoint_every=40,
            eval_every=80,
            threads=2,
            compile=True,
        ),
    )


def debug() -> Config:
    """Tiny networks and schedule for tests: a run of a few updates in seconds."""
    base = cpu()
    return dataclasses.replace(
        base,
        preset="debug",
        encoder=dataclasses.replace(base.encoder, mlp_hidden=16),
        rssm=dataclasses.replace(base.rssm, deterministic=32, stochastic=8, hidden=32),
        self_prior=dataclasses.replace(base.self_prior, transforms=1, hidden=16),
        actor_critic=dataclasses.replace(
            base.actor_critic, hidden=32, layers=2, horizon=5, start_states=32
        ),
        training=dataclasses.replace(
            base.training,
            envs=2,
            episode_length=40,
            episodes=6,
            initial_episodes=2,
            pretrain_updates=0,
            updates_per_episode=1,
            batch=4,
            length=8,
            replay_episodes=20,
            checkpoint_every=2,
            eval_every=0,
            eval_episodes=1,
            sticker_attach=(0, 10),
            threads=1,
            compile=False,
        ),
    )


def privileged() -> Config:
    """Pipeline validation: the ``cpu`` preset with the privileged distance cost instead of EFE."""
    base = cpu()
    return dataclasses.replace(
        base,
        preset="privileged",
        efe=dataclasses.replace(base.efe, self_prior=0.0, privileged_reward=True),
        # Without the flow imagination is cheap: every state of the batch starts one (with 128
        # the actor had not reached after 1,000 updates on a pretrained model; with 512 it
        # reached 3 of 8 after 500).
        actor_critic=dataclasses.replace(base.actor_critic, start_states=0),
        training=dataclasses.replace(base.training, sticker_fraction=1.0, episodes=240),
    )


PRESETS = {"paper": paper, "cpu": cpu, "debug": debug, "privileged": privileged}


def preset(name: str) -> Config:
    """A preset by name."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; presets: {sorted(PRESETS)}")
    return PRESETS[name]()


def _parse(text: str, default: Any) -> Any:
    if isinstance(default, bool):
        if text.lower() in ("true", "1", "yes", "on"):
            return True
        if text.lower() in ("false", "0", "no", "off"):
            return False
        raise ValueError(f"expected true or false, got {text!r}")
    if isinstance(default, int):
        return int(text)
    if isinstance(default, float):
        return float(text)
    if isinstance(default, tuple):
        items = [item for item in text.replace("(", "").replace(")", "").split(",") if item]
        kind = type(default[0]) if default else float  # the empty tuples are all numbers
        return tuple(kind(item.strip()) for item in items)
    return text


def apply_overrides(config: Config, overrides: list[str]) -> Config:
    """Applies ``section.field=value`` overrides; raises ``ValueError`` naming what is valid."""
    for override in overrides:
        if "=" not in override:
            raise ValueError(f"override {override!r} must look like section.field=value")
        path, text = override.split("=", 1)
        if "." not in path:
            raise ValueError(
                f"override {override!r} must name a section, e.g. training.episodes=10"
            )
        section_name, key = path.split(".", 1)
        sections = [f.name for f in dataclasses.fields(config) if f.name != "preset"]
        if section_name not in sections:
            raise ValueError(f"unknown section {section_name!r}; sections: {sections}")
        section = getattr(config, section_name)
        keys = [f.name for f in dataclasses.fields(section)]
        if key not in keys:
            raise ValueError(f"unknown field {section_name}.{key}; fields: {keys}")
        try:
            value = _parse(text, getattr(section, key))
        except ValueError as err:
            raise ValueError(f"bad value for {path}: {err}") from None
        config = dataclasses.replace(
            config, **{section_name: dataclasses.replace(section, **{key: value})}
        )
    validate(config)
    return config


def validate(config: Config) -> None:
    """Raises ``ValueError`` for values no run can use."""
    t, ac = config.training, config.actor_critic
    checks = [
        (t.episode_length >= t.length, "training.length must not exceed training.episode_length"),
        (t.episodes >= t.initial_episodes >= 1, "need episodes >= initial_episodes >= 1"),
        (0 <= t.policy_fraction <= 1, "training.policy_fraction must lie in [0, 1]"),
        (0 <= t.sticker_fraction <= 1, "training.sticker_fraction must lie in [0, 1]"),
        (t.babbling in ("uniform", "smooth"), "training.babbling must be uniform or smooth"),
        (
            not t.babbling_rests
            or (
                len(t.babbling_rests) == 3
                and 0 <= t.babbling_rests[0] <= 1
                and 1 <= t.babbling_rests[1] <= t.babbling_rests[2]
            ),
            (
                "training.babbling_rests is (probability in [0, 1], shortest >= 1, longest >= "
                "shortest) steps, or empty"
            ),
        ),
        (t.envs >= 1 and t.batch >= 1 and t.length >= 2, "envs, batch >= 1 and length >= 2"),
        (ac.inputs in ("stochastic", "full"), "actor_critic.inputs must be stochastic or full"),
        (ac.gradient in ("dynamics", "reinforce"), "actor_critic.gradient: dynamics or reinforce"),
        (ac.updates >= 1, "actor_critic.updates must be >= 1"),
        (0 < ac.discount <= 1 and 0 <= ac.lambda_ <= 1, "discount in (0, 1], lambda_ in [0, 1]"),
        (0 <= config.self_prior.sticker_fraction <= 1, "self_prior.sticker_fraction in [0, 1]"),
        (0 <= config.rssm.kl_balance <= 1, "rssm.kl_balance must lie in [0, 1]"),
        (
            config.rssm.free_nats_over in FREE_NATS_OVER,
            f"rssm.free_nats_over must be one of {', '.join(FREE_NATS_OVER)}",
        ),
        (config.self_prior.episodes in ("all", "random"), "self_prior.episodes: all or random"),
        (
            config.self_prior.representation in REPRESENTATIONS,
            f"self_prior.representation must be one of {', '.join(REPRESENTATIONS)}",
        ),
        (
            config.self_prior.modalities in MODALITIES,
            f"self_prior.modalities must be one of {', '.join(MODALITIES)}",
        ),
    ]
    for ok, message in checks:
        if not ok:
            raise ValueError(message)
