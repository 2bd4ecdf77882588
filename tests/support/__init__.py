"""Helpers shared by the tests and the benchmarks; not part of the installed package.

Importable as ``support`` because ``tests/`` is on ``sys.path``: pytest puts it there for
``tests/conftest.py`` (the default ``prepend`` import mode inserts a conftest's directory), and
the benchmarks insert it themselves.

- :mod:`support.fuzz`: hostile datagrams (:class:`~support.fuzz.Hostile`);
  :mod:`support.fuzz_targets`: what each program reads and a reference decoder predicting the
  drops.
"""
