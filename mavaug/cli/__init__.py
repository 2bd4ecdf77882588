"""The ``mavaug`` command line: parse, load the config, call one function, print.

One module per topic, each command attached here with ``main.add_command``:

- :mod:`mavaug.cli.study`: simulate, delay-margin, reproduce (in one process);
- :mod:`mavaug.cli.link`: connect, engage, disengage (the companion over MAVLink);
- :mod:`mavaug.cli.inject`: the inject group (thrust-loss, load, clear);
- :mod:`mavaug.cli.demo`: demo (the SITL as a subprocess, :mod:`mavaug.demo`);
- :mod:`mavaug.cli.campaign`: campaign (run, report; :mod:`mavaug.campaign`).

The group is defined in :mod:`mavaug.cli.group`; ``mavaug.cli:main`` is the entry point.
"""

from __future__ import annotations

from mavaug.cli.campaign import campaign_group
from mavaug.cli.certify import certify_cmd
from mavaug.cli.demo import demo_cmd
from mavaug.cli.family import family_cmd
from mavaug.cli.group import main
from mavaug.cli.identify import identify_cmd
from mavaug.cli.init import init_cmd
from mavaug.cli.inject import inject_group
from mavaug.cli.link import connect_cmd, disengage_cmd, engage_cmd
from mavaug.cli.pareto import pareto_cmd
from mavaug.cli.study import delay_margin_cmd, reproduce, simulate
from mavaug.cli.sysid import sysid_cmd
from mavaug.cli.tune import tune_cmd

__all__ = ["main"]

main.add_command(certify_cmd)
for _cmd in (simulate, delay_margin_cmd, reproduce, connect_cmd, inject_group, engage_cmd,
             disengage_cmd, demo_cmd, campaign_group):
    main.add_command(_cmd)
main.add_command(sysid_cmd)
main.add_command(family_cmd)
main.add_command(identify_cmd)
main.add_command(tune_cmd)
main.add_command(pareto_cmd)
main.add_command(init_cmd)
