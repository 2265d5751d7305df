"""Error types for bad input: one per kind, each message says what was expected and what came."""


class PedirlError(Exception):
    """Base class of every error this package raises on bad input (the CLI turns it into exit code 2)."""


class WorldError(PedirlError):
    """A world file or World definition is malformed: the message names the file and the field or line."""


class ModelError(PedirlError):
    """Model parameters are out of range, or a request does not fit the world (unknown hypothesis, ...)."""


class DemonstrationError(PedirlError):
    """A demonstration (path, file row) is malformed or not a valid path in its world."""


class JudgmentError(PedirlError):
    """A learner-judgments file is malformed or refers to an unknown demonstration, feature or hypothesis."""


class StudyError(PedirlError):
    """A study file, its demonstrations or its data files are malformed: the message names the file and field."""
