"""The discrete model (§3.1, Appendix A.1) and protocol (§4.1): Table 2, Eqs. 9-12, the self-prior,
and the protocol's outcomes as thresholds."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from selfprior_mj.discrete import (
    DiscreteAgent,
    DiscreteEnvironment,
    DiscreteWorld,
    SelfPrior,
    enumerate_policies,
    expected_free_energy,
    policy_distribution,
    posterior,
)
from selfprior_mj.discrete.agent import ambiguity
from selfprior_mj.discrete.experiment import PHASES, ProtocolConfig, run_protocol

WORLD = DiscreteWorld()
ROOT = Path(__file__).resolve().parents[1]


# -- Table 2 and the exact model -----------------------------------------------------------------


def test_table_2_indexing() -> None:
    assert WORLD.n_observations == 40 and WORLD.n_states == 20
    assert WORLD.describe(0) == "touch 000, hand 0"
    assert WORLD.describe(1) == "touch 000, hand 1"
    assert WORLD.describe(28) == "touch 101, hand 3"
    assert WORLD.describe(39) == "touch 111, hand 4"
    # o = 28: hand on sensor 3 (bit 3) with the sticker on sensor 1 (bit 1).
    assert WORLD.observation(hand=3, slot=WORLD.slot_of(1)) == 28
    assert WORLD.observation(hand=0, slot=0) == 0  # hand off the arm, no sticker: no touch
    assert WORLD.observation(hand=2, slot=0) == 0b010 * 5 + 2
    assert WORLD.observation(hand=4, slot=WORLD.slot_of(3)) == 0b001 * 5 + 4
    # The hand on the sticker is a single touch: the same observation as the bare hand there.
    assert WORLD.observation(hand=2, slot=WORLD.slot_of(2)) == WORLD.observation(hand=2, slot=0)


def test_state_and_action_codes() -> None:
    assert WORLD.state(hand=3, slot=2) == 2 * 5 + 3
    assert [WORLD.move(2, a) for a in (0, 1, 2)] == [2, 1, 3]  # stay, left, right
    assert WORLD.move(0, 1) == 0 and WORLD.move(4, 2) == 4  # clipped at the ends
    with pytest.raises(ValueError, match="sensor"):
        WORLD.slot_of(0)


def test_A_and_B_are_exact() -> None:
    A, B = WORLD.likelihood(), WORLD.transitions()
    np.testing.assert_array_equal(A.sum(axis=0), 1.0)
    np.testing.assert_array_equal(B.sum(axis=1), 1.0)
    for hand, slot in itertools.product(range(5), range(4)):
        s = WORLD.state(hand, slot)
        assert A[WORLD.observation(hand, slot), s] == 1.0
        for action in range(3):
            assert B[action, WORLD.state(WORLD.move(hand, action), slot), s] == 1.0
    assert np.all(ambiguity(A) == 0.0)


def test_the_world_is_parameterised() -> None:
    world = DiscreteWorld(n_positions=7, sensor_positions=(1, 2, 3, 4, 5))
    assert world.n_observations == 2**5 * 7 and world.n_states == 6 * 7
    agent = DiscreteAgent(world, horizon=3, seed=0)
    agent.observe(DiscreteEnvironment(world, hand=6, sticker=2).observe())
    assert agent.plan().shape == (27,)
    with pytest.raises(ValueError):
        DiscreteWorld(n_positions=3, sensor_positions=(1, 3))


# -- Eq. 9: the posterior --------------------------------------------------------------------------


def test_posterior_of_an_unambiguous_observation_is_certain() -> None:
    A = WORLD.likelihood()
    o = WORLD.observation(hand=4, slot=WORLD.slot_of(1))  # touch 100, hand 4: sticker at 1
    phi = posterior(A[o], np.full(20, 1 / 20))
    expected = np.zeros(20)
    expected[WORLD.state(4, WORLD.slot_of(1))] = 1.0
    np.testing.assert_allclose(phi, expected)


def test_posterior_of_the_hand_on_the_sticker_is_ambiguous() -> None:
    """Touch 100 with the hand at 1: no sticker, or the sticker under the hand. A uniform prior
    splits evenly; a prior that expects the sticker (0.9) keeps it (0.9): Bayes in Eq. 9."""
    A = WORLD.likelihood()
    o = WORLD.observation(hand=1, slot=0)
    bare, covered = WORLD.state(1, 0), WORLD.state(1, WORLD.slot_of(1))
    phi = posterior(A[o], np.full(20, 1 / 20))
    assert phi[bare] == pytest.approx(0.5) and phi[covered] == pytest.approx(0.5)
    prior = np.full(20, 0.1 / 18)
    prior[covered], prior[bare] = 0.9 * 0.9, 0.1 * 0.9
    prior /= prior.sum()
    phi = posterior(A[o], prior)
    assert phi[covered] == pytest.approx(0.9) and phi[bare] == pytest.approx(0.1)


def test_posterior_is_softmax_of_log_likelihood_plus_log_prior() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        likelihood, prior = rng.random(6), rng.dirichlet(np.ones(6))
        logits = np.log(likelihood) + np.log(prior)
        np.testing.assert_allclose(
            posterior(likelihood, prior), np.exp(logits) / np.exp(logits).sum()
        )


def test_an_observation_the_prior_rules_out_falls_back_on_the_likelihood() -> None:
    """The caregiver attaches the sticker: B predicted 'no sticker' with certainty."""
    A = WORLD.likelihood()
    prior = np.zeros(20)
    prior[WORLD.state(4, 0)] = 1.0
    o = WORLD.observation(hand=4, slot=WORLD.slot_of(1))
    phi = posterior(A[o], prior)
    assert phi[WORLD.state(4, WORLD.slot_of(1))] == pytest.approx(1.0)
    assert np.all(np.isfinite(phi))


# -- Eq. 11: expected free energy, Eq. 12: the policy ----------------------------------------------


def test_efe_of_a_certain_step_is_the_surprise_of_its_observation() -> None:
    """One step from a certain state: G = D_KL[one-hot || C] = -log C(o)."""
    A, B = WORLD.likelihood(), WORLD.transitions()
    C = np.random.default_rng(1).dirichlet(np.ones(40))
    phi = np.zeros(20)
    phi[WORLD.state(2, 0)] = 1.0
    G = expected_free_energy(phi, A, B, np.log(C), horizon=1)
    for action, hand in zip((0, 1, 2), (2, 1, 3), strict=True):
        assert G[action] == pytest.approx(-np.log(C[WORLD.observation(hand, 0)]))
    uniform = expected_free_energy(phi, A, B, np.log(np.full(40, 1 / 40)), horizon=4)
    np.testing.assert_allclose(uniform, 4 * np.log(40))  # all 81 policies equal at t = 0


def test_efe_adds_ambiguity_and_risk_on_a_hand_worked_model() -> None:
    """Two states, two observations, A = [[.9, .5], [.1, .5]], B = identity, phi = (.25, .75),
    C = (.8, .2): q_o = A phi = (.6, .4), ambiguity = .25 H(.9, .1) + .75 H(.5, .5),
    risk = .6 log(.6/.8) + .4 log(.4/.2)."""
    A = np.array([[0.9, 0.5], [0.1, 0.5]])
    B = np.eye(2)[None]
    phi, C = np.array([0.25, 0.75]), np.array([0.8, 0.2])
    h = lambda p: -sum(x * math.log(x) for x in p)
    expected = 0.25 * h((0.9, 0.1)) + 0.75 * h((0.5, 0.5))
    expected += 0.6 * math.log(0.6 / 0.8) + 0.4 * math.log(0.4 / 0.2)
    (G,) = expected_free_energy(phi, A, B, np.log(C), horizon=1)
    assert G == pytest.approx(expected)
    (G2,) = expected_free_energy(phi, A, B, np.log(C), horizon=2)
    assert G2 == pytest.approx(2 * expected)  # beliefs unchanged by B = identity


def test_vectorised_efe_equals_a_loop_over_policies() -> None:
    A, B = WORLD.likelihood(), WORLD.transitions()
    rng = np.random.default_rng(2)
    policies = enumerate_policies(3, 4)
    for _ in range(5):
        phi, log_C = rng.dirichlet(np.ones(20)), np.log(rng.dirichlet(np.ones(40)))
        G = expected_free_energy(phi, A, B, log_C, horizon=4)
        for index, policy in enumerate(policies):
            belief, total = phi, 0.0
            for action in policy:
                belief = B[action] @ belief
                q = A @ belief
                total += sum(p * (math.log(p) - c) for p, c in zip(q, log_C, strict=True) if p > 0)
            assert G[index] == pytest.approx(total, rel=1e-10), policy


def test_81_policies_are_every_4_step_action_sequence_in_base_3_order() -> None:
    policies = enumerate_policies(3, 4)
    assert policies.shape == (81, 4)
    assert {tuple(p) for p in policies} == set(itertools.product(range(3), repeat=4))
    for index, policy in enumerate(policies):
        assert index == sum(a * 3 ** (3 - k) for k, a in enumerate(policy))


def test_policy_distribution_is_softmax_of_minus_G_and_sampling_follows_it() -> None:
    G = np.array([1.0, 2.0, 3.0])
    p = policy_distribution(G)
    np.testing.assert_allclose(p, np.exp(-G) / np.exp(-G).sum())
    agent = DiscreteAgent(WORLD, seed=0)
    draws = np.bincount([agent.select(G) for _ in range(20_000)], minlength=3) / 20_000
    np.testing.assert_allclose(draws, p, atol=0.015)


# -- the self-prior ------------------------------------------------------------------------------------


def test_self_prior_starts_uniform_and_learns_frequencies_with_a_pseudo_count() -> None:
    prior = SelfPrior(40)
    np.testing.assert_allclose(prior.probabilities, 1 / 40)
    for o in [3] * 30 + [7] * 10:
        prior.update(o)
    assert prior.probabilities[3] == pytest.approx(31 / 80)
    assert prior.probabilities[7] == pytest.approx(11 / 80)
    assert prior.probabilities[0] == pytest.approx(1 / 80)  # never seen: small, finite
    assert np.all(np.isfinite(prior.log_probabilities))
    with pytest.raises(ValueError, match="pseudo_count"):
        SelfPrior(40, pseudo_count=0)


def test_babbling_teaches_the_bare_arm() -> None:
    """After babbling without a sticker, the five bare-arm observations hold nearly all of C."""
    agent, env = DiscreteAgent(WORLD, seed=0), DiscreteEnvironment(WORLD, hand=2)
    for _ in range(5000):
        env.step(agent.babble(env.observe()))
    bare = [WORLD.observation(h, 0) for h in range(5)]
    assert agent.self_prior.probabilities[bare].sum() > 0.99
    assert agent.self_prior.probabilities[bare].min() > 0.15


# -- the protocol ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_protocol() -> tuple[dict, dict]:
    trace, probes = run_protocol(ProtocolConfig(), seed=0)
    return trace, {(p.after_steps, p.sticker): p for p in probes}


def test_protocol_outcomes_match_the_paper(paper_protocol) -> None:
    _, probes = paper_protocol
    for sticker in (1, 2, 3):  # t = 0, uniform C: random-like
        p = probes[(0, sticker)]
        assert abs(p.reach_rate - p.random_reach_rate) <= 0.15
        assert abs(p.dwell_fraction - p.random_dwell_fraction) <= 0.1
    for sticker in (1, 3):  # after babbling: reaches (Fig. 5b)
        p = probes[(10_000, sticker)]
        assert p.reach_rate >= 0.95 and p.dwell_fraction >= 0.8
    after = {s: probes[(30_000, s)] for s in (1, 3)}  # after adapting to 3 (Fig. 6)
    assert after[1].reach_rate >= 0.95 and after[1].dwell_fraction >= 0.8
    assert after[3].reach_rate <= 0.85 and after[3].dwell_fraction <= 0.5
    assert all(p.trials >= 100 for p in probes.values())


def test_trace_records_every_step_as_documented(paper_protocol) -> None:
    trace, _ = paper_protocol
    T = len(trace["hand"])
    assert T == 10_000 + 20_000 + 3 * 2 * 20
    assert trace["posterior"].shape == (T, 20) and trace["C"].shape == (T, 40)
    assert trace["G"].shape == (T, 81) and trace["policies"].shape == (81, 4)
    babbling = np.isin(trace["phase"], [PHASES.index("babbling"), PHASES.index("adaptation")])
    assert np.isnan(trace["G"][babbling]).all() and (trace["policy"][babbling] == -1).all()
    assert np.isfinite(trace["G"][~babbling]).all() and (trace["policy"][~babbling] >= 0).all()
    # The executed action is the selected policy's first action; obs matches hand and sticker.
    planned = ~babbling
    np.testing.assert_array_equal(
        trace["action"][planned], trace["policies"][trace["policy"][planned], 0]
    )
    for t in range(0, T, 997):
        sticker = int(trace["sticker"][t])
        slot = WORLD.slot_of(None if sticker < 0 else sticker)
        assert trace["obs"][t] == WORLD.observation(int(trace["hand"][t]), slot)
        np.testing.assert_allclose(trace["posterior"][t].sum(), 1.0)
    # The hand moves by the recorded actions.
    moved = trace["hand"][1:] - trace["hand"][:-1]
    continuing = trace["phase"][1:] == trace["phase"][:-1]
    expected = np.array(
        [
            WORLD.move(h, a) - h
            for h, a in zip(trace["hand"][:-1], trace["action"][:-1], strict=True)
        ]
    )
    same_sticker = trace["sticker"][1:] == trace["sticker"][:-1]
    np.testing.assert_array_equal(
        moved[continuing & same_sticker], expected[continuing & same_sticker]
    )


def test_the_self_prior_learns_only_while_babbling(paper_protocol) -> None:
    trace, _ = paper_protocol
    C, phase = trace["C"], trace["phase"]
    for name in ("t0_probe", "reaching_probe", "adapted_probe"):
        steps = np.flatnonzero(phase == PHASES.index(name))
        np.testing.assert_array_equal(C[steps], np.broadcast_to(C[steps[0]], C[steps].shape))
    np.testing.assert_allclose(C[0], 1 / 40)


def test_same_seed_same_run_other_seed_other_run() -> None:
    config = ProtocolConfig(babbling_steps=300, adaptation_steps=300, trials_per_start=3)
    (a, pa), (b, pb), (c, _) = (run_protocol(config, seed=s) for s in (5, 5, 6))
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert pa == pb
    assert not np.array_equal(a["hand"], c["hand"])


def test_command_writes_trace_metrics_and_figures(tmp_path: Path) -> None:
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "selfprior_mj.discrete",
            "--seed",
            "0",
            "--out",
            str(tmp_path),
            "--babbling-steps",
            "400",
            "--adaptation-steps",
            "400",
            "--trials-per-start",
            "2",
        ],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    assert "reach" in done.stdout and str(tmp_path / "metrics.json") in done.stdout
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert [(p["after_steps"], p["sticker"]) for p in metrics["probes"]] == [
        (steps, sticker) for steps in (0, 400, 800) for sticker in (1, 2, 3)
    ]
    assert set(metrics["probes"][0]) >= {
        "after_steps",
        "sticker",
        "reach_rate",
        "dwell_fraction",
        "random_reach_rate",
        "random_dwell_fraction",
    }
    assert metrics["seed"] == 0 and "git" in metrics["run"] and "versions" in metrics["run"]
    with np.load(tmp_path / "trace.npz") as trace:
        assert {
            "hand",
            "sticker",
            "obs",
            "posterior",
            "G",
            "policy",
            "action",
            "phase",
            "C",
            "policies",
        } <= set(trace.files)
    for name in ("fig4_self_prior", "fig5a_before", "fig5b_after", "fig6_adapted"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
