"""Campaigns at scale: many drawn episodes, every law, on Dask, into Parquet (docs/CAMPAIGNS.md).

Modules: :mod:`~mavaug.campaign.spec` (the spec file and its checks),
:mod:`~mavaug.campaign.draws` (the ranges and the draw of faults, one episode's flight),
:mod:`~mavaug.campaign.episodes` (one generator per episode, what an episode flies),
:mod:`~mavaug.campaign.checks` (every tick's checks and the indicators of a run),
:mod:`~mavaug.campaign.rows` (a batch of episodes as table rows, on the scalar engine or the
batch core), :mod:`~mavaug.campaign.batch` (the batch core), :mod:`~mavaug.campaign.kernel`
(its compiled loop; the law steps are beside their laws, ``mavaug/laws/*_kernel.py``),
:mod:`~mavaug.campaign.runner` (the Dask runner, the cost and the scheduler's overhead),
:mod:`~mavaug.campaign.store` (Parquet partitions and the manifest),
:mod:`~mavaug.campaign.report` and :mod:`~mavaug.campaign.replay` (the summary, the figures and
the worst episodes' scenario files).
"""
