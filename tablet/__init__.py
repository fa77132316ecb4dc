"""One command for a formulation of your own: ``python -m tablet run my.toml`` and ``python -m tablet compare``.

:mod:`tablet.pipeline` takes a formulation file (docs/formulations.md) through compaction, disintegration and
the report, reusing finished stages and resuming interrupted ones; :mod:`tablet.compare` ranks several.
"""
