"""The design file's schema (``design.py``) and what every input file's schema shares (``common.py``: the model
base, the one-line messages). The schemas of the SIL's files, their JSON Schema files and ``crmgen schema`` are
sil/schema/."""
