"""Exceptions raised by lqc (the Rust core maps its typed errors to these)."""


class LqcError(Exception):
    """Base class of every lqc error."""


class InvalidInputError(LqcError, ValueError):
    """Bad input: a shape, symmetry, definiteness or range problem; the message names the matrix."""


class NotStabilizingError(LqcError, ValueError):
    """A policy K with rho(sqrt(gamma)(A - B K)) >= 1: its cost is infinite."""

    def __init__(self, message, spectral_radius):
        super().__init__(message)
        self.spectral_radius = spectral_radius


class NotStabilizableError(LqcError, ValueError):
    """No K makes rho(sqrt(gamma)(A - B K)) < 1: the Riccati equation has no stabilizing solution."""


class AlgorithmError(LqcError):
    """A learning run failed (e.g. a step size that breaks Sigma); see the message."""


class EnvError(LqcError):
    """A user environment failed during a model-free run: it raised (the exception is this
    error's __cause__, with its traceback), returned the wrong shape or dtype (the message
    names the method, the shape returned and the one expected) or a non-finite state or
    cost (the message names the rollout and the step).

    .iteration is the iteration whose update failed; .partial is the TrainResult of the
    run up to the last good policy.
    """
