"""``ft campaign SPEC --out DIR``: many scenarios on Dask, one results row per run.

The spec (``campaign_spec``) is expanded and every point validated before anything starts. The points
run on ``dask.distributed``: a LocalCluster of ``--workers`` processes (one thread each) by default, or
the cluster whose scheduler is at ``--scheduler``. Each point is ``campaign_point.run_point`` (the
direct runner, no log unless ``--keep-logs``). The client keeps a bounded window of points in flight
(``WINDOW_PER_WORKER`` per worker thread), so a 10,000-point campaign never holds 10,000 tasks.

Output in DIR: ``results.parquet`` (rewritten atomically every ``SAVE_EVERY_S`` and at the end, so
Ctrl-C or a crash keeps every finished row), ``campaign.md`` and ``figures/`` (``campaign_report``),
``logs/<point id>/`` with ``--keep-logs``. ``--resume`` skips the points whose id is already in
results.parquet. Progress on stderr: runs done, failures, rate; at the end the throughput
(runs/hour over the time from the first submission to the last result), the peak memory of client,
scheduler and workers, and the load average (other work on the machine slows every number).

Exit codes: 0 every point has a row (failed runs included), 2 bad spec or arguments, 130 Ctrl-C
(or SIGTERM), after the finished rows are saved.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import statistics
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ft_bringup.campaign_point import STATUS_OK
from ft_bringup.campaign_report import RESULTS, axis_cell, read_results, write_report, write_results
from ft_bringup.campaign_spec import Campaign, Point, SpecError, load_campaign

WINDOW_PER_WORKER = 4
SAVE_EVERY_S = 20.0
MEMORY_EVERY_S = 2.0


def add_campaign_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", help="campaign spec: a YAML file or a shipped spec name "
                   "(serial_tolerance_map, parallel_tolerance_map, model_error_montecarlo)")
    p.add_argument("--out", required=True, help="output directory (results.parquet, campaign.md, figures/)")
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: the machine's cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use the existing Dask cluster at ADDRESS (e.g. tcp://host:8786) instead of a LocalCluster")
    p.add_argument("--keep-logs", action="store_true", help="write each run's run.mcap and summary into DIR/logs/")
    p.add_argument("--resume", action="store_true", help="skip the points already in DIR/results.parquet")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _uptime() -> str:
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:
        return "unknown"
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} ({os.cpu_count()} cores)"


class Progress:
    """One updating stderr line (a line per 5 % when stderr is not a terminal)."""

    def __init__(self, total: int, quiet: bool) -> None:
        self.total, self.quiet = total, quiet
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self._last_pct = -1

    def rate_per_hour(self) -> float:
        dt = time.perf_counter() - self.t0
        return 3600.0 * self.done / dt if dt > 0 else 0.0

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row.get("status") != STATUS_OK
        if self.quiet:
            return
        pct = int(100 * self.done / self.total) if self.total else 100
        width = 30
        fill = int(width * self.done / self.total) if self.total else width
        rate = self.rate_per_hour()
        left = (self.total - self.done) * 3600.0 / rate if rate > 0 else float("nan")
        text = (f"[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} runs, {self.failed} failed, "
                f"{rate:,.0f} runs/h, {left:,.0f} s left")
        if self.tty:
            print(f"\r{text}", end="" if self.done < self.total else "\n", file=sys.stderr, flush=True)
        elif pct // 5 != self._last_pct // 5 or self.done == self.total:
            print(text, file=sys.stderr, flush=True)
        self._last_pct = pct


class MemoryWatch:
    """Peak resident memory of this process (client and, for a LocalCluster, the scheduler) and of the
    workers: the process tree for a LocalCluster, the scheduler's worker metrics otherwise."""

    def __init__(self, client: Any, local: bool) -> None:
        self.client, self.local = client, local
        self.peak_total = self.peak_workers = 0.0
        self._last = 0.0

    def sample(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last < MEMORY_EVERY_S:
            return
        self._last = now
        if self.local:
            import psutil  # noqa: PLC0415

            me = psutil.Process()
            own = me.memory_info().rss
            children = 0
            for child in me.children(recursive=True):
                try:
                    children += child.memory_info().rss
                except psutil.Error:
                    pass
            self.peak_total = max(self.peak_total, own + children)
            self.peak_workers = max(self.peak_workers, children)
        else:
            workers = self.client.scheduler_info().get("workers", {})
            used = sum(w.get("metrics", {}).get("memory", 0) for w in workers.values())
            self.peak_workers = max(self.peak_workers, used)
            self.peak_total = max(self.peak_total, used)

    def text(self) -> str:
        mib = 1024.0 ** 2
        if self.local:
            return (f"peak {self.peak_total / mib:,.0f} MiB resident in all (client + scheduler + nannies + "
                    f"workers), of which {self.peak_workers / mib:,.0f} MiB in the worker processes")
        return f"peak {self.peak_workers / mib:,.0f} MiB in the workers (scheduler not measured)"


def _start_client(workers: int | None, scheduler: str | None) -> tuple[Any, Any]:
    from dask.distributed import Client, LocalCluster  # noqa: PLC0415

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, ValueError, TypeError) as exc:  # unreachable, refused, or not an address
            raise SpecError(f"--scheduler {scheduler}: cannot connect ({type(exc).__name__}: {exc})"
                            .replace("\n", " ")) from None
    n = workers if workers is not None else (os.cpu_count() or 1)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _row(point: Point, campaign: Campaign, result: dict[str, Any]) -> dict[str, Any]:
    return {"index": point.index, **{k: axis_cell(point.values[k]) for k in campaign.columns}, **result}


