"""Observation embedding: a tactile CNN per skin patch + proprioception MLP, summed; and their
decoders."""

from selfprior_mj.encoder.embedding import (
    Decoder,
    Encoder,
    Skin,
    module_name,
    normalise_proprioception,
    tiling,
)

__all__ = ["Decoder", "Encoder", "Skin", "module_name", "normalise_proprioception", "tiling"]
