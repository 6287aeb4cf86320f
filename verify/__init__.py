"""crmgen verification: static analysis, Frama-C Eva, fuzzing and SIL fault scenarios.

Each module is a command (``python -m verify.static``, ``verify.eva``, ``verify.fuzz``, ``verify.faults``) that
works on flight code generated into ``build/verify/`` from the SIL's design, exits non-zero on any finding it
cannot account for, and writes a report beside its outputs. ``make verify`` runs them all (mk/verify.mk).
"""
