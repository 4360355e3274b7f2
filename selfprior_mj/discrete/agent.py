r"""Categorical active inference with a learned self-prior (§3.1, Appendix A.1).

Each equation is one pure function; :class:`DiscreteAgent` strings them together.

- Eq. 9, posterior: :math:`\phi_t = \sigma(\log(A \cdot o_t) + \log(B_{a_{t-1}} \phi_{t-1}))`.
- Eq. 10, self-prior: :math:`\tilde P(o^I_t) = \mathrm{Cat}(C)`, ``C`` the empirical frequency of
  the observations experienced so far (:class:`SelfPrior`).
- Eq. 11, expected free energy of one step:
  :math:`G = (B_a \phi) \cdot H[A] + D_{KL}[A B_a \phi \,\|\, C]`, summed over the steps of a
  policy, beliefs propagated along imagined time :math:`\phi_{t+\tau} = B_{a_{t+\tau-1}}
  \phi_{t+\tau-1}`.
- Eq. 12, policy: :math:`P(\pi) = \sigma(-G)`; a policy is sampled and its first action taken.

References:
    | Emergence of Goal-Directed Behaviors via Active Inference with Self-Prior (Kim et al.)
    | Active Inference: The Free Energy Principle in Mind, Brain, and Behavior (Parr et al., 2022)
"""

from __future__ import annotations

import numpy as np

from selfprior_mj.discrete.model import DiscreteWorld

__all__ = [
    "DiscreteAgent",
    "SelfPrior",
    "ambiguity",
    "enumerate_policies",
    "expected_free_energy",
    "policy_distribution",
    "posterior",
]


