r"""Headless training: collect episodes, update, log, evaluate, checkpoint, resume.

A run directory (its layout: :mod:`selfprior_mj.run_dir`) holds the resolved config, the run's
record, every collected episode (written once), the checkpoint (written atomically every
``checkpoint_every`` episodes and at the end), TensorBoard logs and the periodic evaluations.
``train(..., resume=True)`` reloads the checkpoint and the episodes it had seen and carries on.

Reproducibility: a run's randomness is the training's own streams, all seeded from the run's
seed and all carried in the checkpoint: numpy's generator (episode plans, babblers' seeds,
exploration noise, replay sampling, imagination starts), torch's global generator (the networks'
samples) and each environment's ``RandomState`` (initial poses, sticker places). A resumed run
restores them and reseeds nothing, so it ends with the uninterrupted run's weights, bit for bit
(same code, machine and threads). Periodic evaluation runs in a stream of its own, seeded by the
run's seed and the episodes done, so switching it on or off, or changing its cadence, changes
nothing in training.

Schedule (§4.2): ``initial_episodes`` babbling episodes, then each episode is driven by the policy
with probability ``policy_fraction`` (with exploration noise) or babbles, and has a sticker with
probability ``sticker_fraction``; after each batch of ``envs`` episodes come
``updates_per_episode * envs`` updates. With ``pretrain_updates``, the world model and the
self-prior first train alone on the initial episodes for that many updates, checkpointed every
``pretrain_checkpoint_every`` of them: a run stopped during pretraining resumes inside it, with
the uninterrupted run's weights.

Evaluation-only quantities (where the hand is, the hand-sticker distance, removal) are logged
for the experimenter under ``diagnostics/`` and never reach the agent, except as the per-step
target of a learned cost (:class:`~selfprior_mj.efe.LearnedCost`; the only one, the privileged
distance, is pipeline validation only).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from selfprior_mj import tasks
from selfprior_mj.babbling import training_babbler
from selfprior_mj.config import Config, validate
from selfprior_mj.efe import PreferredPrior
from selfprior_mj.provenance import run_record
from selfprior_mj.run_dir import RunDir
from selfprior_mj.seeds import training_env_seed
from selfprior_mj.training.agent import NonFiniteLoss, SelfPriorAgent
from selfprior_mj.training.checkpoint import read_checkpoint, write_checkpoint
from selfprior_mj.training.replay import Episode, Replay

__all__ = ["StageClock", "collect", "extend", "load_checkpoint", "train"]


@dataclass
class EpisodePlan:
    policy: str  # "random" or "agent"
    attach_step: int | None


def _plan(config: Config, episodes_done: int, rng: np.random.Generator) -> EpisodePlan:
    t = config.training
    random_phase = episodes_done < t.initial_episodes
    policy = "random" if random_phase or rng.random() >= t.policy_fraction else "agent"
    attach = None
    if rng.random() < t.sticker_fraction:
        low, high = t.sticker_attach
        attach = int(rng.integers(low, high + 1))
    return EpisodePlan(policy, attach)


def make_envs(config: Config, seed: int) -> list:
    """The run's ``training.envs`` environments, env ``i`` seeded
    :func:`~selfprior_mj.seeds.training_env_seed` ``(seed, i)``. A resumed run makes them with
    the same seeds and then restores their random states from the checkpoint
    (:func:`env_states`)."""
    t = config.training
    return [
        tasks.load(t.task, seed=training_env_seed(seed, i), episode_length=t.episode_length)
        for i in range(t.envs)
    ]


def collect(
    agent: SelfPriorAgent,
    envs: list,
    plans: list[EpisodePlan],
    config: Config,
    rng: np.random.Generator,
) -> tuple[list[Episode], list[dict]]:
    """Runs one episode in every environment at once; returns episodes and diagnostics."""
    t = config.training
    n = len(envs)
    babblers = [
        training_babbler(config.training, env.action_spec(), int(rng.integers(2**63)))
        for env in envs
    ]
    for env, plan in zip(envs, plans, strict=True):
        env.task.attach_step = plan.attach_step
    steps = [env.reset() for env in envs]
    n_actions = agent.n_actions
    device = agent.proprio_low.device
    state = agent.initial_state(n)
    prev_action = torch.zeros(n, n_actions, device=device)
    is_first = torch.ones(n, dtype=torch.bool, device=device)
    learned_cost = agent.learned_cost
    patches = agent.world_model.patches
    record = {
        k: [[] for _ in range(n)] for k in (*patches, "proprio", "prev_action", "cost_target")
    }
    diagnostics = [
        {"on_grid": 0, "height": 0.0, "distance": [], "removed_at": None} for _ in range(n)
    ]
    length = 0
    while True:
        skin = {
            patch: torch.as_tensor(np.stack([s.observation[patch] for s in steps]), device=device)
            for patch in patches
        }
        proprio = torch.as_tensor(
            np.stack([s.observation["proprioception"] for s in steps]), device=device
        )
        for i, (env, s) in enumerate(zip(envs, steps, strict=True)):
            for patch in patches:
                record[patch][i].append(Episode.quantise(s.observation[patch]))
            record["proprio"][i].append(s.observation["proprioception"])
            record["prev_action"][i].append(prev_action[i].cpu().numpy().copy())
            info = env.task.info(env.physics)
            distance = info["hand_to_sticker_distance"]
            if learned_cost is not None:  # what the learned cost regresses, read from the task
                record["cost_target"][i].append(learned_cost.target(info))
            diagnostics[i]["on_grid"] += info["hand_on_grid"]
            diagnostics[i]["height"] += info["hand_position"][2]
            if not math.isnan(distance):
                diagnostics[i]["distance"].append(distance)
        if steps[0].last():
            break
        policy_action, state = agent.step(state, prev_action, skin, proprio, is_first)
        policy_action = policy_action.cpu()
        actions = []
        for i, (plan, s) in enumerate(zip(plans, steps, strict=True)):
            if plan.policy == "random":
                action = babblers[i](s)
            else:
                noise = rng.normal(0.0, t.exploration_noise, n_actions)
                action = np.clip(policy_action[i].numpy() + noise, -1.0, 1.0).astype(np.float32)
            actions.append(action)
        was_on = [env.task.sticker_attached for env in envs]
        steps = [env.step(a) for env, a in zip(envs, actions, strict=True)]
        length += 1
        for i, env in enumerate(envs):
            if (
                was_on[i]
                and not env.task.sticker_attached
                and diagnostics[i]["removed_at"] is None
            ):
                diagnostics[i]["removed_at"] = length
        prev_action = torch.as_tensor(np.stack(actions), dtype=torch.float32, device=device)
        is_first = torch.zeros(n, dtype=torch.bool, device=device)
    episodes = []
    for i, plan in enumerate(plans):
        frames = len(record["proprio"][i])
        episodes.append(
            Episode(
                skin={patch: np.stack(record[patch][i]) for patch in patches},
                proprioception=np.stack(record["proprio"][i]).astype(np.float32),
                prev_action=np.stack(record["prev_action"][i]).astype(np.float32),
                sticker=plan.attach_step is not None,
                policy=plan.policy,
                cost_target=np.array(record["cost_target"][i], dtype=np.float32)
                if learned_cost is not None
                else None,
            )
        )
        d = diagnostics[i]
        d["on_grid"] /= frames
        d["height"] /= frames
        d["distance"] = float(np.mean(d["distance"])) if d["distance"] else None
        d.update(policy=plan.policy, sticker=plan.attach_step is not None)
    return episodes, diagnostics


def env_states(envs: list) -> list[dict]:
    """Each environment's ``RandomState`` as plain numbers and a tensor (checkpointable with
    ``weights_only``)."""
    states = []
    for env in envs:
        kind, keys, pos, has_gauss, cached = env.task.random.get_state()
        states.append(
            {
                "kind": str(kind),
                "keys": torch.as_tensor(np.asarray(keys, dtype=np.int64)),
                "pos": int(pos),
                "has_gauss": int(has_gauss),
                "cached_gaussian": float(cached),
            }
        )
    return states


def set_env_states(envs: list, states: list[dict]) -> None:
    """Restores what :func:`env_states` saved."""
    if len(states) != len(envs):
        raise ValueError(
            f"the checkpoint has {len(states)} environment states, the run {len(envs)}"
        )
    for env, state in zip(envs, states, strict=True):
        env.task.random.set_state(
            (
                state["kind"],
                state["keys"].numpy().astype(np.uint32),
                state["pos"],
                state["has_gauss"],
                state["cached_gaussian"],
            )
        )


def _save_checkpoint(
    run_dir: Path, agent: SelfPriorAgent, progress: dict, rng: np.random.Generator, envs: list
) -> None:
    """Everything a resumed run needs to continue exactly: the agent (networks, optimisers),
    the progress and every random stream of the training."""
    state = {
        "agent": agent.full_state(),
        "progress": dict(progress),
        "numpy_rng": rng.bit_generator.state,
        "torch_rng": torch.get_rng_state(),
        "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_initialized() else [],
        "env_rng": env_states(envs),
    }
    write_checkpoint(run_dir, state)


@contextlib.contextmanager
def own_stream(seed: int, device: str = "cpu"):
    """Runs the block in a torch random stream of its own, seeded by ``seed``, and restores the
    caller's stream afterwards (CPU, and the CUDA device when the run is on one): what the
    block draws leaves the training's stream untouched."""
    devices = [torch.device(device).index or 0] if str(device).startswith("cuda") else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield


