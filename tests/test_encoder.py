"""The observation embedding (selfprior_mj.encoder, Appendix A.2.1): the tactile CNN and the
proprioception MLP meet in one 64-d embedding, and the decoders restore both modalities."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from selfprior_mj.config import paper
from selfprior_mj.encoder import Decoder, Encoder, tiling


def test_encoder_cnn_ends_at_the_64_d_embedding_and_decoders_restore_shapes() -> None:
    config = paper().encoder
    encoder = Encoder(config, {"tactile": (80, 30)}, 3)
    decoder = Decoder(config, {"tactile": (80, 30)}, 3)
    assert isinstance(encoder.tactile_out, torch.nn.Identity)  # 16 x 4 x 1 = 64, no projection
    e = encoder({"tactile": torch.rand(2, 5, 80, 30)}, torch.rand(2, 5, 3))
    skin, proprio = decoder(e)
    assert e.shape == (2, 5, 64) and proprio.shape == (2, 5, 3)
    assert list(skin) == ["tactile"] and skin["tactile"].shape == (2, 5, 80, 30)


def test_tactile_decoder_given_the_pose_sees_the_decoded_proprioception_gradient_stopped() -> None:
    config = dataclasses.replace(paper().encoder, tactile_given_pose=True)
    torch.manual_seed(0)
    decoder = Decoder(config, (80, 30), 3)
    embedding = torch.randn(4, 64, requires_grad=True)
    skin, proprio = decoder(embedding)
    tactile = skin["tactile"]
    assert tactile.shape == (4, 80, 30) and proprio.shape == (4, 3)
    # The pose enters the tactile image: silencing its branch changes the image.
    with torch.no_grad():
        for p in decoder.pose_in.parameters():
            p.zero_()
    assert not torch.allclose(decoder(embedding)[0]["tactile"], tactile)
    # The tactile loss reaches the pose branch and the embedding, not the pose's decoder.
    decoder = Decoder(config, (80, 30), 3)
    decoder(embedding)[0]["tactile"].square().sum().backward()
    assert all(p.grad is None for p in decoder.proprioception.parameters())
    assert all(p.grad is not None for p in decoder.pose_in.parameters())
    assert embedding.grad is not None
    assert Decoder(paper().encoder, (80, 30), 3).pose_in is None


# The whole infant's patches (sticker_reach_infant): taxels (along, across).
INFANT = {
    "tactile_torso": (45, 15),
    "tactile_left_upper_arm": (25, 20),
    "tactile_left_forearm": (80, 30),
}


def test_the_paper_grid_is_tiled_by_table_3s_layers_without_padding() -> None:
    """80 x 30 ends at 16 x 4 x 1 (Table 3); a smaller side is padded up to what one output
    cell of the stack covers (30 taxels), a side between two tilings takes the nearer."""
    kernels = paper().encoder.kernels
    assert tiling((80, 30), kernels) == (4, 1)
    assert tiling((25, 20), kernels) == (1, 1)
    assert tiling((45, 15), kernels) == (2, 1)  # 46 covered, against 30 for one cell


def test_each_patch_has_its_own_cnn_and_decoder_and_their_embeddings_are_summed() -> None:
    config = dataclasses.replace(paper().encoder, tactile_given_pose=True)
    torch.manual_seed(0)
    encoder, decoder = Encoder(config, INFANT, 10), Decoder(config, INFANT, 10)
    skin = {name: torch.rand(2, *shape) for name, shape in INFANT.items()}
    proprio = torch.rand(2, 10)
    embedding = encoder(skin, proprio)
    assert embedding.shape == (2, 64)
    by_patch = sum(encoder.embed_patch(name, skin[name]) for name in INFANT)
    torch.testing.assert_close(embedding, by_patch + encoder.proprioception(proprio))
    # A patch's touch moves the embedding through that patch's CNN alone.
    touched = dict(skin, tactile_torso=torch.zeros(2, 45, 15))
    moved = encoder(touched, proprio) - embedding
    assert moved.abs().max() > 0
    torch.testing.assert_close(
        moved,
        encoder.embed_patch("tactile_torso", touched["tactile_torso"])
        - encoder.embed_patch("tactile_torso", skin["tactile_torso"]),
    )
    decoded, pose = decoder(embedding)
    assert {name: tuple(image.shape[1:]) for name, image in decoded.items()} == INFANT
    assert pose.shape == (2, 10)
    names = {key.split(".")[0] for key in decoder.state_dict()}
    assert {"tactile_in_torso", "tactile_torso", "pose_in_torso", "proprioception"} <= names


def test_a_skin_without_one_of_the_encoders_patches_is_refused_by_name() -> None:
    encoder = Encoder(paper().encoder, INFANT, 10)
    skin = {"tactile_torso": torch.rand(1, 45, 15)}
    with pytest.raises(KeyError, match="tactile_left_upper_arm"):
        encoder(skin, torch.rand(1, 10))


def test_the_one_patch_bodies_keep_their_module_names_so_their_checkpoints_load() -> None:
    config = dataclasses.replace(paper().encoder, tactile_given_pose=True)
    encoder, decoder = Encoder(config, (80, 30), 3), Decoder(config, (80, 30), 3)
    assert {key.split(".")[0] for key in encoder.state_dict()} == {"tactile", "proprioception"}
    assert {key.split(".")[0] for key in decoder.state_dict()} == {
        "tactile_in",
        "tactile",
        "proprioception",
        "pose_in",
    }
