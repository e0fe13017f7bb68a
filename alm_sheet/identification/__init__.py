"""Identification of the room model from measured data: batch fitting and online adaptation
(:mod:`.online`)."""