def extend(run_dir: str | Path, episodes: int) -> Config:
    """Lengthens a run's schedule to ``episodes`` in all (the one change a run's config allows:
    everything else stays as it was trained); ``train(..., resume=True)`` then continues it.

    ``config.json`` gets the new ``training.episodes`` and ``run.json`` an ``extended`` record
    (from, to, when, git commit), so the run says how it came to its length. Raises
    ``ValueError`` if ``episodes`` is fewer than the run has already trained.
    """
    run = RunDir(run_dir)
    run.require_checkpoint("extend")
    config = Config.from_dict(run.read_json(run.config))
    # the progress only: no agent is built (load_checkpoint would build and fill one)
    checkpoint = read_checkpoint(run_dir)
    trained = checkpoint["progress"]["episodes"]
    if not isinstance(episodes, int) or episodes < trained:
        raise ValueError(
            f"{run_dir} has trained {trained} episodes; it can be extended to >= {trained}, "
            f"not {episodes!r}"
        )
    before = config.training.episodes
    config = dataclasses.replace(
        config, training=dataclasses.replace(config.training, episodes=episodes)
    )
    run.write_json(run.config, config.to_dict())
    stored = run.read_json(run.record)
    record = run_record()
    stored.setdefault("extended", []).append(
        {"from": before, "to": episodes, "trained_then": trained}
        | {key: record[key] for key in ("command", "started", "git")}
    )
    run.write_json(run.record, stored)
    return config


