"""The presets and command-line overrides (selfprior_mj.config): the paper preset is Table 3 row
by row, and overrides parse or say what is valid."""

from __future__ import annotations

import dataclasses
import json

import pytest

from selfprior_mj.config import Config, TrainingConfig, apply_overrides, debug, paper, preset
from selfprior_mj.config.presets import INFANT_BABBLING_BIAS
from selfprior_mj.efe import PrivilegedDistance, learned_cost_for
from selfprior_mj.probes.babbling import where_the_hand_rests

# -- the paper's sizes -------------------------------------------------------------------------


def test_paper_preset_matches_table_3() -> None:
    c = paper()
    assert c.encoder.channels == (4, 8, 16, 16) and c.encoder.kernels == (4, 4, 4, 2)
    assert (c.encoder.mlp_hidden, c.encoder.mlp_layers, c.encoder.embedding) == (32, 2, 64)
    assert (c.rssm.deterministic, c.rssm.stochastic, c.rssm.hidden) == (200, 30, 200)
    assert (c.rssm.free_nats, c.rssm.kl_scale, c.rssm.lr) == (3.0, 2.0, 1e-3)
    assert (c.self_prior.transforms, c.self_prior.hidden, c.self_prior.sticker_fraction) == (
        3,
        64,
        0.05,
    )
    a = c.actor_critic
    assert (a.hidden, a.layers, a.lr, a.discount, a.lambda_, a.horizon) == (
        200,
        3,
        1e-3,
        0.99,
        0.95,
        15,
    )
    assert c.efe.action_entropy == 1e-4 and c.efe.self_prior == 1.0
    assert c.efe.extrinsic == 0.0 and c.efe.information_gain == 0.0
    t = c.training
    assert (t.episode_length, t.initial_episodes, t.episodes, t.replay_episodes) == (
        1000,
        100,
        2000,
        450,
    )
    assert (t.updates_per_episode, t.batch, t.length, t.grad_clip) == (100, 50, 50, 100.0)
    assert (t.exploration_noise, t.policy_fraction, t.sticker_fraction) == (0.3, 0.5, 0.5)


def test_only_the_privileged_preset_selects_a_learned_cost_and_drops_the_self_prior() -> None:
    """Pipeline validation only: ``efe.privileged_reward`` selects the privileged distance as
    the EFE's learned cost in place of the self-prior; every other preset has none, as the
    paper's EFE has none."""
    c = preset("privileged")
    assert c.efe.privileged_reward and c.efe.self_prior == 0.0
    assert isinstance(learned_cost_for(c.efe, 12), PrivilegedDistance)
    for name in ("paper", "cpu", "debug"):
        assert learned_cost_for(preset(name).efe, 12) is None


# -- overrides ---------------------------------------------------------------------------------


def test_overrides_parse_and_bad_ones_say_what_is_valid() -> None:
    c = apply_overrides(
        preset("cpu"),
        [
            "training.episodes=80",
            "efe.information_gain=0.5",
            "training.sticker_attach=(5, 9)",
            "actor_critic.inputs=stochastic",
        ],
    )
    assert c.training.episodes == 80 and c.efe.information_gain == 0.5
    assert c.training.sticker_attach == (5, 9) and c.actor_critic.inputs == "stochastic"
    assert Config.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    for bad, message in [
        ("training.epsiodes=3", "fields"),
        ("trainin.episodes=3", "sections"),
        ("training.episodes=many", "bad value"),
        ("episodes=3", "section"),
        ("actor_critic.inputs=both", "inputs"),
        ("training.length=5000", "length"),
    ]:
        with pytest.raises(ValueError, match=message):
            apply_overrides(preset("cpu"), [bad])
    with pytest.raises(ValueError, match="presets"):
        preset("gpu")


def test_unknown_self_prior_modalities_say_what_is_valid() -> None:
    with pytest.raises(ValueError, match="touch\\+proprioception, touch, proprioception"):
        apply_overrides(debug(), ["self_prior.modalities=vision"])


# -- what a body's preset asks of its babbling -------------------------------------------------


@pytest.mark.parametrize("name", ["cpu", "arm5"])
def test_the_presets_babbling_rests_the_hand_on_the_skin(name: str) -> None:
    """``training.babbling_bias`` lowers the babbling hand onto the skin, so that over the grid it
    touches (height within the tactile range) nearly always: a pressed touch is familiar to the
    self-prior, and a sticker under the hand is covered (the ``cpu`` preset's reason for the
    bias, which a body with more joints must meet through the joints that lower its hand)."""
    rest = where_the_hand_rests(preset(name).training, seeds=range(4))
    assert rest.frames > 200
    assert rest.touching >= 0.9, rest.describe()


def test_the_whole_infants_babbling_hands_rest_on_the_skin_as_often_as_the_papers() -> None:
    """Under its bias, each babbling hand of the whole infant presses the skin under it at least
    as often as the paper's hand does under the ``cpu`` preset's."""
    paper_rest = where_the_hand_rests(preset("cpu").training, seeds=range(4))
    infant_rest = where_the_hand_rests(preset("infant").training, seeds=range(4))
    assert len(INFANT_BABBLING_BIAS) == 10
    assert infant_rest.touching_steps >= paper_rest.touching_steps, infant_rest.describe()


def test_the_cpu_preset_is_the_screens_package_n() -> None:
    """The CPU default is the learner the robustness screen froze (docs/experiments.md, package
    N): the tactile decoder given the decoded pose, tactile standard deviation 0.5, the
    categorical stochastic state (30 groups of 16 classes, DreamerV3's 1% mix), 1200
    episodes."""
    c = preset("cpu")
    assert c.encoder.tactile_given_pose and c.rssm.tactile_std == 0.5
    assert (c.rssm.latent, c.rssm.stochastic, c.rssm.classes, c.rssm.unimix) == (
        "categorical",
        30,
        16,
        0.01,
    )
    assert c.training.episodes == 1200
    assert c.rssm.state_size == 480


@pytest.mark.parametrize(
    ("name", "task"), [("arm5", "sticker_reach_arm5"), ("infant", "sticker_reach_infant")]
)
def test_the_other_bodies_presets_are_cpu_but_for_the_task_and_the_bias(name, task) -> None:
    """``arm5`` and ``infant`` change from ``cpu`` only what their docstrings list: the task and
    the babbling bias on the joints that lower their hands; the learner and the schedule are the
    same."""
    cpu_, other = preset("cpu"), preset(name)
    changed = {
        field
        for field in TrainingConfig.__dataclass_fields__
        if getattr(cpu_.training, field) != getattr(other.training, field)
    }
    assert changed == {"task", "babbling_bias"}
    assert (other.training.task, other.training.episodes) == (task, 1200)
    assert dataclasses.replace(other, preset="cpu", training=cpu_.training) == cpu_
