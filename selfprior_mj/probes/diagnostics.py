r"""What the self-prior prefers, by frame type (evaluation only).

The agent filters babbling episodes (its own policy is not used); every frame is scored by the
self-prior on the embedded observation of its posterior state, :math:`\log \tilde p(\hat o_t)`
— the density the agent plans with — and sorted by what the evaluation-only state of the task
says it shows:

- ``clean/no_touch``, ``clean/touch``: no sticker; the hand off the skin or touching it.
- ``sticker/no_touch``: the sticker alone on the skin (the hand away or raised).
- ``sticker/touch_elsewhere``: sticker and hand touch both visible.
- ``sticker/covering``: the hand within reach of the sticker (3-D distance <= 10 mm), the sticker
  still showing.
- ``sticker/hidden``: the hand hides the sticker: the frame is exactly the one the skin would give
  without it (a full-pressure touch over it).

For reaching to emerge, ``sticker/hidden`` (and ``sticker/covering``) must be more familiar than
``sticker/no_touch`` and ``sticker/touch_elsewhere``. None of this reaches training.

:func:`efe_of_scripted_reach` asks the same question of whole reaches: what the model's EFE
says of a scripted reach and removal (:func:`~selfprior_mj.probes.scripted.scripted_reach`)
as it happens, and in imagination from the moment the sticker appears — whether the model and
its self-prior give an actor anything to learn from, apart from how well the actor learns.
:func:`self_prior_by_distance` holds the hand pressed at a distance from the sticker and reads
the self-prior and the actor there; :func:`sticker_in_imagination` asks whether imagination
keeps the sticker once the hand moves away from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from selfprior_mj.babbling import UniformBabbling
from selfprior_mj.evaluation.episode import EVAL_SEED_BASE, evaluation_env
from selfprior_mj.probes.scripted import (
    lattice_step_towards,
    on_the_skin,
    reaching_hand,
    scripted_reach,
)
from selfprior_mj.training.agent import SelfPriorAgent
from selfprior_mj.world_model import Imagination, LatentState, imagine, open_loop

__all__ = [
    "FRAME_TYPES",
    "babbling_states",
    "decoded_sticker",
    "efe_of_scripted_reach",
    "self_prior_by_distance",
    "self_prior_by_frame_type",
    "sticker_in_imagination",
]

FRAME_TYPES = (
    "clean/no_touch",
    "clean/touch",
    "sticker/no_touch",
    "sticker/touch_elsewhere",
    "sticker/covering",
    "sticker/hidden",
)


class _Posterior:
    """The model's posterior over one episode, one observation at a time, whatever acts (a
    babbling or scripted policy, never the agent's actor): ``observe`` then ``acted``."""

    def __init__(self, model: SelfPriorAgent) -> None:
        self.model = model
        self.device = model.proprio_low.device
        self.state = model.initial_state(1)
        self._prev_action = torch.zeros(1, model.n_actions, device=self.device)

    def observe(self, observation: dict[str, np.ndarray], first: bool) -> LatentState:
        _, self.state = self.model.step_one(self.state, self._prev_action, observation, first)
        return self.state

    def acted(self, action: np.ndarray) -> None:
        self._prev_action = torch.as_tensor(action, dtype=torch.float32, device=self.device)[None]


def _frame_type(env) -> str:
    """The frame's type of :data:`FRAME_TYPES`: a hand touches when it presses the skin under it
    within its grid (any hand, on any patch); the sticker is hidden when its patch feels the same
    with it and without it."""
    task, physics = env.task, env.physics
    hand_touch = any(
        w < patch.grid.touch_range and patch.grid.contains(u, v)
        for patch, (u, v, w) in physics.hands_on_skin()
    )
    if not task.sticker_attached:
        return "clean/touch" if hand_touch else "clean/no_touch"
    patch = physics.sticker_patch
    if np.array_equal(
        physics.touch(sticker_on=True)[patch], physics.touch(sticker_on=False)[patch]
    ):
        return "sticker/hidden"
    distance = task.hand_to_sticker_distance(physics)
    if not math.isnan(distance) and distance <= task.reach_distance(physics):
        return "sticker/covering"
    return "sticker/touch_elsewhere" if hand_touch else "sticker/no_touch"


