"""``mavaug campaign SPEC``: a campaign on Dask into Parquet; ``mavaug campaign report DIR``;
``mavaug campaign replay DIR EPISODE``.

Parsing and printing only: :mod:`mavaug.campaign.runner` runs it, :mod:`mavaug.campaign.report`
summarises it (docs/CAMPAIGNS.md).
"""

from __future__ import annotations

import json
import re
import sys
import time

import click

from mavaug.cli.options import config_errors
from mavaug.config import cli_types

_SCHEDULER = re.compile(r"^tcp://[A-Za-z0-9.\-\[\]:]+:\d{1,5}$")


class _Group(click.Group):
    """``campaign SPEC ...`` runs SPEC (the ``run`` command); ``campaign report DIR`` reports."""

    def parse_args(self, ctx, args):
        if args and args[0] not in self.commands and args[0] not in ("-h", "--help"):
            args = ["run", *args]
        return super().parse_args(ctx, args)


class _Progress:
    """One status line on stderr: episodes done, episodes per second, the time left."""

    def __init__(self, show: bool):
        self.show = show and sys.stderr is not None
        self.last = 0.0

    def __call__(self, done: int, total: int, elapsed_s: float) -> None:
        now = time.monotonic()
        if not self.show or (now - self.last < 0.5 and done < total):
            return
        self.last = now
        rate = done / elapsed_s if elapsed_s > 0 else 0.0
        left = (total - done) / rate if rate > 0 else float("inf")
        width = 30
        fill = int(width * done / max(1, total))
        eta = f"{left:6.0f} s left" if left != float("inf") else "     ? s left"
        sys.stderr.write(f"\r  [{'#' * fill}{'.' * (width - fill)}] {done}/{total} episodes, "
                         f"{rate:7.1f} episodes/s, {eta}")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _scheduler(ctx, param, value):
    if value is not None and not _SCHEDULER.match(value):
        raise cli_types.OneLineBadParameter(f"{value!r}: allowed: tcp://HOST:PORT", ctx=ctx,
                                            param=param)
    return value


@click.group("campaign", cls=_Group)
def campaign_group():
    """Campaigns: 'mavaug campaign SPEC' runs one, 'mavaug campaign report DIR' reads it,
    'mavaug campaign replay DIR EPISODE' flies one of its episodes again."""


@campaign_group.command("run")
@click.argument("spec")
@click.option("--episodes", type=cli_types.IntRange(1, 10_000_000),
              help="Override the spec's count.")
@click.option("--workers", type=cli_types.IntRange(0, 1024), default=0, show_default=True,
              help="Worker processes of the embedded cluster (0 = one per core).")
@click.option("--scheduler", callback=_scheduler,
              help="tcp://HOST:PORT of a running Dask scheduler instead of the embedded one.")
@click.option("--connect-timeout-s", type=cli_types.wait_type(), default=10.0,
              show_default=True, help="Seconds to connect to --scheduler, then one line and "
              "exit status 2.")
@click.option("--out", "out_dir", type=cli_types.Path(file_okay=False), default="campaign-out",
              show_default=True, help="Output directory (campaign.json, the Parquet partitions "
              "in OUT/episodes/).")
@click.option("--resume", is_flag=True, help="Finish the campaign in --out: run the batches "
              "whose partition is missing or damaged.")
