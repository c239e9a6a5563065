"""Exceptions raised by trunkline; messages are those of the ``trunkline`` command line."""

from __future__ import annotations

__all__ = ["TrunklineError", "ParamError", "InputError", "FormatError", "TrunklineIOError"]


class TrunklineError(Exception):
    """Base class of every trunkline error."""


class ParamError(TrunklineError, ValueError):
    """A parameter is out of range or inconsistent (``invalid parameter `name`: ...``)."""


class InputError(TrunklineError, ValueError):
    """Points handed to the library (not a file) are unusable, or rows came out of order."""


class FormatError(TrunklineError):
    """A file was read but its content is malformed or unsupported (the message names it)."""


class TrunklineIOError(TrunklineError, OSError):
    """The operating system refused a read or write (the message names the file)."""
