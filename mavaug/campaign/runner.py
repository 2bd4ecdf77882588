"""A campaign on Dask distributed: batches of episodes as tasks, partitions as they come back.

- Cluster: by default an embedded ``LocalCluster`` with ``workers`` worker processes of one
  thread each (one per core); with ``scheduler="tcp://HOST:PORT"`` the workers of that
  scheduler (started with ``dask scheduler`` and ``dask worker``).
- Tasks: batch b holds episodes [b B, (b + 1) B) (B = ``batch_episodes``, fixed by the
  manifest so a resume cuts the same batches). A task draws its episodes from the seed and
  their indices alone (:mod:`mavaug.campaign.episodes`), so the table does not depend on the
  worker count or on the order tasks run in.
- Results: the client writes each batch's rows as one Parquet partition when its task ends
  (:mod:`mavaug.campaign.store`); the workers need no shared disk.
- Cost (:class:`Cost`): every task reports its worker, its wall start and end (s, the epoch
  clock of its host) and its CPU time (s). The scheduler's overhead share is the time a worker
  sat between two of its tasks (the scheduler's round trip, moving the spec in and the rows
  out) over its span from its first task's start to its last task's end, summed over workers;
  the tail (workers idle while the last tasks run) is given apart.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mavaug.campaign import store
from mavaug.campaign.rows import batch_rows
from mavaug.campaign.spec import CampaignSpec

#: test hook: after writing this many partitions, hold (sleep) until killed
HOLD_ENV = "MAVAUG_CAMPAIGN_HOLD_AFTER"
#: episodes a batch holds at most when sized automatically
MAX_AUTO_BATCH = 256
#: episodes of the projection in the final line
PROJECTED_EPISODES = 100_000


#: s to connect to a ``--scheduler`` (the TCP connect and the client's handshake) by default
CONNECT_TIMEOUT_S = 10.0

CampaignError = store.CampaignError


def auto_batch(episodes: int, workers: int) -> int:
    """Episodes per batch: about 8 tasks per worker, at most :data:`MAX_AUTO_BATCH`.

    Parameters
    ----------
    episodes : int
        The campaign's episodes.
    workers : int
        The workers.

    Returns
    -------
    int
        The batch size, >= 1.
    """
    return max(1, min(MAX_AUTO_BATCH, math.ceil(episodes / (8 * max(1, workers)))))


def plan(episodes: int, batch: int) -> list[tuple[int, int, int]]:
    """(batch index, first episode, end) of every batch.

    Parameters
    ----------
    episodes : int
        The campaign's episodes.
    batch : int
        Episodes per batch.

    Returns
    -------
    list of (int, int, int)
        The batches in order; the last may be short.
    """
    return [(b, lo, min(lo + batch, episodes)) for b, lo in enumerate(range(0, episodes, batch))]


def run_task(spec: CampaignSpec, b: int, lo: int, hi: int, core: str) -> dict:
    """One task: the rows of batch ``b`` and what it cost (runs on a worker).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    b : int
        The batch's number.
    lo, hi : int
        Its episodes [lo, hi).
    core : {"batch", "scalar"}
        The core that flies them (:func:`mavaug.campaign.rows.batch_rows`).

    Returns
    -------
    dict
        ``batch``, ``rows``, ``worker`` (its address), ``t0``/``t1`` (wall clock, s),
        ``cpu_s`` and ``episodes``.
    """
    t0, c0 = time.time(), time.process_time()
    rows = batch_rows(spec, lo, hi, core)
    try:
        from distributed import get_worker
        who = get_worker().address
    except (ImportError, ValueError):
        who = f"pid{os.getpid()}"
    return {"batch": b, "rows": rows, "worker": who, "t0": t0, "t1": time.time(),
            "cpu_s": time.process_time() - c0, "episodes": hi - lo}


@dataclass
class Cost:
    """What the run cost; times in s."""

    workers: int
    episodes: int
    laws: int
    wall_s: float = 0.0
    startup_s: float = 0.0
    cpu_s: float = 0.0
    tasks: list = field(default_factory=list)    # (worker, t0, t1, cpu_s, episodes)

    def overhead(self) -> tuple[float, float]:
        """(the scheduler's share between tasks, the tail's share), of the workers' time.

        Returns
        -------
        gap_share, tail_share : float
            Fractions in [0, 1] (NaN without tasks).
        """
        by: dict = {}
        for w, t0, t1, _, _ in self.tasks:
            by.setdefault(w, []).append((t0, t1))
        if not by:
            return math.nan, math.nan
        end = max(t1 for v in by.values() for _, t1 in v)
        gaps = span = tail = 0.0
        for v in by.values():
            v.sort()
            busy = sum(t1 - t0 for t0, t1 in v)
            s = v[-1][1] - v[0][0]
            gaps += s - busy
            span += s
            tail += end - v[-1][1]
        total = span + tail
        return (gaps / span if span > 0 else 0.0), (tail / total if total > 0 else 0.0)

    def final_line(self) -> str:
        """Total CPU-seconds, episodes per CPU-second, and the projected wall time of
        :data:`PROJECTED_EPISODES` episodes on this many workers.

        Returns
        -------
        str
            One line.
        """
        rate = self.episodes / self.cpu_s if self.cpu_s > 0 else math.inf
        proj_s = PROJECTED_EPISODES / rate / max(1, self.workers)
        gap, _ = self.overhead()
        if gap == gap:
            proj_s /= max(1e-9, 1.0 - gap)
        wall = (f", {_hms(PROJECTED_EPISODES * self.wall_s / self.episodes)} at this run's "
                "wall rate (a shared machine gives its workers less than a core each)"
                if self.wall_s > 0 and self.episodes else "")
        return (f"cost: {self.cpu_s:.1f} CPU-s for {self.episodes} episodes x {self.laws} laws, "
                f"{rate:.2f} episodes per CPU-s; {PROJECTED_EPISODES} episodes on "
                f"{self.workers} worker(s): {_hms(proj_s)} projected from the CPU rate{wall}")


def _hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s"


def precheck(out_dir: Path, resume: bool) -> None:
    """Refuse now what :func:`prepare` would refuse for the directory alone.

    Parameters
    ----------
    out_dir : Path
        The campaign's directory (it may not exist yet).
    resume : bool
        A resume is asked for.

    Raises
    ------
    CampaignError
        The earlier layout, partitions without a manifest, or a campaign there without
        ``resume``.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return
    store.check_layout(out_dir)
    man = store.read_manifest(out_dir)
    if man is None and store.done_batches(out_dir):
        raise CampaignError(f"{out_dir}: holds partitions but no {store.MANIFEST}; "
                            "allowed: an empty or new directory")
    if man is not None and not resume:
        raise CampaignError(f"{out_dir}: already holds a campaign ({store.MANIFEST}); allowed: "
                            "--resume to finish it, or another --out")