@click.option("--core", type=cli_types.Choice(["batch", "scalar"]), default="batch",
              show_default=True,
              help="batch: many episodes stepped at once; scalar: the engine of simulate.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@config_errors
def run_cmd(spec, episodes, workers, scheduler, connect_timeout_s, out_dir, resume, core,
            quiet):
    """Run the campaign of SPEC (a TOML path or a name in configs/, e.g. campaign-load)."""
    from mavaug.campaign.runner import CampaignError, run_campaign
    from mavaug.campaign.spec import load_spec

    s = load_spec(spec)
    if episodes:
        s = s.with_episodes(episodes)
    cli_types.check_output_dir("--out", out_dir)
    try:
        cost = run_campaign(s, out_dir, workers=workers, scheduler=scheduler, resume=resume,
                            core=core, connect_timeout_s=connect_timeout_s, info=click.echo,
                            progress=_Progress(not quiet))
    except CampaignError as exc:
        click.echo(f"mavaug: error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:
        click.echo(f"mavaug: error: {scheduler or 'cluster'}: {exc}", err=True)
        sys.exit(2)
    gap, tail = cost.overhead()
    click.echo(f"wall {cost.wall_s:.1f} s for {cost.episodes} episodes on {cost.workers} "
               f"worker(s) (cluster start {cost.startup_s:.1f} s); scheduler overhead "
               f"{100 * gap:.2f} % of the workers' time between their first and last task, "
               f"tail {100 * tail:.1f} %")
    click.echo(cost.final_line())
    click.echo(f"wrote {out_dir}")


@campaign_group.command("report")
@click.argument("out_dir", type=cli_types.Path(file_okay=False, exists=True))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--no-plots", is_flag=True, help="Skip the figures.")
@config_errors
def report_cmd(out_dir, as_json, no_plots):
    """Summarise the campaign in OUT_DIR: loss of control, indicators, figures, replays."""
    from mavaug.campaign.report import format_summary, report
    from mavaug.campaign.store import CampaignError

    try:
        s = report(out_dir, plots=not no_plots)
    except (FileNotFoundError, CampaignError) as exc:
        click.echo(f"mavaug: error: {exc}", err=True)
        sys.exit(2)
    if as_json:
        from mavaug.report import finite_json
        click.echo(json.dumps(finite_json(s), indent=2))
        return
    click.echo(format_summary(s))
    click.echo("")
    click.echo("worst episodes: " + ", ".join(str(e) for e in s["worst"]))
    if s["lost"]:
        more = f" and {len(s['lost']) - 10} more" if len(s["lost"]) > 10 else ""
        click.echo("lost control (any law): episodes "
                   + ", ".join(str(e) for e in s["lost"][:10]) + more)
    for p in s["figures"] + s["replays"][:1]:
        click.echo(f"wrote {p}")
    if len(s["replays"]) > 1:
        click.echo(f"wrote {len(s['replays'])} replay scenarios in "
                   f"{s['replays'][0].rsplit('/', 1)[0]}")


@campaign_group.command("replay")
@click.argument("out_dir", type=cli_types.Path(file_okay=False, exists=True))
@click.argument("episode", type=cli_types.IntRange(0, 10_000_000))
@config_errors
def replay_cmd(out_dir, episode):
    """Fly EPISODE of the campaign in OUT_DIR again with every law; print its own figures.

    Writes OUT_DIR/worst/episode-NNNNNN.toml if the report has not, flies it, and prints per
    law the peak abs(theta), the peak and average error against the desired response, theta at
    the end and the peak u_a over the whole episode, a line for each loss of control (when
    abs(theta) left the limit), and whether the campaign's rows agree.
    """
    from pathlib import Path

    from mavaug.campaign import store
    from mavaug.campaign.replay import (
        format_replay,
        replay_episode,
        spec_from_dict,
        write_replay,
    )
    from mavaug.campaign.report import episode_rows, load

    try:
        man = store.read_manifest(out_dir)
        if man is None:
            raise store.CampaignError(f"{out_dir}: no {store.MANIFEST}; allowed: the --out "
                                      "folder of a campaign")
        if episode >= int(man["episodes"]):
            raise store.CampaignError(f"episode {episode}: allowed: 0 to "
                                      f"{int(man['episodes']) - 1} (campaign in {out_dir})")
        spec = spec_from_dict(man["spec"], str(Path(out_dir) / store.MANIFEST))
        try:
            cols, _ = load(out_dir)
            rows = {r["law"]: r for r in episode_rows(cols, episode)}
        except FileNotFoundError:
            rows = {}
        path = Path(out_dir) / "worst" / f"episode-{episode:06d}.toml"
        if not path.is_file():
            path = write_replay(spec, episode, path.parent, list(rows.values()))
        runs = replay_episode(spec, path, episode)
    except store.CampaignError as exc:
        click.echo(f"mavaug: error: {exc}", err=True)
        sys.exit(2)
    click.echo(f"replay {path}")
    click.echo(format_replay(episode, spec, runs, rows or None))