def _babbling_frames(
    model: SelfPriorAgent,
    task: str,
    seeds: range | list[int],
    episode_length: int,
    attach_step: int,
    babbling_bias: tuple[float, ...] | None,
    sticker_position: tuple[float, float] | None = None,
):
    """Yields ``(env, posterior state)`` for every frame of biased-babbling episodes on the
    evaluation seeds, the sticker attached at ``attach_step`` (at ``sticker_position``, or at
    random) (the agent's policy is not used)."""
    model.eval()
    for k in seeds:
        env = evaluation_env(
            task, k, attach_step, episode_length, sticker_position=sticker_position
        )
        babble = UniformBabbling(env.action_spec(), EVAL_SEED_BASE + k, babbling_bias or None)
        time_step = env.reset()
        posterior = _Posterior(model)
        while True:
            yield env, posterior.observe(time_step.observation, time_step.first())
            if time_step.last():
                break
            action = babble(time_step)
            posterior.acted(action)
            time_step = env.step(action)


@torch.no_grad()
def babbling_states(
    model: SelfPriorAgent,
    task: str = "sticker_reach",
    seeds: range | list[int] = range(4),
    episode_length: int = 250,
    attach_step: int | None = 0,
    babbling_bias: tuple[float, ...] | None = None,
    sticker_position: tuple[float, float] | None = None,
) -> dict[str, LatentState]:
    """The posterior states of biased-babbling episodes, ``(N, ...)`` per frame type of
    :data:`FRAME_TYPES` (types with no frame are left out): fixed sets of the model's own
    sensations to score a changing self-prior on (:mod:`selfprior_mj.habituation`)."""
    found: dict[str, list[LatentState]] = {}
    frames = _babbling_frames(
        model, task, seeds, episode_length, attach_step, babbling_bias, sticker_position
    )
    for env, state in frames:
        found.setdefault(_frame_type(env), []).append(state)
    return {name: LatentState.stack(v, 0).flatten() for name, v in found.items()}


@torch.no_grad()
def self_prior_by_frame_type(
    model: SelfPriorAgent,
    task: str = "sticker_reach",
    seeds: range | list[int] = range(8),
    episode_length: int = 500,
    attach_step: int = 100,
    babbling_bias: tuple[float, ...] | None = None,
) -> dict[str, dict[str, float]]:
    """Mean (and count) of :math:`\\log \\tilde p(\\hat o_t)` per frame type over babbling
    episodes with a sticker attached at ``attach_step``."""
    scores: dict[str, list[float]] = {name: [] for name in FRAME_TYPES}
    frames = _babbling_frames(model, task, seeds, episode_length, attach_step, babbling_bias)
    for env, state in frames:
        scores[_frame_type(env)].append(float(model.self_prior_log_prob(state)[0]))
    return {
        name: {"log_prob": float(np.mean(v)) if v else float("nan"), "frames": len(v)}
        for name, v in scores.items()
    }


@torch.no_grad()
def decoded_sticker(
    model: SelfPriorAgent,
    task: str = "sticker_reach",
    seeds: range | list[int] = range(4),
    episode_length: int = 150,
    attach_step: int = 20,
    babbling_bias: tuple[float, ...] | None = None,
) -> dict[str, float]:
    """Does the world model see the sticker? Over babbling episodes with a sticker, the median of
    the posterior's decoded touch on the taxels the sticker lights and the hand does not press
    (the truth there is 1; a model that ignores the sticker decodes ~0 and its self-prior cannot
    see it)."""
    values: list[float] = []
    frames = _babbling_frames(model, task, seeds, episode_length, attach_step, babbling_bias)
    for env, state in frames:
        if not env.task.sticker_attached:
            continue
        mask = _sticker_taxels(env.physics)
        if mask.any():
            skin, _ = model.world_model.decode(state)
            decoded = skin[env.physics.sticker_patch][0].cpu().numpy()
            values.append(float(decoded[mask].mean()))
    return {
        "intensity": float(np.median(values)) if values else float("nan"),
        "frames": len(values),
    }


