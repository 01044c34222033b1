"""Flying a campaign: one row in a worker (`fly_row`), a local process pool or Ray to fly many,
and `run_campaign`, which opens (or resumes) the folder, flies the rows not yet done, keeps
results.jsonl in index order and writes summary.json.

A row's `result` does not depend on the runner: the same (config, seed, index) gives the same
bits with 1 or 2 local workers or on Ray (tested).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from heli_mj import HeliMjError
from heli_mj.campaign.config import (
    BACKENDS,
    DECK_MODELS,
    ENVELOPE,
    RESULTS,
    SUMMARY,
    TIMING_KEYS,
    CampaignConfig,
)
from heli_mj.campaign.results import open_campaign, row_line, write_atomic
from heli_mj.campaign.sampling import build_input, deck_features, sample_row
from heli_mj.campaign.stats import summarize
from heli_mj.files import FolderLock, atomic_output, writable_dir, writing
from heli_mj.missions.landing import LandingConfig, land
from heli_mj.model.params import HeliParams
from heli_mj.model.trim import check_hover, trim
from heli_mj.progress import Bar, bar
from heli_mj.serde import jsonable
from heli_mj.workers import process_pool, stop_pool

# (envelope table, path, title) -> the path written; e.g. io.campaign_plots.plot_envelope
EnvelopePlotter = Callable[[dict, Path, str], Any]


def fly_row(index: int, spec: dict, config_hash: str = "") -> dict:
    """Fly one row (runs in a worker). A landing that raises gives a row with `error`."""
    t0 = time.perf_counter()
    inp = build_input(spec)
    feats = deck_features(inp.deck)
    g = inp.wind
    feats["gust_amplitude"] = float(g.amplitude * np.linalg.norm(g.direction)) if g else 0.0
    feats["deck_friction"] = float(inp.cfg.gear.deck_friction)
    try:
        r = land(inp.cfg, inp.params, inp.deck, wind=inp.wind)
    except Exception as e:  # noqa: BLE001 - one broken landing must not end a campaign
        r = {"error": f"{type(e).__name__}: {e}", "success": False, "safe": False}
    timing = {k: r.pop(k) for k in TIMING_KEYS if k in r}
    timing["row_wall_s"] = time.perf_counter() - t0
    timing["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    return {"index": int(index), "config_hash": config_hash, "input": spec,
            "features": jsonable(feats), "result": jsonable(r), "timing": jsonable(timing)}


_pinned = False


def pin_blas_threads() -> None:
    """One BLAS thread in this worker process, once: a landing's matrices are small, and the
    idle threads of a multi-threaded BLAS spin on the cores the other workers need (measured:
    1.05 cores per landing unpinned, 0.97 pinned). Uses threadpoolctl when it is installed;
    the environment variables cover BLAS libraries loaded later in the process."""
    global _pinned
    if _pinned:
        return
    _pinned = True
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[k] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def fly_row_in_worker(index: int, spec: dict, config_hash: str = "") -> dict:
    """`fly_row` in a worker process of a pool or a Ray cluster: BLAS pinned to one thread."""
    pin_blas_threads()
    return fly_row(index, spec, config_hash)


# ----------------------------------------------------------------------------------------
# progress
# ----------------------------------------------------------------------------------------
def _progress_bar(total: int, done: int, enabled: bool | None) -> Bar:
    """Rows done / total, safe landings / landings flown now, landings per minute and the time
    left, on stderr; `enabled=None`: only when stderr is a terminal."""
    return bar(total, "campaign", enabled, initial=done, smoothing=0,
               postfix="safe 0/0  0.0/min",
               bar_format="{desc} |{bar:30}| {n_fmt}/{total_fmt}{postfix}  eta {remaining}")


def _show(b: Bar, safe: int, flown: int) -> None:
    """Count one more landing flown (`safe` of `flown` so far) on the bar."""
    if not b.disable:
        el = b.format_dict["elapsed"]
        rate = flown / el * 60 if el > 0 else 0.0
        b.set_postfix_str(f"safe {safe}/{flown}  {rate:.1f}/min", refresh=False)
    b.update(1)


# ----------------------------------------------------------------------------------------
# runners
# ----------------------------------------------------------------------------------------
def _run_local(jobs: Iterable, n_jobs: int, workers: int,
               on_row: Callable[[dict], None]) -> None:
    if workers <= 1 or n_jobs <= 1:
        for j in jobs:
            on_row(fly_row(*j))
        return
    import multiprocessing
    import threading
    from concurrent.futures import FIRST_COMPLETED, wait

    # fork is quick and needs no __main__ guard, but is unsafe once other threads run (a Ray
    # driver, a video writer): then spawn (clean interpreters). Rows are the same either way.
    ctx = multiprocessing.get_context("fork" if threading.active_count() == 1 else "spawn")
    ex = process_pool(min(workers, n_jobs), mp_context=ctx, initializer=pin_blas_threads)
    ok = False
    try:
        todo = iter(jobs)
        running = set()
        for j in todo:  # keep ~2 jobs per worker queued, not the whole campaign
            running.add(ex.submit(fly_row_in_worker, *j))
            if len(running) >= 2 * workers:
                break
        while running:
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for f in finished:
                on_row(f.result())
                nxt = next(todo, None)
                if nxt is not None:
                    running.add(ex.submit(fly_row_in_worker, *nxt))
        ok = True
    finally:
        if ok:
            ex.shutdown(wait=True, cancel_futures=True)
        else:  # interrupted (or failed): end the workers now, leave none behind
            stop_pool(ex)


def ray_init(ray, workers: int, address: str | None) -> bool:
    """Connect to `address` / RAY_ADDRESS, else start a local Ray with `workers` CPUs; returns
    whether this call started it (and so should shut it down)."""
    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or None
    import logging

    kw = {"log_to_driver": False, "ignore_reinit_error": True, "logging_level": logging.WARNING}
    if address:
        _check_reachable(address)
    try:
        if address:
            ray.init(address=address, **kw)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, **kw)
    except (ConnectionError, RuntimeError, ValueError) as e:
        where = address or "a local Ray"
        raise HeliMjError(f"cannot start or connect to Ray at {where}: {e}") from None
    return True


def _check_reachable(address: str) -> None:
    """Refuse a Ray address nothing listens on, in one line: ray.init would retry it for
    minutes, printing its own connection errors."""
    import socket
    from urllib.parse import urlsplit

    if address in ("auto", "local"):
        return
    u = urlsplit(address if "://" in address else f"ray://{address}")
    try:
        host, port = u.hostname, u.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise HeliMjError(f"Ray address {address!r} is not HOST:PORT (or ray://HOST:PORT)")
    try:
        socket.create_connection((host, port), timeout=3.0).close()
    except OSError as e:
        raise HeliMjError(f"cannot reach Ray at {address}: {e.strerror or e}; start a cluster "
                          "(ray start --head) or leave out --ray-address for a local Ray"
                          ) from None


def _import_ray():
    try:
        import ray
    except ImportError:
        raise HeliMjError("backend 'ray' needs Ray: pip install 'heli-mj[ray]' "
                          "(or use --backend local)") from None
    return ray


def _run_ray(jobs: Iterable, workers: int, address: str | None,
             on_row: Callable[[dict], None]) -> None:
    ray = _import_ray()
    started = ray_init(ray, workers, address)
    try:
        remote = ray.remote(num_cpus=1)(fly_row_in_worker)
        cpus = int(ray.cluster_resources().get("CPU", workers)) or 1
        cap = 2 * cpus
        todo = iter(jobs)
        running = []
        for j in todo:
            running.append(remote.remote(*j))
            if len(running) >= cap:
                break
        while running:
            ready, running = ray.wait(running, num_returns=1)
            for ref in ready:
                on_row(ray.get(ref))
                nxt = next(todo, None)
                if nxt is not None:
                    running.append(remote.remote(*nxt))
    finally:
        if started:
            ray.shutdown()


# ----------------------------------------------------------------------------------------
# a campaign
# ----------------------------------------------------------------------------------------
def run_campaign(
    n: int,
    workers: int = 1,
    seed: int = 0,
    out_dir: str | Path = "campaign",
    backend: str = "local",
    ray_address: str | None = None,
    max_gust: float = 5.0,
    deck_models: Iterable[str] = DECK_MODELS,
    deck_share: Iterable[float] | None = None,
    base: LandingConfig | None = None,
    params: HeliParams | None = None,
    progress: bool | None = None,
    plot: EnvelopePlotter | None = None,
    **config: Any,
) -> dict:
    """Fly rows 0..n-1 (those not yet in out_dir/results.jsonl) and summarize all n.

    `workers`: processes for the local backend (1 = in this process) or the CPUs of a local
    Ray; `backend="ray"` connects to `ray_address` or $RAY_ADDRESS (else starts a local Ray).
    `base` is the LandingConfig every row starts from (planner, horizons, judge); other
    `CampaignConfig` fields (start_center, sinusoid_scale, ...) go in `config`.
    `progress`: a progress bar on stderr (None: only when stderr is a terminal).
    `plot(envelope, path, title)` draws the envelope table into out_dir/envelope.png (the CLI
    passes `heli_mj.io.campaign_plots.plot_envelope`); None: no picture.
    Writes results.jsonl (one row per landing, flushed as each finishes, finally in index
    order), summary.json (also returned) and, with `plot`, envelope.png.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise HeliMjError(f"campaign n={n!r} must be an integer >= 1")
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise HeliMjError(f"campaign workers={workers!r} must be an integer >= 1")
    if backend not in BACKENDS:
        raise HeliMjError(f"campaign backend={backend!r} is not one of {', '.join(BACKENDS)}")
    try:
        cfg = CampaignConfig(seed=seed, max_gust=float(max_gust),
                             deck_models=tuple(deck_models),
                             deck_share=None if deck_share is None else tuple(
                                 float(s) for s in deck_share),
                             base=base or LandingConfig(), params=params or HeliParams(),
                             **config)
    except TypeError as e:
        raise HeliMjError(f"campaign: {e}") from None
    # refused before the folder is touched: a backend that is not installed, a helicopter
    # that cannot hover within the base landing's input limits
    if backend == "ray":
        _import_ray()
        address = ray_address or os.environ.get("RAY_ADDRESS")
        if address:
            _check_reachable(address)
    lim = cfg.base.mpc.limits
    check_hover(trim(cfg.params), cfg.base.cascade.T_M_limits, lim.flap_rad, lim.euler_deg)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise HeliMjError(f"campaign out_dir {out} exists and is not a directory")
    writable_dir(out)
    with FolderLock(out, "campaign"):  # two campaigns into one folder would fly rows twice
        return _run_locked(cfg, n, out, backend, workers, ray_address, progress, plot)