def _log(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(x)


def posterior(likelihood_row: np.ndarray, prior: np.ndarray) -> np.ndarray:
    r"""Eq. 9: :math:`\phi = \sigma(\log(A \cdot o) + \log(\text{prior}))`.

    Arguments:
        likelihood_row: :math:`A \cdot o`, the likelihood of the observed ``o`` under each
            state, shape ``(n_states,)`` (the row ``A[o]`` for a one-hot ``o``).
        prior: :math:`B_{a_{t-1}} \phi_{t-1}`, shape ``(n_states,)``.

    When the observation is impossible under the prior (every state that could produce it has
    prior 0: the caregiver moved the sticker, which ``B`` does not predict), the prior carries no
    information about it and the posterior is the normalised likelihood.
    """
    logits = _log(likelihood_row) + _log(prior)
    peak = logits.max()
    if peak == -np.inf:
        logits = _log(likelihood_row)
        peak = logits.max()
        if peak == -np.inf:
            raise ValueError("the observation has likelihood 0 under every state")
    weights = np.exp(logits - peak)
    return weights / weights.sum()


def ambiguity(A: np.ndarray) -> np.ndarray:
    r""":math:`H[A]`: the entropy of each state's observation distribution, shape ``(n_states,)``.
    Zero for the exact, deterministic ``A`` of §4.1."""
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(A > 0, A * np.log(A), 0.0)
    return -terms.sum(axis=0)


def enumerate_policies(n_actions: int, horizon: int) -> np.ndarray:
    """All ``n_actions ** horizon`` action sequences, shape ``(n_policies, horizon)``.

    Policy ``i`` is ``i`` written in base ``n_actions``, first action most significant, so
    ``policies[i, 0] == i // n_actions ** (horizon - 1)``.
    """
    if n_actions < 1 or horizon < 1:
        raise ValueError(f"need n_actions >= 1 and horizon >= 1, got {n_actions}, {horizon}")
    index = np.arange(n_actions**horizon)
    powers = n_actions ** np.arange(horizon - 1, -1, -1)
    return (index[:, None] // powers[None, :]) % n_actions


def expected_free_energy(
    phi: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    log_C: np.ndarray,
    horizon: int,
    H_A: np.ndarray | None = None,
) -> np.ndarray:
    r"""Eq. 11 summed over a policy: :math:`G(\pi) = \sum_{\tau=1}^{N} (B_{a_\tau}\phi_{\tau-1})
    \cdot H[A] + D_{KL}[A B_{a_\tau} \phi_{\tau-1} \,\|\, C]`, for every policy at once.

    Beliefs are propagated down the tree of action sequences (3 + 9 + 27 + 81 nodes for 3
    actions and horizon 4): each node's one-step free energy is computed once and added to every
    policy that passes through it. No Python loop runs over policies.

    Arguments:
        phi: Current posterior, ``(n_states,)``.
        A: Likelihood, ``(n_observations, n_states)``.
        B: Transitions, ``(n_actions, n_states, n_states)``.
        log_C: Log self-prior, ``(n_observations,)``.
        horizon: Policy length ``N``.
        H_A: :func:`ambiguity` of ``A``, if already computed.

    Returns:
        ``G`` of each policy in the order of :func:`enumerate_policies`, ``(n_actions ** N,)``.
    """
    n_actions, n_states = B.shape[0], B.shape[1]
    H_A = ambiguity(A) if H_A is None else H_A
    # All actions' transitions side by side: (belief @ B_all)[:, a * S + s'] = (B_a belief)[s'].
    B_all = B.transpose(2, 0, 1).reshape(n_states, n_actions * n_states)
    beliefs = phi[None, :]
    G = np.zeros(1)
    for _ in range(horizon):
        # Children of every node, node-major: child index = node * n_actions + action.
        beliefs = (beliefs @ B_all).reshape(-1, n_states)
        q_o = beliefs @ A.T
        log_q = np.zeros_like(q_o)
        np.log(q_o, out=log_q, where=q_o > 0)
        kl = (q_o * log_q).sum(axis=1) - q_o @ log_C
        G = np.repeat(G, n_actions) + kl + beliefs @ H_A
    return G


def policy_distribution(G: np.ndarray) -> np.ndarray:
    r"""Eq. 12: :math:`P(\pi) = \sigma(-G)`."""
    weights = np.exp(-(G - G.min()))
    return weights / weights.sum()


class SelfPrior:
    r"""``C``: the empirical frequency of the observations experienced so far (Eq. 10).

    :math:`C_o = (n_o + \alpha) / (n + \alpha K)` with ``n_o`` the count of observation ``o``,
    ``K`` the number of observations and a pseudo-count ``alpha`` (1 by default: Laplace's rule).
    With no experience ``C`` is uniform, as in the paper; the pseudo-count keeps
    never-experienced observations at a small but finite probability, so that
    :math:`\log C` and the KL term of Eq. 11 stay finite.

    Arguments:
        n_observations: ``K``.
        pseudo_count: ``alpha`` > 0.
    """

    def __init__(self, n_observations: int, pseudo_count: float = 1.0) -> None:
        if pseudo_count <= 0:
            raise ValueError(
                f"pseudo_count must be > 0 (it keeps log C finite), got {pseudo_count}"
            )
        self.pseudo_count = float(pseudo_count)
        self.counts = np.zeros(n_observations)
        self._refresh()

    def _refresh(self) -> None:
        total = self.counts + self.pseudo_count
        self.probabilities = total / total.sum()
        self.log_probabilities = np.log(self.probabilities)

    def update(self, observation: int) -> None:
        """Counts one more experience of ``observation``."""
        self.counts[observation] += 1.0
        self._refresh()

    def copy(self) -> SelfPrior:
        other = SelfPrior(len(self.counts), self.pseudo_count)
        other.counts = self.counts.copy()
        other._refresh()
        return other


class DiscreteAgent:
    """An agent with exact ``A`` and ``B``, a learned self-prior, and 81-policy planning.

    Arguments:
        world: The environment's layout (the agent's model is exact, §3.1).
        horizon: Policy length (4 in the paper: 3**4 = 81 policies).
        pseudo_count: The self-prior's pseudo-count.
        learn: Whether observations update the self-prior.
        seed: Seed of policy sampling.

    Example:
        >>> from selfprior_mj.discrete.model import DiscreteEnvironment
        >>> world = DiscreteWorld()
        >>> env = DiscreteEnvironment(world, hand=4, sticker=1)
        >>> agent = DiscreteAgent(world, seed=0)
        >>> agent.observe(env.observe())
        >>> agent.plan().shape, agent.policies.shape
        ((81,), (81, 4))
    """

    def __init__(
        self,
        world: DiscreteWorld,
        horizon: int = 4,
        pseudo_count: float = 1.0,
        learn: bool = True,
        seed: int | None = None,
    ) -> None:
        self.world = world
        self.horizon = int(horizon)
        self.A = world.likelihood()
        self.B = world.transitions()
        self.H_A = ambiguity(self.A)
        self.policies = enumerate_policies(world.n_actions, self.horizon)
        self.self_prior = SelfPrior(world.n_observations, pseudo_count)
        self.learn = learn
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        """Forgets the current belief (uniform prior over states) and the last action."""
        self.phi = np.full(self.world.n_states, 1.0 / self.world.n_states)
        self.last_action: int | None = None

    def observe(self, observation: int) -> None:
        """Updates the posterior (Eq. 9) and, when learning, the self-prior."""
        prior = self.phi if self.last_action is None else self.B[self.last_action] @ self.phi
        self.phi = posterior(self.A[observation], prior)
        if self.learn:
            self.self_prior.update(observation)

    def plan(self) -> np.ndarray:
        """``G`` of every policy from the current posterior and self-prior (Eq. 11)."""
        return expected_free_energy(
            self.phi, self.A, self.B, self.self_prior.log_probabilities, self.horizon, self.H_A
        )

    def select(self, G: np.ndarray) -> int:
        """Samples a policy index from :math:`\\sigma(-G)` (Eq. 12)."""
        cumulative = np.cumsum(policy_distribution(G))
        index = int(np.searchsorted(cumulative, self.rng.random() * cumulative[-1], side="right"))
        return min(index, len(G) - 1)

    def act(self, observation: int) -> tuple[int, np.ndarray, int]:
        """Observes, plans, samples a policy and returns ``(action, G, policy)``."""
        self.observe(observation)
        G = self.plan()
        policy = self.select(G)
        self.last_action = int(self.policies[policy, 0])
        return self.last_action, G, policy

    def babble(self, observation: int) -> int:
        """Motor babbling: observes (and learns), then takes a uniformly random action."""
        self.observe(observation)
        self.last_action = int(self.rng.integers(self.world.n_actions))
        return self.last_action