@dataclass
class _Held:
    """Where :func:`_hold_near_sticker` stopped: the env, the posterior after the held frame,
    the unit vector from the sticker outwards, the hand held there, and what filtered that frame
    (the state and action before it, the frame itself)."""

    env: object
    state: LatentState
    away: np.ndarray
    hand: str
    before: LatentState
    prev_action: torch.Tensor
    observation: dict

    def without_sticker(self, model: SelfPriorAgent) -> LatentState:
        """The posterior had the held frame been felt without the sticker (the same pose, the
        skin's frame with the sticker off), filtered from the same state and action."""
        frame = dict(self.observation, **self.env.physics.touch(sticker_on=False))
        return model.step_one(self.before, self.prev_action, frame, False)[1]


def _hold_near_sticker(
    model: SelfPriorAgent, task: str, k: int, distance_mm: float, hold: int, max_steps: int
) -> _Held | None:
    """Evaluation seed ``k`` with the sticker on at step 5 (removal off, so the hand may stay in
    reach): the hand nearest the sticker then
    (:func:`~selfprior_mj.probes.scripted.reaching_hand`) slides on the skin of the sticker's
    patch, by the scripted lattice (:func:`~selfprior_mj.probes.scripted.lattice_step_towards`),
    to the point ``distance_mm`` from the sticker's centre on the line towards where the hand
    was, and the model filters every frame. Returns the :class:`_Held` at the ``hold``-th frame
    within 1.5 mm of the point, or ``None`` if the hand never got there in ``max_steps``."""
    env = evaluation_env(task, k, attach_step=5, episode_length=max_steps)
    env.task.removal_steps = 10**9
    physics = env.physics
    time_step = env.reset()
    posterior = _Posterior(model)
    target, away, hand, held = None, None, None, 0
    while not time_step.last():
        before, prev_action = posterior.state, posterior._prev_action
        state = posterior.observe(time_step.observation, time_step.first())
        if env.task.sticker_attached and target is None:
            hand, patch = reaching_hand(env), physics.sticker_patch
            sticker = physics.sticker_position()
            away = physics.hand_position(hand, patch)[:2] - sticker
            away = away / max(float(np.linalg.norm(away)), 1e-9)
            target = (*(sticker + away * distance_mm / 1000), 0.0)
        if target is not None:
            u, v, w = physics.hand_position(hand, patch)
            held += math.hypot(u - target[0], v - target[1]) < 1.5e-3 and w < 1e-3
            if held == hold:
                return _Held(env, state, away, hand, before, prev_action, time_step.observation)
        action = (
            lattice_step_towards(env, on_the_skin(env, hand, target[:2]), hand)
            if target is not None
            else np.zeros(model.n_actions)
        )
        posterior.acted(action)
        time_step = env.step(action)
    return None


