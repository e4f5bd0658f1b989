"""The learner's one error class, below every other module of :mod:`mtepp`."""

__all__ = ["ProblemError"]


class ProblemError(ValueError):
    """A problem parameter is out of range or of the wrong shape."""
