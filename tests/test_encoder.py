"""The observation embedding (selfprior_mj.encoder, Appendix A.2.1): the tactile CNN and the
proprioception MLP meet in one 64-d embedding, and the decoders restore both modalities."""

from __future__ import annotations

import dataclasses

import torch

from selfprior_mj.config import paper
from selfprior_mj.encoder import Decoder, Encoder


def test_encoder_cnn_ends_at_the_64_d_embedding_and_decoders_restore_shapes() -> None:
    config = paper().encoder
    encoder, decoder = Encoder(config, (80, 30), 3), Decoder(config, (80, 30), 3)
    assert isinstance(encoder.tactile_out, torch.nn.Identity)  # 16 x 4 x 1 = 64, no projection
    e = encoder(torch.rand(2, 5, 80, 30), torch.rand(2, 5, 3))
    tactile, proprio = decoder(e)
    assert e.shape == (2, 5, 64) and tactile.shape == (2, 5, 80, 30) and proprio.shape == (2, 5, 3)


def test_tactile_decoder_given_the_pose_sees_the_decoded_proprioception_gradient_stopped() -> None:
    config = dataclasses.replace(paper().encoder, tactile_given_pose=True)
    torch.manual_seed(0)
    decoder = Decoder(config, (80, 30), 3)
    embedding = torch.randn(4, 64, requires_grad=True)
    tactile, proprio = decoder(embedding)
    assert tactile.shape == (4, 80, 30) and proprio.shape == (4, 3)
    # The pose enters the tactile image: silencing its branch changes the image.
    with torch.no_grad():
        for p in decoder.pose_in.parameters():
            p.zero_()
    assert not torch.allclose(decoder(embedding)[0], tactile)
    # The tactile loss reaches the pose branch and the embedding, not the pose's decoder.
    decoder = Decoder(config, (80, 30), 3)
    decoder(embedding)[0].square().sum().backward()
    assert all(p.grad is None for p in decoder.proprioception.parameters())
    assert all(p.grad is not None for p in decoder.pose_in.parameters())
    assert embedding.grad is not None
    assert Decoder(paper().encoder, (80, 30), 3).pose_in is None
