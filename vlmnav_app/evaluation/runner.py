"""The resumable evaluation runner behind `vlmnav-app eval`.

episodes.jsonl in the run directory is the source of truth: on start, every episode with a line
there is done and is not run again; the rest run in this process (one worker) or in `workers`
worker processes (forked where that is safe, else spawned: `_start_method`), each with its own
share of the scenes (`shares.py`), handed out an episode at a time as its threads come free
and, once a share is done, the others' last episodes, with up to `workers x concurrency`
episodes at once in threads, divided among the processes by the size of their shares. Each
finished episode's line is appended and fsynced at once, and summary.json is rewritten, so an
interrupt at any moment loses at most the episodes in flight.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import resource_tracker
from dataclasses import dataclass, field
from pathlib import Path
from queue import Empty
from typing import Any

from .. import __version__
from ..core.build import camera_config
from ..core.run_format import manifest, write_manifest
from ..errors import UserError
from ..plugins import BACKENDS, METHODS
from ..sim.render_gl import gl_context_made
from ..sim.scene_maps import save_all
from .calling_threads import compute_in_calling_threads, workers_compute_in_caller
from .episode_io import load_episode_set
from .episode_set import EpisodeSet
from .generate import check_against_scenes
from .malloc_arenas import limit_malloc_arenas
from .settings import EXECUTORS, EvalSettings, file_digest, fingerprint
from .shares import EpisodeDispatch, scene_shares, share_concurrency
from .ray_executor import require_ray, run_on_ray
from .resources import code_digest
from .store import SUMMARY, RunDirectory
from .summary import summarize
from .tables import details_table, results_table
from .worker import EpisodeWorker, crash_record

BUNDLED_SETS = {"objectnav": "objectnav_v1.json", "goat": "goat_v1.json"}
CRASH_RETRIES = 1  # an episode whose worker process dies is retried once, then recorded as failed


def bundled_episodes_dir() -> Path:
    package = Path(__file__).resolve().parent.parent
    for candidate in (package / "_bundled" / "episodes", package.parent / "episodes"):
        if candidate.is_dir():
            return candidate
    return package.parent / "episodes"


def episode_file_for(settings: EvalSettings) -> Path:
    if settings.episode_file:
        return Path(settings.episode_file)
    return bundled_episodes_dir() / BUNDLED_SETS[settings.task]


def episode_set_digest(path: Path, episode_set: EpisodeSet) -> str:
    images = sorted({path.parent / g.image for e in episode_set.episodes for g in e.goals if g.image})
    return file_digest(path, images)


def load_selection(settings: EvalSettings) -> tuple[EpisodeSet, EpisodeSet, Path, str]:
    """(the whole set, the selected episodes, its path, its digest) for these settings."""
    path = episode_file_for(settings)
    episode_set = load_episode_set(path)
    if episode_set.task != settings.task:
        raise UserError(f"{path}: holds {episode_set.task} episodes, but --task is {settings.task}")
    scenes = list(settings.scenes)
    known = {e.scene for e in episode_set.episodes}
    for name in scenes:
        if name not in known:
            raise UserError(f"--scenes: {name!r} has no episodes in {path} (it has: {', '.join(sorted(known))})")
    return episode_set, episode_set.select(scenes, settings.episodes), path, episode_set_digest(path, episode_set)


def run_fingerprint(settings: EvalSettings) -> str:
    _, _, path, digest = load_selection(settings)
    return fingerprint(settings, digest)


def run_config(settings: EvalSettings, path: Path, digest: str) -> dict[str, Any]:
    return {
        "code_digest": code_digest(),
        "fingerprint": fingerprint(settings, digest),
        "result_settings": settings.result_settings(),
        "settings": settings.to_json(),
        "episode_file": str(path),
        "episode_set_digest": digest,
        "app_version": __version__,
    }


@dataclass
class EvalResult:
    run_dir: Path
    summary: dict[str, Any]
    table: str
    # The scenes each worker slot built, one list a slot (empty for a run in this process): with
    # shares by scene, a scene appears in one slot only, unless a slot took over another's
    # episodes of a scene new to it (`EpisodeDispatch`).
    worker_scenes: list[list[str]] = field(default_factory=list)
    # The episodes each worker slot was handed, in order (`EpisodeDispatch`; empty for a run in
    # this process or on Ray).
    worker_episodes: list[list[str]] = field(default_factory=list)


# ------------------------------------------------------------------------------- one process


_WORKER: EpisodeWorker | None = None
# the runner's queue: ("start", id), ("done", record), ("free", slot), ("scenes", [names])
_RESULTS: Any = None
_INBOXES: list[Any] | None = None  # a queue a slot of the pool: the episode ids it is handed, None to end


# What a worker process imports as it starts, before it knows the run (the runner is still
# checking the episodes against their scenes on the other core): the simulator (pybullet,
# moderngl, scipy) and the scene checks its first scene's load runs. Without these its first
# episode imported them (~0.7 s of a ~1 s start on 2 cores).
WARM_IMPORTS = ("vlmnav_app.sim.env", "vlmnav_app.scenes.validation")


def warm_imports(settings: EvalSettings) -> tuple[str, ...]:
    """What a worker process of this run imports before its first episode: the simulator and the
    scene checks (WARM_IMPORTS), the method's and backend's modules and what they import only
    as they build (the backend's SDK: `PluginSpec.warm_imports`)."""
    specs = (METHODS.spec(settings.method), BACKENDS.spec(settings.vlm))
    entry_modules = tuple(spec.entry_point.partition(":")[0] for spec in specs if spec.entry_point)
    return (*WARM_IMPORTS, *entry_modules,
            *(name for spec in specs for name in spec.warm_imports))


def _import_all(names: tuple[str, ...]) -> None:
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError:  # an optional extra not installed: the worker says so when it builds
            pass


def _init_worker(results: Any, inboxes: list[Any], compute_in_caller: bool = False,
                 imports: tuple[str, ...] = WARM_IMPORTS) -> None:
    limit_malloc_arenas()  # first: glibc fixes the arena limit when a second thread first allocates
    if compute_in_caller:  # before any GL context: a worker a core (calling_threads.py)
        compute_in_calling_threads()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends us
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)  # a closed terminal: likewise (stop_signals.py)
    # A forked worker has the parent's stop-signal handlers (stop_signals.py); the pool ends its
    # workers with SIGTERM, which must end them, as it ends a spawned one.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    global _RESULTS, _INBOXES
    _RESULTS, _INBOXES = results, inboxes
    _import_all(imports)  # a forked worker has them already


