"""Errors that end in one clear line for the user (exit code 2 in the CLI)."""


class OatraceError(Exception):
    """Base class: the message is one line meant for the user."""


class ConfigError(OatraceError):
    """An experiment configuration is malformed or inconsistent."""


class RecordingError(OatraceError):
    """A recording cannot be read (not MCAP, unknown schema major version, ...)."""


class DesignError(OatraceError):
    """An offline design step failed (infeasible LMI, no covering sequence, ...)."""