@torch.no_grad()
def self_prior_by_distance(
    model: SelfPriorAgent,
    task: str = "sticker_reach",
    seeds: range | list[int] = range(8),
    distances_mm: tuple[float, ...] = (0, 3, 6, 9, 12, 15, 20, 30),
    hold: int = 6,
    max_steps: int = 150,
) -> dict:
    """What the self-prior and the actor make of the hand pressed on the skin at a distance from
    the sticker (evaluation only).

    Per evaluation seed and distance ``d``: the sticker goes on at step 5; a scripted hand
    (:func:`~selfprior_mj.probes.scripted.lattice_step_towards`) slides on the skin to the
    point ``d`` mm from the sticker's centre on the line towards where the hand was, and stays
    (the task's removal is switched off for the probe, so ``d <= 10`` mm does not remove it).
    The model filters every frame; at the ``hold``-th frame within 1.5 mm of the point:

    - ``log_prob``: the self-prior's log-density of the posterior state;
    - ``approach_mm``: how far the actor's mean action would move the hand towards the sticker
      (mm, > 0 towards it);
    - ``removal_gain``: the self-prior's log-density of the same frame felt without the sticker
      minus ``log_prob`` (nats): what removing the sticker would bring the self-prior term of
      Eq. 24 there. It is 0 where the frame without the sticker is the frame felt; near 0
      where the hand covers the sticker, it says the EFE pays for covering the sticker but not
      for the steps that remove it.

    Returns per-distance medians over the seeds whose point the hand reached (``episodes``),
    with the 3-D hand-sticker distance where it was held (``held_at_mm``).
    Reaching and removal need ``log_prob`` to rise all the way to ``d = 0`` and ``approach_mm``
    to stay positive down to the 10 mm of reach; a plateau or a sign change beyond 10 mm is
    where a policy parks beside the sticker.
    """
    model.eval()
    rows: dict[float, list[tuple[float, ...]]] = {float(d): [] for d in distances_mm}
    for k in seeds:
        for d, scored in rows.items():
            held = _hold_near_sticker(model, task, k, d, hold, max_steps)
            if held is None:
                continue  # the point is off the workspace or the grid
            env, state = held.env, held.state
            physics = env.physics
            log_prob = float(model.self_prior_log_prob(state)[0])
            clean = float(model.self_prior_log_prob(held.without_sticker(model))[0])
            mean_action = model.actor(model.features(state), deterministic=True)[0].cpu().numpy()
            before = env.task.hand_to_sticker_distance(physics)
            start = physics.joint_positions()
            _step_joints(physics, mean_action)
            moved = (
                env.task.hand_to_sticker_distance(physics)
                if env.task.pose_is_valid(physics)
                else before
            )
            physics.set_joint_positions(start)
            scored.append((log_prob, 1000 * (before - moved), 1000 * before, clean - log_prob))

    def median(column: int) -> list[float]:
        return [float(np.median([r[column] for r in v])) if v else math.nan for v in rows.values()]

    return {
        "distances_mm": list(rows),
        "log_prob": median(0),
        "approach_mm": median(1),
        "held_at_mm": median(2),
        "removal_gain": median(3),
        "episodes": [len(v) for v in rows.values()],
    }


def _step_joints(physics, action: np.ndarray) -> None:
    """Moves the controlled joints by one action, clipped to their ranges, as the task does
    (without its workspace rule): for probes that try a move and set the pose back."""
    joints = physics.controlled_joints
    physics.set_joint_positions(
        joints.clip(physics.joint_positions() + joints.step_sizes * action)
    )


def _sticker_taxels(physics) -> np.ndarray:
    """The taxels of the sticker's patch (:attr:`~selfprior_mj.body.InfantPhysics.sticker_patch`)
    that the sticker lights and no hand presses (the truth there is 1)."""
    patch = physics.sticker_patch
    return (physics.touch(sticker_on=True)[patch] > 0.99) & (
        physics.touch(sticker_on=False)[patch] < 0.01
    )


def _decoded_sticker(model, state: LatentState, patch: str, taxels: np.ndarray) -> float:
    """Mean decoded touch of ``state`` on ``taxels`` of ``patch`` (over the state's batch)."""
    skin, _ = model.world_model.decode(state)
    decoded = skin[patch]
    return float(decoded[:, torch.as_tensor(taxels, device=decoded.device)].mean())


def _imagined_sticker(model, state, actions, patch: str, taxels: np.ndarray, samples: int):
    """Mean decoded touch on ``taxels`` of ``patch`` after imagining ``actions`` from
    ``state``."""
    imagined = _imagine_open_loop(model, state, actions, samples)
    last = imagined.states
    last = LatentState(last.h[-1], last.s[-1], last.mean[-1], last.std[-1])
    return _decoded_sticker(model, last, patch, taxels)


