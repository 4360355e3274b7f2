"""The observation embedding (selfprior_mj.encoder, Appendix A.2.1): the tactile CNN and the
proprioception MLP meet in one 64-d embedding, and the decoders restore both modalities."""

from __future__ import annotations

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