def _started() -> None:
    """A task that makes the pool start a process (one a submit: `_start_pool`)."""


def _open_worker(settings_json: dict[str, Any], episode_file: str, steps_path: str) -> EpisodeWorker:
    """This process's EpisodeWorker for the run (made by its first slot: the run is known by then)."""
    global _WORKER
    if _WORKER is None:
        _WORKER = EpisodeWorker(EvalSettings.from_json(settings_json), Path(episode_file), Path(steps_path))
    return _WORKER


def _serve_in_worker(slot: int, threads: int, run: tuple[dict[str, Any], str, str]) -> int:
    """Serve one slot of the pool in this worker process: `threads` threads, each running the
    episodes the runner hands this slot's inbox one at a time (`EpisodeDispatch`) until it is
    handed None, telling the runner when each starts and ends (records are finished there, as
    each episode ends) and when a thread is free for the next. `run`: the settings, episode file
    and steps.jsonl of the run (`_open_worker`)."""
    assert _RESULTS is not None and _INBOXES is not None
    worker, results, inbox = _open_worker(*run), _RESULTS, _INBOXES[slot]
    scenes_before = set(worker.resources.scenes)
    failed: list[BaseException] = []
    served = 0

    def serve() -> None:
        nonlocal served
        while not failed:
            episode_id = inbox.get()
            if episode_id is None or failed:
                return
            results.put(("start", episode_id))
            try:
                results.put(("done", worker.run(episode_id, in_subprocess=True)))
            except BaseException as error:
                failed.append(error)
                for _ in range(threads):  # wake this slot's other threads: no more episodes here
                    inbox.put(None)
                raise
            served += 1
            results.put(("free", slot))

    try:
        if threads <= 1:
            serve()
        else:
            with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="episode") as pool:
                for future in [pool.submit(serve) for _ in range(threads)]:
                    future.result()
    finally:
        save_all()  # what this worker computed is there for the others and for later runs
        results.put(("scenes", sorted(set(worker.resources.scenes) - scenes_before)))
    return served


