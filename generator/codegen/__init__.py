"""Flight-code generation: design object -> discrete algorithm -> intermediate representation -> C99.

Modules, in data-flow order: :mod:`.discretize` (exact ZOH of the compensator, discrete closed-loop check),
:mod:`.fixedpoint` (range analysis, Q formats), :mod:`.ir` (the finished, sorted representation: data, no C),
:mod:`.reference` (float64 and bit-exact fixed-point Python models of the same step), :mod:`.emit_c` (the C
text of the IR), :mod:`.render` (Jinja2), :mod:`.cli` (``crmgen codegen``). What differs between the numeric
forms of the code (templates, runtime part, analysis, IR fields, printer, reference model) is each back-end's,
in :mod:`.backends` (one module per back-end, and the registry that finds them).
"""
