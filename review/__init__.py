"""The design review report (``crmgen report``): one self-contained HTML page per design, built from what the
other stages wrote (design object, codegen manifest and files, SIL, campaign and verification results)."""