# ------------------------------------------------------------------------------- the runner


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool, label: str):
        self.bar = None
        if enabled:
            from tqdm import tqdm  # deferred: only a run with a progress bar needs it

            self.bar = tqdm(total=total, initial=done, desc=label, unit="ep", dynamic_ncols=True, file=sys.stderr)

    def update(self, summary: dict[str, Any]) -> None:
        if self.bar is not None:
            sr, spl = summary.get("sr"), summary.get("spl")
            self.bar.set_postfix_str(
                f"SR {100 * (sr or 0):.1f}% SPL {(spl or 0):.3f} failed {summary['episodes_failed']}", refresh=False
            )
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def evaluate(
    settings: EvalSettings,
    out_dir: str | os.PathLike,
    *,
    workers: int = 1,
    concurrency: int = 1,
    progress: bool = True,
    print_table: bool = True,
    retry_failed: bool = False,
    executor: str = "local",
    address: str | None = None,
) -> EvalResult:
    """Run (or resume) an evaluation into `out_dir`; returns the summary and the table.
    Ctrl-C ends it after writing the summary of what finished, then re-raises KeyboardInterrupt."""
    if workers < 1:
        raise UserError(f"--workers: must be at least 1, got {workers}")
    if concurrency < 1:
        raise UserError(f"--concurrency: must be at least 1, got {concurrency}")
    if executor not in EXECUTORS:
        raise UserError(f"--executor: unknown {executor!r}; choose one of: {', '.join(EXECUTORS)}")
    if address and executor != "ray":
        raise UserError("--address: only with --executor ray")
    if executor == "ray":
        require_ray()  # before the run directory is touched
    # Worker processes start first: their imports take the other core while this one checks.
    pool = _start_pool(workers, warm_imports(settings)) if executor == "local" and workers > 1 else None
    try:
        run, episode_set, selected_ids, path, notes = _prepare(settings, out_dir, retry_failed)
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    try:  # the run directory stays locked (one eval at a time) until this run ends
        return _evaluate_open(settings, run, episode_set, selected_ids, path, notes, workers, concurrency,
                              progress, print_table, executor, address, pool)
    finally:
        if pool is not None:
            pool.terminate()  # ended already where it ran the episodes; else (nothing to do) ends here
        run.close()