def load_checkpoint(
    run_dir: str | Path,
    preferred_prior: PreferredPrior | None = None,
    compile: bool | None = None,
) -> tuple[Config, SelfPriorAgent, dict]:
    """The run's config, its agent (networks and optimisers restored) and the checkpoint
    (read with ``weights_only``: see ``training.checkpoint``); ``compile`` overrides the run's
    ``training.compile`` (the same losses, eager or through ``torch.compile``)."""
    run = RunDir(run_dir)
    run.require_checkpoint()
    config = Config.from_dict(run.read_json(run.config))
    if compile is not None:
        config = dataclasses.replace(
            config, training=dataclasses.replace(config.training, compile=compile)
        )
    env = tasks.load(config.training.task)
    agent = SelfPriorAgent(config, env.observation_spec(), env.action_spec(), preferred_prior)
    checkpoint = read_checkpoint(run_dir)
    agent.load_full_state(checkpoint["agent"])
    return config, agent, checkpoint


def _on_device(agent: SelfPriorAgent, device: str) -> SelfPriorAgent:
    """Moves the agent (and its optimisers' state) to ``device``."""
    agent.to(device)
    for optimiser in agent.optimisers.values():
        for state in optimiser.state.values():
            for key, value in state.items():
                if torch.is_tensor(value) and key != "step":
                    state[key] = value.to(device)
    return agent


class StageClock:
    """Wall time by stage, summed into ``stages`` (a run's ``progress["stages"]``, which the
    checkpoint carries, so the sums cover a resumed run's every call).

    The first calls of the agent's compiled pieces (:attr:`SelfPriorAgent.compile_seconds`)
    are counted as ``compilation``, not as the stage they fell in.

    >>> stages = {}
    >>> with StageClock(stages)("training"):
    ...     pass
    >>> sorted(stages)
    ['compilation', 'training']
    """

    def __init__(self, stages: dict[str, float], agent: SelfPriorAgent | None = None) -> None:
        self.stages, self.agent = stages, agent

    @contextlib.contextmanager
    def __call__(self, stage: str):
        compiled = self._compiled()
        start = time.perf_counter()
        try:
            yield
        finally:
            compiling = self._compiled() - compiled
            elapsed = time.perf_counter() - start
            self.stages[stage] = self.stages.get(stage, 0.0) + elapsed - compiling
            self.stages["compilation"] = self.stages.get("compilation", 0.0) + compiling

    def _compiled(self) -> float:
        return getattr(self.agent, "compile_seconds", 0.0)


