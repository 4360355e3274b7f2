"""Train the actor and utility alone on a trained run's frozen world model and self-prior.

A diagnostic that separates the actor-critic from everything else: the world model, the
self-prior (or the run's learned cost) and the replay stay as the run left them; only the actor
and the utility learn, on imagination from the replay's posterior states, exactly as in
``SelfPriorAgent.update`` step 3-4. Evaluated on the reaching protocol's seeds as it goes.
Nothing is written to the run directory. The frozen models never learn from what the actor
now does, so whatever the actor learns to exploit in them stays uncorrected: judge a setting
against a control continued with the run's own settings, never against the run's actor alone.

    selfprior-mj actor-offline runs/privileged-v4 --updates 1000 --eval-every 500 \\
        --set actor_critic.lr=3e-4
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from selfprior_mj.actor_critic import Actor, Utility
from selfprior_mj.config import apply_overrides
from selfprior_mj.evaluation import ProtocolConfig, headline, score
from selfprior_mj.policy import agent_policy
from selfprior_mj.training.loop import load_checkpoint
from selfprior_mj.training.replay import Episode, Replay

__all__ = ["train_actor_offline"]

_ALLOWED = ("actor_critic.", "efe.action_entropy")
"""What an override may change here: the behaviour learner, never the frozen models."""


def train_actor_offline(
    run_dir: str | Path,
    updates: int,
    *,
    fresh: bool = True,
    overrides: Sequence[str] = (),
    eval_every: int = 0,
    seeds: Sequence[int] = range(8),
    seed: int = 0,
    deterministic: bool = True,
    progress: bool = True,
    report: Callable[[dict], None] | None = None,
) -> list[dict]:
    """Runs ``updates`` actor-and-utility updates on ``run_dir``'s frozen models.

    Arguments:
        fresh: Start from a new actor and utility (else the run's own).
        overrides: ``actor_critic.*`` and ``efe.action_entropy`` overrides, as for train.py.
        eval_every: Evaluate every this many updates (0: only before and after).
        deterministic: Evaluate the actor's mean action (else its sampled actions, seeded by
            the evaluation seed, as ``selfprior-mj evaluate --stochastic``).
        report: Called with each evaluation's record as soon as it is measured (the CLI prints
            it, so a long run shows its evaluations as it goes).

    Returns:
        One record per evaluation: ``updates``, ``reach_rate``, ``removal_rate``, ``on_grid``.
    """
    for override in overrides:
        if not override.startswith(_ALLOWED):
            raise ValueError(
                f"override {override!r}: only actor_critic.* and efe.action_entropy can change "
                "here (the world model and self-prior are frozen)"
            )
    if updates < 1:
        raise ValueError(f"updates must be >= 1, got {updates}")
    config, agent, _ = load_checkpoint(run_dir)
    config = apply_overrides(config, list(overrides))
    agent.config = config
    agent.efe.config = config.efe
    ac, t = config.actor_critic, config.training
    torch.manual_seed(seed)  # before the fresh networks: the same seed gives the same probe
    if fresh:
        features = agent.actor.net[0].in_features
        agent.actor = Actor(features, agent.n_actions, ac.hidden, ac.layers)
        agent.utility = Utility(features, ac.hidden, ac.layers)
        agent.utility_target = copy.deepcopy(agent.utility).requires_grad_(False)
        agent.return_scale.fill_(1.0)
        agent.optimisers["actor"] = torch.optim.AdamW(agent.actor.parameters(), lr=ac.lr)
        agent.optimisers["utility"] = torch.optim.AdamW(
            agent.utility.parameters(), lr=ac.utility_lr
        )
    else:  # the run's own optimisers go on, at the (possibly overridden) learning rates
        for name, lr in (("actor", ac.lr), ("utility", ac.utility_lr)):
            for group in agent.optimisers[name].param_groups:
                group["lr"] = lr
    if t.threads:
        torch.set_num_threads(t.threads)
    replay = Replay(t.replay_episodes)
    for path in sorted(Path(run_dir, "episodes").glob("*.npz"))[-t.replay_episodes :]:
        replay.add(Episode.load(path))
    rng = np.random.default_rng(seed)

    def evaluate(done: int) -> dict:
        protocol = ProtocolConfig(task=t.task, seeds=tuple(seeds), deterministic=deterministic)
        result = headline(score(agent_policy(agent, deterministic), protocol))
        agent.train()
        record = {"updates": done, **result}
        if report is not None:
            report(record)
        return record

    records = [evaluate(0)]
    for done in tqdm(range(1, updates + 1), desc="actor offline", disable=not progress):
        batch = replay.sample(t.batch, t.length, rng)
        agent.learn_behaviour(agent.posterior_states(batch).flatten(), rng)
        if (eval_every and done % eval_every == 0) or done == updates:
            records.append(evaluate(done))
    return records