@torch.no_grad()
def sticker_in_imagination(
    model: SelfPriorAgent,
    task: str = "sticker_reach",
    seeds: range | list[int] = range(8),
    distance_mm: float = 20.0,
    steps: int = 15,
    moves: int = 3,
    samples: int = 16,
    max_steps: int = 150,
) -> dict:
    """Does the world model's imagination keep a sticker the hand moves away from? (evaluation
    only).

    Per evaluation seed, the hand is held pressed ``distance_mm`` from the sticker (as in
    :func:`self_prior_by_distance`), then the model imagines ``steps`` steps open loop
    (``samples`` futures): keeping still (``still``), or ``moves`` lattice steps straight away
    from the sticker and then still (``moved``). The last imagined state is decoded on the
    taxels the sticker lights, for real, where the hand then is (the truth is 1, the sticker has
    not moved); ``posterior`` is the same read from the held frame's posterior. A model whose
    imagination keeps the sticker only while the hand keeps still makes any movement look like
    a way to be rid of it: an actor trained in it is paid for leaving as much as for staying.
    Returns medians over the seeds the probe reached, and ``moved_to_mm``, the median distance
    after the moves. The imagined futures are seeded by the evaluation seed: a rerun gives the
    same numbers.
    """
    model.eval()
    rows = []
    for k in seeds:
        held = _hold_near_sticker(model, task, k, distance_mm, 6, max_steps)
        if held is None:
            continue
        env, state, away = held.env, held.state, held.away
        physics, joints = env.physics, env.physics.controlled_joints
        taxels = _sticker_taxels(physics)
        if not taxels.any():
            continue
        patch = physics.sticker_patch
        posterior = _decoded_sticker(model, state, patch, taxels)
        far = (*(physics.sticker_position() + away * (distance_mm + 30) / 1000), 0.0)
        start, plan = physics.joint_positions(), []
        for _ in range(moves):
            plan.append(lattice_step_towards(env, far, held.hand))
            _step_joints(physics, plan[-1])
        moved_to, moved_taxels = (
            env.task.hand_to_sticker_distance(physics),
            _sticker_taxels(physics),
        )
        physics.set_joint_positions(start)
        if not moved_taxels.any():
            continue
        plan += [np.zeros(len(joints))] * (steps - moves)
        # imagination samples the prior: seeded by the evaluation seed, torch's stream untouched
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(EVAL_SEED_BASE + k)
            still = _imagined_sticker(
                model, state, [np.zeros(len(joints))] * steps, patch, taxels, samples
            )
            moved = _imagined_sticker(model, state, plan, patch, moved_taxels, samples)
        rows.append((posterior, still, moved, 1000 * moved_to))
    columns = np.array(rows).reshape(-1, 4)
    median = [float(np.median(c)) if len(c) else math.nan for c in columns.T]
    return {
        "posterior": median[0],
        "still": median[1],
        "moved": median[2],
        "moved_to_mm": median[3],
        "episodes": len(rows),
    }


def _filter(
    model: SelfPriorAgent, observations: list[dict[str, np.ndarray]], actions: np.ndarray
) -> tuple[np.ndarray, list[LatentState]]:
    """Posterior states and EFE totals of one observed episode (``actions[t]`` followed
    observation ``t``)."""
    posterior = _Posterior(model)
    totals, states = [], []
    for t, observation in enumerate(observations):
        state = posterior.observe(observation, t == 0)
        totals.append(float(model.efe(state)[0][0]))
        states.append(state)
        if t < len(actions):
            posterior.acted(actions[t])
    return np.asarray(totals), states


def _imagine_open_loop(
    model: SelfPriorAgent, start: LatentState, actions, samples: int
) -> Imagination:
    """The imagination (``world_model.imagine``) of an open-loop action sequence from
    ``samples`` copies of the batch-1 state ``start`` (the prior samples each copy on its own)."""
    device = start.h.device
    copies = start.index(torch.zeros(samples, dtype=torch.long, device=device))
    return imagine(model.world_model.rssm.prior, copies, open_loop(actions), len(actions))