def _inside_pretraining(done: dict, t) -> bool:
    """The run has its initial episodes and still owes pretraining updates."""
    return done["episodes"] >= t.initial_episodes and done["updates"] < t.pretrain_updates


def _pretrain(agent, replay, rng, done, t, writer, clock, progress, start, envs, run_dir) -> None:
    """The model-only updates pretraining still owes, logged every 100 updates and checkpointed
    every ``t.pretrain_checkpoint_every`` (0: only the checkpoint after the episodes' cadence)."""
    every = t.pretrain_checkpoint_every or t.pretrain_updates
    bar = tqdm(
        total=t.pretrain_updates,
        initial=done["updates"],
        desc="pretraining",
        unit="update",
        disable=not progress,
        leave=False,
    )
    totals: dict[str, list[float]] = {}
    try:
        while done["updates"] < t.pretrain_updates:
            with clock("pretraining"):
                chunk = min(every - done["updates"] % every, t.pretrain_updates - done["updates"])
                for _ in range(chunk):
                    batch = replay.sample(t.batch, t.length, rng)
                    for key, value in agent.update(batch, rng, behaviour=False).items():
                        totals.setdefault(key, []).append(value)
                    done["updates"] += 1
                    bar.update()
                    if done["updates"] % 100 == 0:
                        for key, values in totals.items():
                            writer.add_scalar(key, float(np.mean(values)), done["updates"])
                        totals = {}
            if done["updates"] < t.pretrain_updates:
                with clock("pretraining"):
                    done["seconds"] = time.perf_counter() - start
                    _save_checkpoint(run_dir, agent, done, rng, envs)
    finally:
        bar.close()


