"""Presets: functions returning a :class:`~selfprior_mj.config.schema.Config`.

- :func:`paper`: the Appendix's hyperparameter table (Table 3) and §4.2's schedule, row by row.
- :func:`cpu` (the default): the paper's networks with a schedule and tricks that fit a 2-core
  CPU; its docstring lists every change from :func:`paper`, each with its reason.
- :func:`debug`: tiny and fast, for tests.
- :func:`privileged`: pipeline validation only. A privileged reward (the negative hand-sticker
  distance, read from the task's evaluation-only state) replaces the expected free energy; it
  must learn to reach quickly, or the learning pipeline has a defect. Never a result.

What each change measured, and the presets' history, are in ``docs/experiments.md``; the
figures these docstrings once held are in
``docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from selfprior_mj.config.schema import Config

__all__ = [
    "INFANT_BABBLING_BIAS",
    "PRESETS",
    "arm5",
    "cpu",
    "debug",
    "paper",
    "preset",
    "privileged",
]


def paper() -> Config:
    """The paper's Table 3 and §4.2 schedule: 2000 episodes of 1000 steps, 100 updates after each
    episode on B = 50 trajectories of L = 50 steps, H = 15 (every default of the schema)."""
    return Config(preset="paper")


def cpu() -> Config:
    """The CPU default: the paper's networks with a schedule and tricks that fit a 2-core CPU.

    Changes from :func:`paper`, one a line, each with its reason:

    - ``training.envs = 8``, ``episode_length = 250``, ``initial_episodes = 64``: vectorised
      environments fill the replay at no cost, and shorter episodes give more starts and sticker
      events per step (docs/experiments.md#800-episodes-and-where-the-free-nats-clamp-the-kl).
    - ``training.episodes = 1200``: the learner below turns touches into removals on every
      training seed screened with this schedule, on both bodies
      (docs/experiments.md#2026-12-24-package-n-on-arm5-seed-3-and-cpu-seed-2-both-pass).
    - ``rssm.latent = "categorical"`` (30 one-hot groups of 16 classes, 1% uniform mix; the
      state of DreamerV2 and DreamerV3): whether a covered sticker is still there is a discrete
      fact, and a Gaussian prior unsure of it decodes half a sticker, so leaving it looks in
      imagination like being rid of half of it; a categorical prior's futures either hold it or
      do not
      (docs/experiments.md#2026-12-24-package-n-registered-before-its-runs-gs-likelihood-with-a-categorical-state).
    - ``encoder.tactile_given_pose = true``, ``rssm.tactile_std = 0.5``: Eq. 20's tactile
      likelihood is decoded from the latent state and the decoded pose, so the latent carries
      what the pose does not explain (a sticker), and a sharper likelihood gives the 4 mm
      sticker's taxels weight against the KL; without them the world model of some training
      seeds does not draw the sticker at all
      (docs/experiments.md#2026-12-22-package-g-on-cpu-seeds-1-and-2-at-1200-episodes-both-pass).
    - ``training.pretrain_updates = 4000``: the world model and the self-prior first learn from
      the babbling episodes alone, so the actor never trains on a model that does not yet draw
      the sticker (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``rssm.proprioception_std = 0.05``: with unit variance the model places the hand too
      coarsely for a 10 mm reach
      (docs/experiments.md#the-deep-agent-experiments-and-what-they-measured).
    - ``training.updates_per_episode = 5`` (40 per batch of 8), ``batch = 16``, ``length = 32``:
      an update at the paper's B = 50, L = 50 is too slow on this CPU
      (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``actor_critic.start_states = 128``: imagination from a random quarter of the batch's
      states, as the self-prior on every imagined state dominates an update's cost
      (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``actor_critic.lr = 1e-4`` (actor only; the utility keeps 1e-3): at 1e-3 the actor's mean
      ran into the tanh's flat ends and every action stuck at a corner
      (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``actor_critic.inputs = "full"``: the deterministic state carries the sticker across
      imagined steps, which the stochastic state alone forgets
      (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``training.sticker_attach = (0, 100)``: the sticker goes on at a random step, so the world
      model sees stickers appear as well as persist
      (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``training.babbling_bias = (0, 0, -0.3)``: the babbling hand rests on the skin under its own
      weight, so a pressed touch is familiar
      (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``rssm.kl_balance = 0.8`` (Dreamer-v2's KL balancing; Eq. 20's value, its gradient shared
      1.6 : 0.4): imagination must not forget the sticker
      (docs/experiments.md#the-deep-agent-experiments-and-what-they-measured).
    - ``training.threads = 2``, ``training.compile = true``: the update on both cores, its heavy
      pieces through ``torch.compile``, the same losses
      (docs/experiments.md#2026-12-16-the-training-core-where-the-time-went-and-what-a-retrain-moves).
    - ``self_prior.episodes = "random"``: the familiar self stays the one of motor babbling, as
      in the authors' later code
      (docs/experiments.md#the-deep-agent-experiments-and-what-they-measured).
    - ``training.checkpoint_every = 40``, ``eval_every = 80``: multiples of the 8 episodes
      collected at once, so evaluations come at even intervals
      (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).

    Measured and not adopted (a Bernoulli or calibrated tactile likelihood, DreamerV3's KL, the
    authors' score-function actor, observation overshooting, two actor updates per world-model
    update, the paper's sequence length):
    docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here and the screen's sections
    from docs/experiments.md#2026-12-22-the-robustness-screen-its-protocol-written-before-any-of-its-runs.
    """
    base = paper()
    return dataclasses.replace(
        base,
        preset="cpu",
        encoder=dataclasses.replace(base.encoder, tactile_given_pose=True),
        rssm=dataclasses.replace(
            base.rssm,
            proprioception_std=0.05,
            tactile_std=0.5,
            kl_balance=0.8,
            latent="categorical",
        ),
        self_prior=dataclasses.replace(base.self_prior, episodes="random"),
        actor_critic=dataclasses.replace(
            base.actor_critic, inputs="full", start_states=128, lr=1e-4
        ),
        training=dataclasses.replace(
            base.training,
            envs=8,
            episode_length=250,
            episodes=1200,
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
    """Tiny networks and schedule for tests: a run of a few updates in seconds.

    Changes from :func:`cpu`: smaller networks, a horizon of 5, two environments of 40 steps,
    six episodes, no pretraining, no periodic evaluation, one thread and no ``torch.compile``.
    """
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
    """Pipeline validation: the ``cpu`` preset with the privileged distance cost instead of EFE.

    Changes from :func:`cpu`, one a line, each with its reason:

    - ``efe.self_prior = 0``, ``efe.privileged_reward = true``: the true distance replaces the
      expected free energy, to test the learning pipeline, never as a result
      (docs/experiments.md#the-deep-agent-experiments-and-what-they-measured).
    - ``actor_critic.start_states = 0``: without the flow imagination is cheap, so every state of
      the batch starts one (docs/experiments.md#2026-12-18-the-configs-docstrings-moved-here).
    - ``training.sticker_fraction = 1``, ``episodes = 240``: every episode has a target, and a
      working pipeline learns to reach within a short run
      (docs/experiments.md#the-deep-agent-experiments-and-what-they-measured).
    """
    base = cpu()
    return dataclasses.replace(
        base,
        preset="privileged",
        efe=dataclasses.replace(base.efe, self_prior=0.0, privileged_reward=True),
        actor_critic=dataclasses.replace(base.actor_critic, start_states=0),
        training=dataclasses.replace(base.training, sticker_fraction=1.0, episodes=240),
    )


def arm5() -> Config:
    """:func:`cpu` on the 5-joint arm (``sticker_reach_arm5``), changing only what its larger
    action space needs (the same learner and schedule).

    - ``training.task = "sticker_reach_arm5"``.
    - ``training.babbling_bias = (0, -0.3, -0.1, 0, 0)``: the cpu preset's downward bias of the
      hand, on the joints that lower it here (the shoulder's elevation and, a third as much, its
      roll, in place of the paper's ``hand_height``), so the babbling hand rests on the skin as
      in :func:`cpu`: over the grid it touches nearly always (tests/test_presets.py), and the
      roll's bias is the smallest that does
      (docs/experiments.md#2026-12-18-the-5-joint-arm-kept-its-hand-off-the-skin).
    """
    base = cpu()
    return dataclasses.replace(
        base,
        preset="arm5",
        training=dataclasses.replace(
            base.training,
            task="sticker_reach_arm5",
            babbling_bias=(0.0, -0.3, -0.1, 0.0, 0.0),
        ),
    )


INFANT_BABBLING_BIAS = (0.2, -0.3, 0.0, 0.3, 0.0) * 2
"""The babbling bias of the whole infant (``sticker_reach_infant``), per joint in actuator order:
each arm's shoulder yaw, pitch, roll, elbow and wrist, the left arm's first. The 5-joint arm's
downward pitch, with the arm drawn across the body (yaw) and the elbow bent, so that the
babbling hands rest on the skin at least as often as on the other bodies
(``probes.babbling.where_the_hand_rests``; tests/test_presets.py, docs/bodies.md)."""


def infant() -> Config:
    """:func:`cpu` on the whole infant (``sticker_reach_infant``: both arms free, 10 joints, five
    skin patches), changing only what its body needs.

    - ``training.task = "sticker_reach_infant"``; the agent's encoder takes its five patches
      (a CNN each, ``selfprior_mj.encoder``).
    - ``training.babbling_bias`` = :data:`INFANT_BABBLING_BIAS`, so that both babbling hands rest
      on the skin as the paper's hand does under :func:`cpu`'s bias.
    """
    base = cpu()
    return dataclasses.replace(
        base,
        preset="infant",
        training=dataclasses.replace(
            base.training, task="sticker_reach_infant", babbling_bias=INFANT_BABBLING_BIAS
        ),
    )


PRESETS: dict[str, Callable[[], Config]] = {
    "paper": paper,
    "cpu": cpu,
    "arm5": arm5,
    "infant": infant,
    "debug": debug,
    "privileged": privileged,
}
"""Every preset by name (``--preset NAME``)."""


def preset(name: str) -> Config:
    """A preset by name."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; presets: {sorted(PRESETS)}")
    return PRESETS[name]()
