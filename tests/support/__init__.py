"""Helpers shared by the tests and the benchmarks; not part of the installed package.

Importable as ``support`` because ``tests/`` is on ``sys.path``: pytest puts it there for
``tests/conftest.py`` (the default ``prepend`` import mode inserts a conftest's directory), and
the benchmarks insert it themselves.

- :mod:`support.fuzz`: hostile datagrams (:class:`~support.fuzz.Hostile`);
  :mod:`support.fuzz_targets`: what each program reads, and a reference decoder that predicts
  the drops.
- :mod:`support.flood`: one lockstep paper-load run of both programs, optionally flooded, and
  the checks of a flooded run against its clean twin (``bench_flood.py``,
  ``test_hostile_flood.py``, ``bench_signing.py``).
- :mod:`support.kill_logs`: one SIGKILL trial and the .tlog / CSV readers
  (``bench_kill_logs.py``, ``test_logs_survive.py``).
"""