def _lost_row(point: Point, exc: BaseException) -> dict[str, Any]:
    """A point whose task itself failed (its worker died): recorded, not fatal."""
    return {"point": point.point_id, "status": "error", "error": f"task failed: {type(exc).__name__}: {exc}",
            "point_s": None, "point_cpu_s": None}


def execute(campaign: Campaign, out: Path, todo: Sequence[Point], rows: list[dict[str, Any]], *,
            workers: int | None = None, scheduler: str | None = None, keep_logs: bool = False,
            quiet: bool = False) -> dict[str, Any]:
    """Run ``todo`` on Dask, appending a row per point to ``rows`` (saved as it goes); returns the
    throughput and memory numbers. KeyboardInterrupt propagates after the rows are saved."""
    from dask.distributed import as_completed  # noqa: PLC0415

    from ft_bringup.campaign_point import run_point  # noqa: PLC0415

    results = out / RESULTS
    client, cluster = _start_client(workers, scheduler)
    memory = MemoryWatch(client, cluster is not None)
    progress = Progress(len(todo), quiet)
    threads = sum(client.nthreads().values()) or 1
    window = max(2, WINDOW_PER_WORKER * threads)
    pending = iter(todo)
    by_key: dict[str, Point] = {}
    last_save = time.perf_counter()

    def submit(ac: Any | None) -> Any | None:
        point = next(pending, None)
        if point is None:
            return None
        log_dir = str(out / "logs" / point.point_id[:16]) if keep_logs else None
        fut = client.submit(run_point, point.scenario, point.point_id, log_dir,
                            key=f"point-{point.index}-{point.point_id[:16]}", pure=False)
        by_key[fut.key] = point
        if ac is not None:
            ac.add(fut)
        return fut

    t_first = time.perf_counter()
    progress.t0 = t_first
    first = [f for f in (submit(None) for _ in range(window)) if f is not None]
    ac = as_completed(first)
    try:
        for fut in ac:
            point = by_key.pop(fut.key)
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 -- the worker running it died
                result = _lost_row(point, exc)
            fut.release()
            row = _row(point, campaign, result)
            rows.append(row)
            progress.update(row)
            submit(ac)
            memory.sample()
            if time.perf_counter() - last_save > SAVE_EVERY_S:
                write_results(rows, results)
                last_save = time.perf_counter()
        elapsed = time.perf_counter() - t_first
        memory.sample(force=True)
    finally:
        if rows:
            write_results(rows, results)
        try:
            client.close(timeout=10)
            if cluster is not None:
                cluster.close(timeout=10)
        except Exception:  # noqa: BLE001 -- a cluster that will not close cleanly after Ctrl-C
            pass
    done = progress.done
    rate = 3600.0 * done / elapsed if elapsed > 0 else 0.0
    return {"throughput": f"{done} runs in {elapsed:.1f} s on {threads} worker threads: {rate:,.0f} runs/hour",
            "memory": memory.text(), "runs_per_hour": rate, "elapsed_s": elapsed,
            **cpu_rate(rows[-done:] if done else [], threads)}


