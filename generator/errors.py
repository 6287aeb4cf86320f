"""Exceptions of crmgen. Every user-facing failure is one of these, and the CLI prints it as one line."""


class CrmgenError(Exception):
    """Base class: a failure the user can act on, printed as one line by the CLI (exit code 2)."""


class DesignFileError(CrmgenError, ValueError):
    """A design file is malformed: missing or unknown key, wrong shape, non-numeric or non-finite value.

    The message starts with the file and the key path, e.g.
    ``vehicles/x.toml: axes.lateral.Bp: expected 4 x 2 matrix, got 4 x 3``.
    """


class AssumptionError(CrmgenError, ValueError):
    """A plant violates an assumption of the paper (Assumption 1 or 2), named with the number that broke it."""


class SynthesisError(CrmgenError, RuntimeError):
    """A synthesis step could not be completed (e.g. the LMI solver reported infeasibility)."""


class CertificateError(CrmgenError, RuntimeError):
    """A design's certificate failed and the requested operation needs a passing one."""