def _run_locked(cfg: CampaignConfig, n: int, out: Path, backend: str, workers: int,
                ray_address: str | None, progress: bool | None,
                plot: EnvelopePlotter | None) -> dict:
    h = cfg.hash()
    existing = open_campaign(out, cfg, n)
    # rows that ended in an error are flown again (their later line wins)
    done = {r["index"]: r for r in existing if not r.get("result", {}).get("error")}
    order = [r["index"] for r in existing]  # as in the file
    pending = [i for i in range(n) if i not in done]
    results = out / RESULTS
    pbar = _progress_bar(n, sum(1 for i in done if i < n), progress)
    wall0 = time.perf_counter()
    flown = safe = 0

    with writing(results, "results file"), results.open("a") as f:
        def on_row(row: dict) -> None:
            nonlocal flown, safe
            f.write(row_line(row))  # one row per line, flushed as it lands
            f.flush()
            done[row["index"]] = row
            order.append(row["index"])
            flown += 1
            safe += bool(row["result"].get("safe"))
            _show(pbar, safe, flown)

        jobs = ((i, sample_row(cfg, i), h) for i in pending)  # drawn as submitted
        try:
            if backend == "ray":
                _run_ray(jobs, workers, ray_address, on_row)
            else:
                _run_local(jobs, len(pending), workers, on_row)
        finally:
            pbar.close()
    wall = time.perf_counter() - wall0

    rows = sorted(done.values(), key=lambda r: r["index"])
    if order != [r["index"] for r in rows]:  # also drops the error rows flown again
        with writing(results, "results file"):
            write_atomic(results, "".join(row_line(r) for r in rows))  # index order
    summary = summarize(rows, cfg, n)
    summary.update(
        requested=int(n), flown=flown, resumed=n - len(pending),
        config_hash=h, seed=cfg.seed, backend=backend, workers=int(workers),
        wall_s=wall, landings_per_min=flown / wall * 60 if flown and wall > 0 else None,
        results=str(results), summary_path=str(out / SUMMARY),
    )
    if plot is not None and summary["n"]:
        with writing(out / ENVELOPE, "envelope plot"), atomic_output(out / ENVELOPE) as tmp:
            plot(summary["envelope"], tmp,
                 f"safe landings / landings (N={summary['n']}, seed {cfg.seed})")
        summary["envelope_png"] = str(out / ENVELOPE)
    summary = jsonable(summary)
    with writing(out / SUMMARY, "summary"):
        write_atomic(out / SUMMARY, json.dumps(summary, indent=1) + "\n")
    return summary