def _evaluate_open(settings, run, episode_set, selected_ids, path, notes, workers, concurrency, progress,
                   print_table, executor="local", address=None, pool: _Pool | None = None) -> EvalResult:
    records = run.finished()
    todo = [i for i in selected_ids if i not in records]
    label = settings.label()

    def summary_now() -> dict[str, Any]:
        summary = summarize([records[i] for i in selected_ids if i in records], selected=len(selected_ids))
        return {**summary, "label": label, "backend": settings.backend(), "task": settings.task, "notes": notes}

    bar = _Progress(len(selected_ids), len(selected_ids) - len(todo), progress, label)

    def finish(record: dict[str, Any]) -> None:
        run.append_episode(record)
        records[record["episode_id"]] = record
        summary = summary_now()
        run.write_json(SUMMARY, summary)
        bar.update(summary)

    interrupted = False
    worker_scenes: list[list[str]] = []
    worker_episodes: list[list[str]] = []
    try:
        if todo and executor == "ray":
            # Shards: --workers of them, or one per scene by default.
            scene_of = {e.id: e.scene for e in episode_set.episodes}
            shards = workers if workers > 1 else len({scene_of[i] for i in todo})
            worker_scenes = run_on_ray(settings, path, run, episode_set, todo, min(shards, len(todo)),
                                       concurrency, finish, address)
        elif todo and workers == 1:
            _run_here(settings, path, run, todo, finish, min(concurrency, len(todo)))
        elif todo:
            worker_scenes = _run_in_pool(settings, path, run, episode_set, todo, min(workers, len(todo)),
                                         concurrency, finish, worker_episodes, started=pool)
    except KeyboardInterrupt:
        interrupted = True
        # Every writer has ended (the pool's workers are terminated): the interrupt may have come
        # between an episode's line and its bookkeeping, and left steps of the episodes in
        # flight. Make the files consistent and read back what is on disk, so that the summary
        # written below counts exactly the lines there.
        run.drop_unfinished()
        records.clear()
        records.update(run.finished())
    finally:
        bar.close()
    summary = summary_now()
    if len(summary["code_versions"]) > 1:
        notes.append(f"these episodes ran with {len(summary['code_versions'])} different versions of the code "
                     "(the run was resumed after a change); rerun into a new --out for comparable numbers")
        print(f"note: {notes[-1]}", file=sys.stderr)
    run.write_json(SUMMARY, summary)
    table = results_table(settings.task, [(label, summary)])
    if print_table:
        print(f"{table}\n\n{details_table([(label, summary)])}")
    if interrupted:
        print(f"interrupted: {summary['episodes_run']} of {len(selected_ids)} episodes done; "
              "run the same command again to resume", file=sys.stderr)
        raise KeyboardInterrupt
    return EvalResult(run_dir=run.path, summary=summary, table=table, worker_scenes=worker_scenes,
                      worker_episodes=worker_episodes)


def _prepare(settings: EvalSettings, out_dir, retry_failed: bool):
    """Check everything that can be checked before a line is written, then open the run."""
    camera_config(settings.episode)  # a bad --hfov / resolution fails here
    episode_set, selection, path, digest = load_selection(settings)
    notes = check_against_scenes(selection)  # missing scenes / instances fail here, in one line
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    run = RunDirectory.open(out_dir, run_config(settings, path, digest))
    write_manifest(run.path, manifest("eval", method=settings.method, backend=settings.vlm,
                                      backend_label=settings.backend(), settings=settings.to_json(),
                                      task=settings.task))  # kept as it is when the run resumes
    if retry_failed:
        failed = {i for i, r in run.finished().items() if r.get("status") != "ok"}
        if failed:
            run.drop_episodes(failed)
    return run, episode_set, [e.id for e in selection.episodes], path, notes


def _run_here(settings: EvalSettings, path: Path, run: RunDirectory, todo: list[str], finish, concurrency: int) -> None:
    """Run the episodes in this process, up to `concurrency` at once (threads: an episode mostly
    waits for its model). Records are finished here, in this thread, one at a time, in the order
    episodes end; each episode's numbers depend only on its own seed, never on that order."""
    worker = EpisodeWorker(settings, path, run.steps_path)
    try:
        if concurrency == 1:
            for episode_id in todo:
                finish(worker.run(episode_id))
        else:
            _run_threads(worker, todo, concurrency, finish)
        save_all()
    finally:
        worker.resources.close()


