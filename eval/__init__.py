"""Evaluation of the mesh tagging core and the add-on: ``.venv/bin/python -m eval``.

Writes ``docs/evaluation.md`` and its figures ``docs/eval/*.png``. Benchmark-only
dependencies are in ``requirements-eval.txt``; none of this is part of the test suite.
"""
