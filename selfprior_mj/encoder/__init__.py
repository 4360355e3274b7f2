"""Observation embedding: tactile CNN + proprioception MLP, summed; and their decoders."""

from selfprior_mj.encoder.embedding import Decoder, Encoder, normalise_proprioception

__all__ = ["Decoder", "Encoder", "normalise_proprioception"]