def _imagined_efe(model: SelfPriorAgent, start: LatentState, actions: np.ndarray, samples: int):
    """Sum over the steps of the mean imagined EFE of an open-loop action sequence."""
    if not len(actions):
        return 0.0
    future = _imagine_open_loop(model, start, actions, samples).future
    return float(model.efe(future)[0].mean(-1).sum())


@torch.no_grad()
def efe_of_scripted_reach(
    model: SelfPriorAgent,
    task: str = "sticker_reach",
    seeds: range | list[int] = range(8),
    attach_step: int = 100,
    episode_length: int = 300,
    after_steps: int = 50,
    samples: int = 16,
    travel: str = "lifted",
) -> dict:
    """The model's EFE along scripted reaches and removals (evaluation only).

    Per evaluation seed, the scripted reacher (still before the sticker comes, then to it, lifted
    or sliding on the skin as ``travel`` says) is filtered by the model and every frame scored by its EFE:

    - ``before`` / ``attached`` / ``after``: mean EFE before attachment, while the sticker is on
      and over the ``after_steps`` after removal;
    - ``after_never_attached``: the same frames after removal scored as if no sticker had ever
      been (the sticker erased from every earlier frame): ``after - after_never_attached`` is
      what the model's memory keeps of a sticker that is gone (0 for a model that trusts what
      it feels);
    - ``imagined_reach`` / ``imagined_still``: from the first frame that shows the sticker,
      the imagined EFE summed over the actor's horizon for the scripted actions that followed
      and for keeping still (``samples`` imagined futures each, seeded by the evaluation seed:
      a rerun gives the same numbers). Reaching pays in the model when
      ``imagined_reach < imagined_still``.
    """
    model.eval()
    horizon = model.config.actor_critic.horizon
    episodes = []
    for k in seeds:
        env = evaluation_env(task, k, attach_step, episode_length)
        act = scripted_reach(env, k, travel)
        time_step = env.reset()
        observed, erased, actions, attached = [], [], [], []
        while True:
            observed.append(dict(time_step.observation))
            erased.append(dict(time_step.observation, **env.physics.touch(sticker_on=False)))
            attached.append(env.task.sticker_attached)
            if time_step.last():
                break
            actions.append(act(time_step))
            time_step = env.step(actions[-1])
        attached_ = np.asarray(attached)
        seen, states = _filter(model, observed, np.stack(actions))
        never, _ = _filter(model, erased, np.stack(actions))
        gone = np.flatnonzero(~attached_ & (np.arange(len(attached_)) > attach_step))
        removal = int(gone[0]) if len(gone) else None
        after = slice(removal, removal + after_steps) if removal is not None else slice(0, 0)
        plan = np.stack(actions[attach_step : attach_step + horizon])
        # imagination samples the prior: seeded by the evaluation seed, torch's stream untouched
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(EVAL_SEED_BASE + k)
            imagined_reach = _imagined_efe(model, states[attach_step], plan, samples)
            imagined_still = _imagined_efe(
                model, states[attach_step], np.zeros_like(plan), samples
            )
        episodes.append(
            {
                "seed": k,
                "removed_at": None if removal is None else removal - attach_step,
                "before": float(seen[:attach_step].mean()),
                "attached": float(seen[attach_step:removal].mean()),
                "after": float(seen[after].mean()) if removal is not None else math.nan,
                "after_never_attached": (
                    float(never[after].mean()) if removal is not None else math.nan
                ),
                "imagined_reach": imagined_reach,
                "imagined_still": imagined_still,
            }
        )
    keys = [key for key in episodes[0] if key not in ("seed", "removed_at")]
    summary = {key: float(np.nanmean([e[key] for e in episodes])) for key in keys}
    summary["reach_pays"] = float(
        np.mean([e["imagined_reach"] < e["imagined_still"] for e in episodes])
    )
    return {"episodes": episodes, **summary}