def _run_threads(worker: EpisodeWorker, todo: list[str], concurrency: int, finish) -> None:
    pool = ThreadPoolExecutor(max_workers=concurrency, thread_name_prefix="episode")
    try:
        futures = {pool.submit(worker.run, episode_id): episode_id for episode_id in todo}
        for future in as_completed(futures):
            finish(future.result())
    except BaseException:
        # Ctrl-C (or an error in the bookkeeping): no episode writes another step line from now
        # on; the episodes still waiting for a model end at their next step. The caller makes
        # the run directory consistent (drop_unfinished) right after.
        worker.close_gate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _start_resource_tracker_deaf_to_hangups() -> None:
    """multiprocessing's resource tracker is a process in our process group: a closed terminal
    (SIGHUP to the group) killed it, and it printed a traceback per semaphore. A disposition of
    SIG_IGN survives exec, so the tracker started here ignores hang-ups (the runner handles
    them, stop_signals.py)."""
    if not hasattr(signal, "SIGHUP"):
        resource_tracker.ensure_running()
        return
    try:
        previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    except ValueError:  # not the main thread: leave the signals alone
        resource_tracker.ensure_running()
        return
    try:
        resource_tracker.ensure_running()
    finally:
        signal.signal(signal.SIGHUP, previous)


@dataclass
class _Pool:
    """Worker processes, started, and the queues they were started with (`_init_worker`)."""

    executor: ProcessPoolExecutor
    results: Any
    inboxes: list[Any]
    start_method: str = "spawn"

    def terminate(self) -> None:
        """End the workers, and let this process exit without flushing what the inboxes still
        hold: Ctrl-C can land inside an inbox's `put` (the runner hands out episodes in its
        main loop), between the feeder thread's wake-up and its removal from the condition's
        waiters; the queue's close then wakes no one, and joining its feeder at exit hung
        (the workers it fed are gone anyway)."""
        _terminate(self.executor)
        for inbox in self.inboxes:
            inbox.cancel_join_thread()
            inbox.close()


def _start_method() -> str:
    """"fork" where a fork is safe, else "spawn". A forked worker starts with what this process
    has imported; a spawned one imports it all again (about 1 s of CPU a worker, the simulator
    and the SDK: 1.4-2.3 ms of each step of a 64-episode run). A fork is safe from a process with
    one thread only (a lock another thread held would stay held in the child: the console's or
    a test's threads, or this runner's queues after a first pool) and no GL context (an EGL
    display and llvmpipe's threads do not survive a fork), on Linux (macOS's system libraries
    do not support a fork without an exec)."""
    if sys.platform != "linux" or "fork" not in multiprocessing.get_all_start_methods():
        return "spawn"
    if threading.active_count() > 1 or gl_context_made():
        return "spawn"
    return "fork"


def _start_pool(workers: int, imports: tuple[str, ...] = WARM_IMPORTS, fork: bool = True) -> _Pool:
    """`workers` processes, started now. Forked (`fork` and `_start_method`), they start with
    `imports` imported here first (this process's checks import most of them anyway); spawned,
    each imports them while the caller goes on (the runner checks the episodes against their
    scenes meanwhile)."""
    method = _start_method() if fork else "spawn"
    context = multiprocessing.get_context(method)
    if method == "fork":
        _import_all(imports)
    else:  # a forked worker's queues need no tracker: their semaphores have no names
        _start_resource_tracker_deaf_to_hangups()
    results, inboxes = context.Queue(), [context.Queue() for _ in range(workers)]
    executor = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker,
                                   initargs=(results, inboxes, workers_compute_in_caller(workers, _cores()), imports))
    for _ in range(workers):  # the pool starts a process a submit, while none is idle
        executor.submit(_started)
    return _Pool(executor, results, inboxes, method)