def prepare(spec: CampaignSpec, out_dir: Path, resume: bool, batch: int,
            info: Callable[[str], None] | None = None) -> tuple[int, set]:
    """Check or write the manifest of ``out_dir``; return (batch size, batches already done).

    On a resume every partition is checked (:func:`mavaug.campaign.store.check_partition`:
    its footer, its pages' CRCs, its row count against the batch); a damaged one is removed,
    so its batch runs again, and ``info`` gets one line naming it.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    out_dir : Path
        Its directory (made if missing).
    resume : bool
        Finish the campaign there.
    batch : int
        Episodes per batch for a new campaign (a resume keeps the manifest's).
    info : callable, optional
        Called with each line to print.

    Returns
    -------
    batch : int
        The batch size.
    done : set of int
        The batches whose partition is whole.

    Raises
    ------
    CampaignError
        As :func:`precheck`, or a resume with another spec, episode count or laws.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    store.check_layout(out_dir)
    man = store.read_manifest(out_dir)
    want = json.loads(json.dumps({"spec": spec.as_dict(), "episodes": spec.campaign.episodes,
                                  "laws": list(spec.laws)}))   # as the manifest reads back
    if man is None:
        if store.done_batches(out_dir):
            raise CampaignError(f"{out_dir}: holds partitions but no {store.MANIFEST}; "
                                "allowed: an empty or new directory")
        store.write_json_atomic(out_dir / store.MANIFEST, {**want, "batch_episodes": batch})
        return batch, set()
    if not resume:
        raise CampaignError(f"{out_dir}: already holds a campaign ({store.MANIFEST}); allowed: "
                            "--resume to finish it, or another --out")
    for key in want:
        if man.get(key) != want[key]:
            raise CampaignError(f"{out_dir}: --resume with a different {key} than the campaign "
                                f"there; allowed: the same spec, episodes and laws")
    store.remove_temporaries(out_dir)
    want = store.expected_rows(man)
    done = set()
    for b in sorted(store.done_batches(out_dir)):
        p = store.part_path(out_dir, b)
        why = (store.check_partition(p, want[b]) if b in want
               else f"batch {b} is not in the campaign ({len(want)} batches)")
        if why is None:
            done.add(b)
            continue
        p.unlink()
        store.digest_path(p).unlink(missing_ok=True)
        if info is not None:
            info(f"{p}: damaged ({why}): removed, batch {b} runs again")
    return int(man["batch_episodes"]), done


def connect(scheduler: str, timeout_s: float = CONNECT_TIMEOUT_S):
    """A ``distributed.Client`` of the scheduler at ``tcp://HOST:PORT``, within ``timeout_s``.

    The TCP connect is tried first (a refused or unreachable port fails at once), then the
    client's handshake runs in a thread that is given ``timeout_s`` in all (a port that accepts
    and never answers holds the handshake forever: the thread is left behind, as a daemon).

    Parameters
    ----------
    scheduler : str
        The dask scheduler's address, ``tcp://HOST:PORT`` (an IPv6 host in brackets).
    timeout_s : float
        The time the connect and the handshake have in all, s.

    Returns
    -------
    distributed.Client
        A client connected to the scheduler.

    Raises
    ------
    CampaignError
        One line: the address, what failed, and the time-out.
    """
    import socket
    import threading

    from distributed import Client

    host, _, port = scheduler[len("tcp://"):].rpartition(":")
    host = host.strip("[]")
    t0 = time.monotonic()
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise CampaignError(f"{scheduler}: cannot connect ({exc or type(exc).__name__}); "
                            "allowed: the address of a running dask scheduler") from None
    left = max(0.1, timeout_s - (time.monotonic() - t0))
    box: dict = {}

    def _go():
        try:
            box["client"] = Client(scheduler, timeout=f"{left}s")
        except BaseException as exc:   # noqa: BLE001 - reported below in one line
            box["error"] = exc

    th = threading.Thread(target=_go, name="mavaug-scheduler-connect", daemon=True)
    th.start()
    th.join(left + 0.5)
    if "client" in box:
        return box["client"]
    why = (" ".join(str(box["error"]).split())[:160] or type(box["error"]).__name__
           if "error" in box else "no answer")
    raise CampaignError(f"{scheduler}: no dask scheduler answered within {timeout_s:g} s "
                        f"({why}); allowed: the address of a running dask scheduler "
                        "(--connect-timeout-s to wait longer)")


def core_lines(spec: CampaignSpec, core: str) -> list[str]:
    """One line per law of ``spec`` the batch core leaves to the scalar engine, naming the law
    and why (:func:`mavaug.campaign.batch.scalar_reason`); none for ``core='scalar'``.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    core : {"batch", "scalar"}
        The core asked for.

    Returns
    -------
    list of str
        The lines.
    """
    if core != "batch":
        return []
    from mavaug.campaign import batch
    from mavaug.campaign.episodes import context

    ctx = context(spec)
    c = spec.campaign
    fleet = [(v, b) for v in (c.vehicles or ("",)) for b in (c.baselines or ("",))]
    whys = []
    for v, b in fleet:
        base, law_files = ctx.fleet(v, b)
        for k in spec.laws:
            why = batch.scalar_reason(law_files[k], base.vehicle)
            if why and why not in whys:
                whys.append(why)
    return [f"{why}: flown by the scalar engine, at its speed" for why in whys]


def run_campaign(spec: CampaignSpec, out_dir: Path, *, workers: int = 0,
                 scheduler: str | None = None, resume: bool = False, core: str = "batch",
                 connect_timeout_s: float = CONNECT_TIMEOUT_S,
                 info: Callable[[str], None] = print,
                 progress: Callable[[int, int, float], None] | None = None) -> Cost:
    """Run ``spec`` into ``out_dir`` on Dask; return its :class:`Cost`.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    out_dir : Path
        Its directory.
    workers : int
        Worker processes of the embedded cluster (0 = one per core); ignored with ``scheduler``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running scheduler.
    connect_timeout_s : float
        s to connect to ``scheduler`` (:func:`connect`).
    resume : bool
        Finish the campaign in ``out_dir``, skipping the partitions written.
    info : callable
        Called with each line to print (the dashboard, the plan, the overhead).
    progress : callable, optional
        Called with (episodes done, episodes to do, s since the first task was sent).
    core : {"batch", "scalar"}
        The core that flies the episodes (:func:`mavaug.campaign.rows.batch_rows`).

    Returns
    -------
    Cost
        The workers, episodes, CPU and wall time (s) and each task's span.

    Raises
    ------
    CampaignError
        The directory is refused (:func:`prepare`), or the scheduler does not answer.
    """
    t_start = time.perf_counter()
    precheck(out_dir, resume)                 # refuse before any cluster starts
    client, cluster = _client(scheduler, workers, connect_timeout_s)
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        info(f"dask: scheduler {client.scheduler.address}, {n_workers} worker(s), "
             f"dashboard {client.dashboard_link}")
        batch, done = prepare(spec, out_dir, resume,
                              spec.campaign.batch_episodes or
                              auto_batch(spec.campaign.episodes, n_workers), info=info)
        todo = [p for p in plan(spec.campaign.episodes, batch) if p[0] not in done]
        n_todo = sum(hi - lo for _, lo, hi in todo)
        info(f"campaign {spec.campaign.name}: {spec.campaign.episodes} episodes x "
             f"{len(spec.laws)} laws ({', '.join(spec.laws)}), batches of {batch}: "
             f"{len(todo)} to run" + (f", {len(done)} already written" if done else ""))
        for line in core_lines(spec, core):
            info(line)
        cost = Cost(workers=n_workers, episodes=n_todo, laws=len(spec.laws))
        cost.startup_s = time.perf_counter() - t_start
        _run_batches(client, spec, out_dir, todo, core, cost, info, progress)
    finally:
        _close(client, cluster, info)
    return cost


def _client(scheduler: str | None, workers: int, connect_timeout_s: float):
    """The Dask client of :func:`run_campaign`: connected to ``scheduler``, or to an embedded
    cluster of ``workers`` processes (0 = one per core). Returns (client, cluster or None)."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        return connect(scheduler, connect_timeout_s), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _run_batches(client, spec: CampaignSpec, out_dir: Path, todo, core: str, cost: Cost,
                 info: Callable[[str], None], progress) -> None:
    """Submit the batches ``todo`` ((batch, lo, hi) each) and write each partition as it
    comes back; ``cost`` takes each task's CPU time (s) and span, and the wall time (s)."""
    from distributed import as_completed

    n_todo = cost.episodes
    hold = int(os.environ.get(HOLD_ENV, "0") or 0)
    t0 = time.perf_counter()
    futures = [client.submit(run_task, spec, b, lo, hi, core, key=f"campaign-batch-{b}",
                             pure=False) for b, lo, hi in todo]
    finished = written = 0
    for fut in as_completed(futures):
        res = fut.result()
        store.write_partition(out_dir, res["batch"], res["rows"])
        fut.release()
        written += 1
        finished += res["episodes"]
        cost.cpu_s += res["cpu_s"]
        cost.tasks.append((res["worker"], res["t0"], res["t1"], res["cpu_s"],
                           res["episodes"]))
        if progress:
            progress(finished, n_todo, time.perf_counter() - t0)
        if hold and written >= hold:
            info(f"holding after {written} partition(s) ({HOLD_ENV})")
            while True:
                time.sleep(3600)
    cost.wall_s = time.perf_counter() - t0


def _close(client, cluster, info: Callable[[str], None]) -> None:
    """Close the client; an embedded cluster (ours) is shut down with it, its time printed."""
    if cluster is not None:     # ours: stop the scheduler and workers with the client
        t_close = time.perf_counter()
        client.shutdown()
        cluster.close(timeout=30)
        info(f"dask: cluster closed in {time.perf_counter() - t_close:.1f} s")
    else:
        client.close()
