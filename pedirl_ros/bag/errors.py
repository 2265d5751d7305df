"""The errors of the recordings package: one family, so that `except BagError` catches them all."""

from pedirl_ros.core.errors import PedirlError


class BagError(PedirlError):
    """A recording (MCAP file) cannot be read or written: not MCAP, empty, truncated, a bad output path, an
    unknown compression, a closed writer; the message names the file."""


class SchemaError(BagError):
    """A message type's definition cannot be found or is malformed."""