def _run_in_pool(settings, path, run, episode_set, todo, workers, concurrency, finish,
                 worker_episodes: list[list[str]] | None = None, started: _Pool | None = None) -> list[list[str]]:
    """Run `todo` in `workers` worker processes (`started`: the first pool, already started),
    each serving one slot: a share of the scenes, handed out an episode at a time as its threads
    come free, and at the end the others' last episodes (`EpisodeDispatch`); return the scenes
    each slot built (and add to `worker_episodes` the episodes each was handed). A dead worker
    (crash, out-of-memory kill) breaks the whole pool: the episodes it was running are retried
    once in a new pool, then recorded as failed."""
    scene_of = {e.id: e.scene for e in episode_set.episodes}
    pending = list(todo)
    crashes: dict[str, int] = {}
    worker_scenes: list[list[str]] = []
    run_args = (settings.to_json(), str(path), str(run.steps_path))
    while pending:
        shares = scene_shares(pending, scene_of, workers)
        # A retry after a crash spawns: by then this process has run the checks and a pool.
        this = started if started is not None else _start_pool(len(shares), warm_imports(settings), fork=False)
        started = None  # a retry after a crash starts a new pool
        pool, results, inboxes = this.executor, this.results, this.inboxes[:len(shares)]
        dispatch = EpisodeDispatch(shares, scene_of)
        running: set[str] = set()

        def take(message) -> None:
            kind, value = message
            if kind == "start":
                running.add(value)
            elif kind == "done" and value["episode_id"] in pending:
                running.discard(value["episode_id"])
                pending.remove(value["episode_id"])
                finish(value)
            elif kind == "free":
                inboxes[value].put(dispatch.next(value))
            elif kind == "scenes":
                worker_scenes.append(value)

        broken = False
        try:
            at_once = share_concurrency([len(share) for share in shares], concurrency * workers)
            for slot, threads in enumerate(at_once):  # each thread's first episode
                for _ in range(threads):
                    inboxes[slot].put(dispatch.next(slot))
            futures = [pool.submit(_serve_in_worker, slot, threads, run_args) for slot, threads in enumerate(at_once)]
            while not all(future.done() for future in futures):
                try:
                    take(results.get(timeout=0.1))
                except Empty:
                    pass
            for future in futures:
                try:
                    future.result()
                except BrokenProcessPool:
                    broken = True
        except BaseException:
            this.terminate()
            raise
        pool.shutdown(wait=True, cancel_futures=True)  # every worker has exited, its messages sent
        _drain(results, take)
        if worker_episodes is not None:
            worker_episodes.extend(dispatch.handed)
        for queue in (results, *this.inboxes):
            queue.close()
        if broken:
            # Every worker has ended (a dead worker breaks the whole pool): the steps that the
            # interrupted episodes wrote go, so that their rerun does not add them twice.
            run.drop_unfinished()
            for episode_id in [e for e in pending if e in running]:
                crashes[episode_id] = crashes.get(episode_id, 0) + 1
                if crashes[episode_id] > CRASH_RETRIES:
                    pending.remove(episode_id)
                    finish(crash_record(episode_set, episode_id, "worker process died (crash or out of memory)"))
        elif pending:  # a share ended without reporting an episode: never loop on it silently
            for episode_id in list(pending):
                pending.remove(episode_id)
                finish(crash_record(episode_set, episode_id, "its worker process ended without a result"))
    return worker_scenes


def _cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _drain(results, take) -> None:
    """Take every message still in the queue: the last ones of workers that have exited (a
    process flushes its queue's pipe before it ends), so none is still on its way and nothing
    is waited for (a 0.2 s wait, twice, was a tenth of a 40-episode run's last second)."""
    while True:
        try:
            take(results.get_nowait())
        except Empty:
            return


def _terminate(pool: ProcessPoolExecutor) -> None:
    """End our own worker processes (only these, by pid) after Ctrl-C or an error: SIGTERM, then
    SIGKILL for any still there 5 s later (one that ignores SIGTERM, or is slow to act on it).
    The pool's manager thread reaps the workers too (it joins them as it shuts down), and a
    worker it has reaped reads as alive to anyone else (their `waitpid` fails, and
    multiprocessing then says "alive"): it is joined before a worker is looked at again, so
    that only a live one is killed and none reads as alive once this returns."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # None once shut down
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    _join(manager, processes)
    for process in processes:
        if process.is_alive():
            process.kill()
    _join(manager, processes)


def _join(manager, processes, timeout_s: float = 5.0) -> None:
    """Wait for the pool's manager thread (None once shut down), then for each worker, at most
    `timeout_s` in all."""
    deadline = time.monotonic() + timeout_s
    if manager is not None:
        manager.join(max(0.0, deadline - time.monotonic()))
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