def train(
    config: Config,
    run_dir: str | Path,
    seed: int = 0,
    resume: bool = False,
    progress: bool = True,
    evaluate_fn=None,
    preferred_prior: PreferredPrior | None = None,
    threads: int | None = None,
) -> Path:
    """Trains (or resumes) a run; returns its directory.

    Arguments:
        config: The run's configuration (ignored on resume: the run's own is used).
        run_dir: Where the run lives.
        seed: Seed of everything random in the run.
        resume: Continue the run in ``run_dir`` from its checkpoint.
        progress: Show a progress bar.
        evaluate_fn: ``(agent, config, progress) -> dict`` called every ``eval_every`` episodes.
        preferred_prior: A fixed preferred distribution over observations, for runs with
            ``efe.extrinsic > 0``.
        threads: torch threads, instead of ``training.threads`` (a grid runs one per trial).
            Bit-for-bit reproducibility holds for the same number of threads.
    """
    from torch.utils.tensorboard import SummaryWriter

    run_dir = Path(run_dir)
    run = RunDir(run_dir)
    if resume:
        config, agent, checkpoint = load_checkpoint(run_dir, preferred_prior)
        done = checkpoint["progress"]
        seed = run.read_json(run.record)["seed"]
        rng = np.random.default_rng()
        rng.bit_generator.state = checkpoint["numpy_rng"]
        torch.set_rng_state(checkpoint["torch_rng"])
        if checkpoint.get("cuda_rng"):
            torch.cuda.set_rng_state_all(checkpoint["cuda_rng"])
    else:
        validate(config)
        if run.checkpoint.exists():
            raise FileExistsError(f"{run_dir} already holds a run; pass --resume to continue it")
        run.episodes.mkdir(parents=True, exist_ok=True)
        run.write_json(run.config, config.to_dict())
        run.write_json(
            run.record,
            {
                "seed": seed,
                "threads": threads or config.training.threads or torch.get_num_threads(),
                **run_record(),
            },
        )
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        env = tasks.load(config.training.task)
        agent = SelfPriorAgent(config, env.observation_spec(), env.action_spec(), preferred_prior)
        done = {"episodes": 0, "updates": 0, "seconds": 0.0}
    t = config.training
    threads = threads or t.threads
    if threads:
        torch.set_num_threads(threads)
    agent = _on_device(agent, t.device)
    replay = Replay(t.replay_episodes)
    files = sorted(run.episodes.glob("*.npz"))
    for path in files[: done["episodes"]][-t.replay_episodes :]:
        replay.add(Episode.load(path))
    envs = make_envs(config, seed)
    if resume and "env_rng" in checkpoint:
        set_env_states(envs, checkpoint["env_rng"])
    elif resume:  # a checkpoint that predates the environments' states in it
        warnings.warn(
            f"{run.checkpoint} carries no environment states; the environments are "
            "reseeded, so the resumed run differs from an uninterrupted one",
            stacklevel=2,
        )
        envs = make_envs(config, seed + 7919 * done["episodes"])
    writer = SummaryWriter(str(run.tensorboard))
    bar = tqdm(
        total=t.episodes,
        initial=done["episodes"],
        desc=f"training {run_dir.name}",
        unit="episode",
        disable=not progress,
    )
    start, since_checkpoint = time.perf_counter() - done["seconds"], 0
    clock = StageClock(done.setdefault("stages", {}), agent)
    # A checkpoint written inside pretraining already holds the episodes that pretraining
    # follows: the first pass of the loop goes straight back to the updates it still owes.
    resumed_in_pretraining = resume and _inside_pretraining(done, t)
    try:
        while done["episodes"] < t.episodes:
            if resumed_in_pretraining:
                episodes, diagnostics, resumed_in_pretraining = [], [], False
            else:
                plans = [_plan(config, done["episodes"] + i, rng) for i in range(len(envs))]
                with clock("training"):
                    episodes, diagnostics = collect(agent, envs, plans, config, rng)
            for episode, d in zip(episodes, diagnostics, strict=True):
                episode.save(run.episodes / f"{done['episodes']:06d}.npz")
                replay.add(episode)
                done["episodes"] += 1
                since_checkpoint += 1
                kind = f"{d['policy']}_{'sticker' if d['sticker'] else 'clean'}"
                writer.add_scalar(f"diagnostics/{kind}/on_grid", d["on_grid"], done["episodes"])
                writer.add_scalar(
                    f"diagnostics/{kind}/height_mm", 1e3 * d["height"], done["episodes"]
                )
                if d["sticker"]:
                    writer.add_scalar(
                        f"diagnostics/{kind}/removed",
                        d["removed_at"] is not None,
                        done["episodes"],
                    )
                    if d["distance"] is not None:
                        writer.add_scalar(
                            f"diagnostics/{kind}/distance_mm",
                            1e3 * d["distance"],
                            done["episodes"],
                        )
            bar.update(len(episodes))
            if _inside_pretraining(done, t):
                _pretrain(
                    agent, replay, rng, done, t, writer, clock, progress, start, envs, run_dir
                )
                # The one-off pretraining is no episode's cost: restart the bar's clock so that
                # its rate and ETA are the training's, not the pretraining's.
                bar.unpause()
            elif done["episodes"] >= t.initial_episodes:
                totals: dict[str, list[float]] = {}
                with clock("training"):
                    for _ in range(t.updates_per_episode * len(envs)):
                        batch = replay.sample(t.batch, t.length, rng)
                        for key, value in agent.update(batch, rng).items():
                            totals.setdefault(key, []).append(value)
                        done["updates"] += 1
                for key, values in totals.items():
                    writer.add_scalar(key, float(np.mean(values)), done["updates"])
                bar.set_postfix(
                    updates=done["updates"], efe=f"{np.mean(totals.get('efe/total', [0])):.1f}"
                )
            done["seconds"] = time.perf_counter() - start
            writer.add_scalar("time/hours", done["seconds"] / 3600, done["episodes"])
            if t.eval_every and evaluate_fn and done["episodes"] % t.eval_every < len(envs):
                with (
                    clock("periodic evaluation"),
                    own_stream(seed * 1_000_003 + done["episodes"], t.device),
                ):
                    result = evaluate_fn(agent, config, done)
                run.append_eval(result)
                for key, value in result.items():
                    if key not in ("episodes_done", "updates", "hours") and isinstance(
                        value, (int, float)
                    ):
                        writer.add_scalar(f"eval/{key}", value, done["episodes"])
            if since_checkpoint >= t.checkpoint_every or done["episodes"] >= t.episodes:
                with clock("training"):
                    _save_checkpoint(run_dir, agent, done, rng, envs)
                since_checkpoint = 0
    except NonFiniteLoss as err:
        raise NonFiniteLoss(
            f"{err} after {done['updates']} updates; the run stopped and its last checkpoint "
            f"({run.checkpoint}) is intact"
        ) from None
    finally:
        bar.close()
        writer.close()
    return run_dir
