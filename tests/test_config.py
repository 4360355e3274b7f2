"""The typed config: choices checked when a config is built, presets, and run directories."""

from __future__ import annotations

import dataclasses
import json
import re
import typing
from pathlib import Path

import pytest

from selfprior_mj import config as configs
from selfprior_mj.config import Config, apply_overrides, choices, preset, validate

ROOT = Path(__file__).resolve().parents[1]

SECTIONS = {f.name: f.default_factory for f in dataclasses.fields(Config) if f.name != "preset"}

LITERAL_FIELDS = [
    (section, f.name, choices(kind, f.name))
    for section, kind in SECTIONS.items()
    for f in dataclasses.fields(kind)
    if choices(kind, f.name)
]


def test_every_field_with_a_fixed_set_of_values_is_a_literal() -> None:
    assert {f"{s}.{name}": valid for s, name, valid in LITERAL_FIELDS} == {
        "rssm.free_nats_over": ("step", "batch"),
        "rssm.latent": ("gaussian", "categorical"),
        "self_prior.episodes": ("all", "random"),
        "self_prior.modalities": ("touch+proprioception", "touch", "proprioception"),
        "actor_critic.inputs": ("stochastic", "full"),
        "actor_critic.gradient": ("dynamics", "reinforce"),
    }


@pytest.mark.parametrize(("section", "name", "valid"), LITERAL_FIELDS)
def test_a_bad_choice_is_refused_when_the_config_is_built(section, name, valid) -> None:
    message = f"{section}.{name} must be one of {', '.join(valid)}, not 'bogus'"
    with pytest.raises(ValueError, match=re.escape(message)):
        SECTIONS[section](**{name: "bogus"})
    with pytest.raises(ValueError, match=re.escape(message)):  # an override rebuilds a section
        apply_overrides(configs.debug(), [f"{section}.{name}=bogus"])
    with pytest.raises(ValueError, match=re.escape(message)):  # so does a stored config.json
        Config.from_dict({section: {name: "bogus"}})
    for value in valid:
        assert getattr(SECTIONS[section](**{name: value}), name) == value


@pytest.mark.parametrize("text", ["0.2,-0.3,0", "(0.2, -0.3, 0)", "[0.2, -0.3, 0]"])
def test_a_tuple_override_reads_bare_parenthesised_or_bracketed_lists(text) -> None:
    config = apply_overrides(configs.debug(), [f"training.babbling_bias={text}"])
    assert config.training.babbling_bias == (0.2, -0.3, 0.0)


def test_a_categorical_state_needs_two_classes_and_a_uniform_share_below_one() -> None:
    with pytest.raises(ValueError, match="rssm.classes must be at least 2"):
        apply_overrides(configs.debug(), ["rssm.latent=categorical", "rssm.classes=1"])
    with pytest.raises(ValueError, match=r"rssm.unimix must be in \[0, 1\)"):
        apply_overrides(configs.debug(), ["rssm.unimix=1.0"])
    config = apply_overrides(configs.debug(), ["rssm.latent=categorical", "rssm.classes=16"])
    assert config.rssm.state_size == config.rssm.stochastic * 16
    gaussian = apply_overrides(configs.debug(), ["rssm.latent=gaussian"])
    assert gaussian.rssm.state_size == gaussian.rssm.stochastic


def test_the_module_tuples_are_the_literals_choices() -> None:
    assert configs.MODALITIES == typing.get_args(configs.Modalities)
    assert configs.FREE_NATS_OVER == typing.get_args(configs.FreeNatsOver)


def test_every_name_the_module_exported_before_the_split_is_still_there() -> None:
    for name in [
        "ActorCriticConfig",
        "Config",
        "EFEConfig",
        "EncoderConfig",
        "FREE_NATS_OVER",
        "MODALITIES",
        "PRESETS",
        "RSSMConfig",
        "SelfPriorConfig",
        "TrainingConfig",
        "apply_overrides",
        "cpu",
        "debug",
        "paper",
        "preset",
        "privileged",
        "validate",
    ]:
        assert hasattr(configs, name), name
    assert set(configs.__all__) <= set(dir(configs))


