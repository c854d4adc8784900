"""The project's exception classes: each says what was wrong with which input."""

from __future__ import annotations


class BalancerError(Exception):
    """Base of every error raised on bad input; CLIs print it without a traceback."""


class ParameterError(BalancerError, ValueError):
    """A parameter value is missing, of the wrong type, non-finite or out of range."""


class TargetError(BalancerError, ValueError):
    """A commanded configuration cannot be balanced by the chosen controller."""
