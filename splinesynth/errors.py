"""Exception types: every failure a user can cause is an InputError, so the CLI can turn it into
one line and exit status 2; the builtin base classes let callers catch them the usual way."""


class SynthError(Exception):
    """Base of every error splinesynth raises on purpose."""


class InputError(SynthError, ValueError):
    """Bad input: a file, a setting or a geometry the problem cannot be built from."""


class InfeasibleError(SynthError):
    """No curve found that keeps the tolerance; the best curve found is still returned by the run."""


class ExportError(SynthError, OSError):
    """A result could not be written."""