@pytest.mark.parametrize("name", sorted(configs.PRESETS))
def test_every_preset_builds_validates_and_round_trips(name) -> None:
    config = preset(name)
    assert config.preset == name
    validate(config)
    stored = json.loads(json.dumps(config.to_dict()))
    loaded = Config.from_dict(stored)
    assert loaded == config
    assert json.dumps(loaded.to_dict(), sort_keys=True) == json.dumps(stored, sort_keys=True)
    assert stored.keys() == config.to_dict().keys()
    for section, kind in SECTIONS.items():
        assert stored[section].keys() == {f.name for f in dataclasses.fields(kind)}


def test_the_paper_preset_is_the_schemas_defaults() -> None:
    assert configs.paper() == Config()


def test_a_config_json_of_an_older_run_loads_with_the_defaults_of_fields_added_since() -> None:
    stored = configs.cpu().to_dict()
    del stored["rssm"]["free_nats_over"]
    loaded = Config.from_dict(stored)
    assert loaded.rssm.free_nats_over == "step"
    assert loaded.training.sticker_attach == (0, 100)  # JSON lists back to tuples


def test_a_config_json_with_a_removed_option_loads_only_where_it_held_the_kept_value() -> None:
    """A run stored before an option was removed loads if it used the value the code kept, and
    is refused, naming the option, if it used the one removed (this code cannot rebuild it)."""
    stored = configs.cpu().to_dict()
    stored["training"] |= {"babbling": "uniform", "babbling_rests": []}
    stored["self_prior"]["representation"] = "likelihood"
    stored["rssm"] |= {"likelihood_std": "fixed", "min_likelihood_std": 0.01}
    stored["training"]["replay_mix"] = "uniform"
    assert Config.from_dict(stored) == configs.cpu()
    for section, key, value in [
        ("rssm", "likelihood_std", "calibrated"),
        ("training", "replay_mix", "quarters"),
    ]:
        refused = stored | {section: stored[section] | {key: value}}
        with pytest.raises(ValueError, match=rf"{section}.{key} = '{value}' was removed"):
            Config.from_dict(refused)
    stored["self_prior"]["representation"] = "decoded"
    with pytest.raises(ValueError, match=r"self_prior.representation = 'decoded' was removed"):
        Config.from_dict(stored)
    with pytest.raises(ValueError, match="unknown field training.episodez"):
        Config.from_dict({"training": {"episodez": 3}})


def test_checks_across_fields_stay_with_validate() -> None:
    # Built one override at a time, a config may pass through a state validate refuses.
    config = apply_overrides(configs.cpu(), ["training.length=300", "training.episode_length=400"])
    assert config.training.length == 300
    with pytest.raises(ValueError, match="training.length must not exceed"):
        validate(dataclasses.replace(config, training=configs.TrainingConfig(length=2000)))
    with pytest.raises(ValueError, match="training.length must not exceed"):
        apply_overrides(configs.cpu(), ["training.length=300"])


def test_the_config_docstrings_links_lead_to_headings_of_docs_experiments() -> None:
    text = (ROOT / "docs/experiments.md").read_text()
    markdown = re.sub(r"^```.*?^```", "", text, flags=re.MULTILINE | re.DOTALL)
    headings = re.findall(r"^#+ (.+)$", markdown, flags=re.MULTILINE)
    anchors = {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}
    sources = "".join(p.read_text() for p in (ROOT / "selfprior_mj/config").glob("*.py"))
    links = re.findall(r"docs/experiments\.md#([\w\-]+)", sources)
    assert links and set(links) <= anchors, sorted(set(links) - anchors)
    assert "2026-12-18-the-configs-docstrings-moved-here" in links
