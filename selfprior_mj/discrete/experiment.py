r"""The paper's discrete protocol (§4.1, Figs. 4-6), its probes and its trace.

The scripted run is one continuous life of one agent, whose self-prior learns from every
observation it experiences:

1. ``t0_probe``: uniform ``C``; the caregiver puts the sticker at 1 (the hand at 4): behaviour is
   random (Fig. 5a).
2. ``babbling``: 10,000 steps of motor babbling (uniformly random actions), no sticker (Fig. 4,
   left).
3. ``reaching_probe``: sticker at 1 (hand at 4), then moved to 3: the hand goes to each (Fig. 5b).
4. ``adaptation``: 20,000 more babbling steps with the sticker at 3 (Fig. 4, right).
5. ``adapted_probe``: sticker at 1, then at 3: reaching for 1, no consistent reaching for 3
   (Fig. 6).

The self-prior learns while the agent babbles (phases 2 and 4); during the short scripted probes
it is held fixed, as the paper's Fig. 5a implies (at t = 0 "the expected free energy [is] equal
for all policies", which a self-prior learning from the probe's own frames would not keep: 20
frames of one scene against a pseudo-count of 1 make that scene the most familiar one). At the
start of each scripted probe the caregiver places the hand at ``probe_start_hand`` and the
agent's belief is reset to uniform (it has just been handed a new scene).

**Metrics** are measured on frozen copies of the agent's self-prior at the three points where
the paper probes (after 0, 10,000 and 30,000 babbling steps), so that measuring does not change
the subject: for every sticker position, ``trials_per_start`` trials start from each non-sticker
hand position (uniform belief, learning off) and last ``trial_steps`` steps. The **reach rate**
is the fraction of trials in which the hand is on the sticker within ``reach_within`` steps; the
**dwell fraction** is the fraction of the trials' steps with the hand on the sticker. The same
trials with uniformly random actions give the random baseline.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from selfprior_mj.discrete.agent import DiscreteAgent, SelfPrior
from selfprior_mj.discrete.model import DiscreteEnvironment, DiscreteWorld

__all__ = ["PHASES", "ProtocolConfig", "Trace", "probe", "run_protocol"]

PHASES = ("t0_probe", "babbling", "reaching_probe", "adaptation", "adapted_probe")


@dataclass(frozen=True)
class ProtocolConfig:
    """The protocol's parameters; the defaults are the paper's (§4.1)."""

    n_positions: int = 5
    """Hand positions."""
    sensor_positions: tuple[int, ...] = (1, 2, 3)
    """Where the tactile sensors are."""
    horizon: int = 4
    """Policy length: 3**4 = 81 policies."""
    pseudo_count: float = 1.0
    """Self-prior pseudo-count per observation (keeps log C finite)."""
    babbling_steps: int = 10_000
    """Phase 2: babbling without a sticker."""
    adaptation_steps: int = 20_000
    """Phase 4: babbling with the sticker at ``adaptation_sticker``."""
    adaptation_sticker: int = 3
    """Where the sticker stays during phase 4."""
    probe_stickers: tuple[int, ...] = (1, 3)
    """Scripted probes: where the caregiver puts the sticker, in turn."""
    probe_steps: int = 20
    """Steps per sticker placement in the scripted probes."""
    probe_start_hand: int = 4
    """Hand position at the start of each scripted probe (Fig. 5b: 4)."""
    trials_per_start: int = 25
    """Metric trials from each non-sticker start position (4 starts: 100 trials)."""
    trial_steps: int = 20
    """Steps per metric trial (the dwell window)."""
    reach_within: int = 8
    """A trial reaches when the hand is on the sticker within this many steps."""

    @property
    def world(self) -> DiscreteWorld:
        return DiscreteWorld(self.n_positions, self.sensor_positions)


@dataclass
class Trace:
    """Per-step record of the scripted run (see ``save`` for the file's fields)."""

    n_policies: int
    hand: list = field(default_factory=list)
    sticker: list = field(default_factory=list)
    obs: list = field(default_factory=list)
    posterior: list = field(default_factory=list)
    G: list = field(default_factory=list)
    policy: list = field(default_factory=list)
    action: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    C: list = field(default_factory=list)

    def record(
        self,
        env: DiscreteEnvironment,
        observation: int,
        agent: DiscreteAgent,
        action: int,
        phase: int,
        G: np.ndarray | None = None,
        policy: int = -1,
    ) -> None:
        sticker = env.sticker
        self.hand.append(env.hand)
        self.sticker.append(-1 if sticker is None else sticker)
        self.obs.append(observation)
        self.posterior.append(agent.phi.copy())
        self.G.append(np.full(self.n_policies, np.nan) if G is None else G)
        self.policy.append(policy)
        self.action.append(action)
        self.phase.append(phase)
        self.C.append(agent.self_prior.probabilities.copy())

    def arrays(self, policies: np.ndarray) -> dict[str, np.ndarray]:
        """The trace as arrays: one row per step ``t``.

        ``hand``, ``sticker`` (-1: none), ``obs`` (Table-2 index), ``posterior`` (phi_t after
        observing ``obs[t]``), ``G`` (every policy's EFE from phi_t and ``C[t]``; NaN when the
        agent babbles), ``policy`` (index, -1 when babbling), ``action``, ``phase`` (index into
        ``phase_names``), ``C`` (the self-prior in use at t: counts through ``obs[t]``), plus
        ``policies`` (each policy's action codes) and ``phase_names``.
        """
        return {
            "hand": np.array(self.hand, dtype=np.int8),
            "sticker": np.array(self.sticker, dtype=np.int8),
            "obs": np.array(self.obs, dtype=np.int16),
            "posterior": np.array(self.posterior, dtype=np.float64),
            "G": np.array(self.G, dtype=np.float64),
            "policy": np.array(self.policy, dtype=np.int16),
            "action": np.array(self.action, dtype=np.int8),
            "phase": np.array(self.phase, dtype=np.int8),
            "C": np.array(self.C, dtype=np.float64),
            "policies": policies.astype(np.int8),
            "phase_names": np.array(PHASES),
        }


@dataclass(frozen=True)
class ProbeResult:
    """One probe condition's metrics."""

    after_steps: int
    sticker: int
    reach_rate: float
    dwell_fraction: float
    random_reach_rate: float
    random_dwell_fraction: float
    trials: int


def probe(
    config: ProtocolConfig,
    self_prior: SelfPrior,
    sticker: int,
    after_steps: int,
    rng: np.random.Generator,
) -> ProbeResult:
    """Reach rate and dwell fraction for one sticker position, for the agent (with a frozen copy
    of ``self_prior``) and for uniformly random actions, on the same trials."""
    world = config.world
    starts = [p for p in range(world.n_positions) if p != sticker]
    agent = DiscreteAgent(world, config.horizon, learn=False, seed=int(rng.integers(2**63)))
    agent.self_prior = self_prior.copy()
    results = {}
    for policy_kind in ("agent", "random"):
        reached, dwell = [], []
        for start in starts:
            for _ in range(config.trials_per_start):
                env = DiscreteEnvironment(world, hand=start, sticker=sticker)
                agent.reset()
                on_sticker = []
                observation = env.observe()
                for _ in range(config.trial_steps):
                    if policy_kind == "agent":
                        action = agent.act(observation)[0]
                    else:
                        action = int(rng.integers(world.n_actions))
                    observation = env.step(action)
                    on_sticker.append(env.hand == sticker)
                reached.append(any(on_sticker[: config.reach_within]))
                dwell.append(np.mean(on_sticker))
        results[policy_kind] = (float(np.mean(reached)), float(np.mean(dwell)))
    return ProbeResult(
        after_steps=after_steps,
        sticker=sticker,
        reach_rate=results["agent"][0],
        dwell_fraction=results["agent"][1],
        random_reach_rate=results["random"][0],
        random_dwell_fraction=results["random"][1],
        trials=len(starts) * config.trials_per_start,
    )


def run_protocol(
    config: ProtocolConfig, seed: int = 0, progress: bool = False
) -> tuple[dict[str, np.ndarray], list[ProbeResult]]:
    """Runs the scripted life and the metric probes. Returns the trace arrays and the probes."""
    from tqdm.auto import tqdm

    world = config.world
    agent_seed, probe_seed = np.random.SeedSequence(seed).spawn(2)
    agent = DiscreteAgent(world, config.horizon, config.pseudo_count, seed=agent_seed)
    trace = Trace(len(agent.policies))
    env = DiscreteEnvironment(world, hand=config.probe_start_hand)
    snapshots: list[tuple[int, SelfPrior]] = []
    total = config.babbling_steps + config.adaptation_steps
    bar = tqdm(total=total, desc="discrete protocol", unit="step", disable=not progress)

    def scripted_probe(phase: int) -> None:
        env.place_hand(config.probe_start_hand)
        agent.reset()
        agent.learn = False
        for sticker in config.probe_stickers:
            env.place_sticker(sticker)
            for _ in range(config.probe_steps):
                observation = env.observe()
                action, G, policy = agent.act(observation)
                trace.record(env, observation, agent, action, phase, G, policy)
                env.step(action)
        agent.learn = True

    def babble(phase: int, steps: int, sticker: int | None) -> None:
        env.place_sticker(sticker)
        agent.reset()
        for _ in range(steps):
            observation = env.observe()
            action = agent.babble(observation)
            trace.record(env, observation, agent, action, phase)
            env.step(action)
            bar.update()

    snapshots.append((0, agent.self_prior.copy()))
    scripted_probe(PHASES.index("t0_probe"))
    babble(PHASES.index("babbling"), config.babbling_steps, None)
    snapshots.append((config.babbling_steps, agent.self_prior.copy()))
    scripted_probe(PHASES.index("reaching_probe"))
    babble(PHASES.index("adaptation"), config.adaptation_steps, config.adaptation_sticker)
    snapshots.append((total, agent.self_prior.copy()))
    scripted_probe(PHASES.index("adapted_probe"))
    bar.close()

    rng = np.random.default_rng(probe_seed)
    probes = [
        probe(config, self_prior, sticker, after_steps, rng)
        for after_steps, self_prior in snapshots
        for sticker in world.sensor_positions
    ]
    return trace.arrays(agent.policies), probes


def config_dict(config: ProtocolConfig) -> dict:
    """The configuration as JSON-ready values."""
    values = asdict(config)
    values["sensor_positions"] = list(config.sensor_positions)
    values["probe_stickers"] = list(config.probe_stickers)
    return values