def cpu_rate(rows: Sequence[dict[str, Any]], threads: int) -> dict[str, Any]:
    """The worker CPU time per run (``point_cpu_s``) and the runs/hour ``threads`` cores would do at
    that cost with nothing else running (the wall-time throughput falls with the machine's other load)."""
    cpu = [r["point_cpu_s"] for r in rows if isinstance(r.get("point_cpu_s"), int | float)]
    if not cpu:
        return {}
    mean, median = sum(cpu) / len(cpu), statistics.median(cpu)
    rate = 3600.0 * threads / mean if mean > 0 else 0.0
    return {"cpu": f"{mean:.3f} s of worker CPU per run (mean of {len(cpu)}, median {median:.3f} s; the mean "
                   f"includes each worker's first point and twin): {rate:,.0f} runs/hour on {threads} unshared "
                   "cores", "cpu_runs_per_hour": rate}


def _terminate(_signo: int, _frame: Any) -> None:
    raise KeyboardInterrupt


def run_campaign(args: argparse.Namespace) -> int:
    """CLI entry (``ft campaign``)."""
    if args.workers is not None and args.workers < 1:
        raise SpecError(f"--workers: must be >= 1 (got {args.workers})")
    if args.workers is not None and args.scheduler is not None:
        raise SpecError("--workers: not with --scheduler (the cluster at the address has its own workers)")
    campaign = load_campaign(args.spec)
    out = Path(args.out)
    results = out / RESULTS
    rows: list[dict[str, Any]] = []
    if results.exists():
        if not args.resume:
            raise SpecError(f"{results}: exists (use --resume to skip its points, or another --out)")
        try:
            rows = read_results(results)
        except Exception as exc:  # noqa: BLE001 -- anything pyarrow says about a damaged file
            raise SpecError(f"{results}: cannot read it ({type(exc).__name__}: {exc})") from None
    out.mkdir(parents=True, exist_ok=True)
    done_ids = {r.get("point") for r in rows}
    seen: set[str] = set()
    todo = []
    for p in campaign.points:
        if p.point_id not in done_ids and p.point_id not in seen:
            todo.append(p)
        seen.add(p.point_id)
    skipped = len(campaign.points) - len(todo)
    load_before = _uptime()
    print(f"ft campaign {campaign.name}: {len(campaign.points)} points, {len(todo)} to run"
          + (f", {skipped} already in {results} or repeated" if skipped else "") + f"; {load_before}",
          file=sys.stderr)
    meta: dict[str, Any] = {}
    interrupted = False
    if threading.current_thread() is threading.main_thread():  # SIGTERM ends a campaign as Ctrl-C does
        signal.signal(signal.SIGTERM, _terminate)
    try:
        if todo:
            meta = execute(campaign, out, todo, rows, workers=args.workers, scheduler=args.scheduler,
                           keep_logs=args.keep_logs, quiet=args.quiet)
    except KeyboardInterrupt:
        interrupted = True
    meta["load"] = f"before: {load_before}; after: {_uptime()}"
    ids = {p.point_id for p in campaign.points}
    mine = [r for r in rows if r.get("point") in ids]
    write_report(campaign, mine, out, meta, figures=not args.no_figures and not interrupted)
    if interrupted:
        print(f"\nft campaign: interrupted; {len(rows)} finished rows kept in {results}", file=sys.stderr)
        return 130
    ok = sum(r.get("status") == STATUS_OK for r in mine)
    print(f"ft campaign: {len(mine)} rows ({ok} ran, {len(mine) - ok} failed) in {results}; {out / 'campaign.md'}")
    if "throughput" in meta:
        print(f"throughput: {meta['throughput']} ({meta['load']}; other load on the machine slows it)")
        print(f"memory: {meta['memory']}")
        if "cpu" in meta:
            print(f"cpu: {meta['cpu']}")
    return 0
