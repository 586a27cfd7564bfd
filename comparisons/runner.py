"""Running the main job's scenarios, in this process or on worker processes, with one progress bar.

The scenarios are independent (each builds its own models, runs and figure), so with ``jobs > 1``
they run on a pool of ``jobs`` fresh (spawned) worker processes, each scenario whole in one worker,
and give the same results as in this process. A worker reports its progress through a queue; the
bar counts whole steps (PROGRESS_STEPS per scenario) and names the finished scenarios.
``finished`` is called in this process after each scenario with every result so far, in the order
of `names`, so the caller can keep them on disk. A scenario that raises does not stop the
others: they finish, ``finished`` sees them, and then the first error is raised here; so does a
worker that dies without a result (which a bare process pool would wait for forever). Ctrl-C
stops the workers at once and raises KeyboardInterrupt after the finished results are passed on.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from tqdm import tqdm

from comparisons.scenarios import SCENARIOS
from comparisons.scenarios.result import ScenarioResult

#: Progress-bar steps per scenario.
PROGRESS_STEPS = 1000
#: How often (s) this process looks for worker progress and finished scenarios.
POLL = 0.2

Finished = Callable[[list[ScenarioResult]], None]
Scenario = Callable[..., ScenarioResult]

_queue = None  # the progress queue, in a worker process


def default_jobs(count: int) -> int:
    """Worker processes for `count` scenarios: the CPUs this process may use, at most `count`."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(cpus or 1, count))


def run_scenarios(
    out: Path,
    names: Sequence[str],
    horizon: float,
    jobs: int = 1,
    finished: Finished | None = None,
    table: Mapping[str, Scenario] = SCENARIOS,
) -> list[ScenarioResult]:
    """Every scenario of `names` (keys of `table`) at `horizon`, its figures written to `out`:
    the results in the order of `names`. ``jobs = 1`` runs them here, one after the other; more
    runs them on that many worker processes (a scenario function must then be importable by its
    module and name, as pickle sends it)."""
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    bar_format = "{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}"
    with tqdm(total=PROGRESS_STEPS * len(names), bar_format=bar_format, dynamic_ncols=True) as bar:
        shown = _Bar(bar, names)
        if jobs == 1 or len(names) <= 1:
            results = _here(table, out, names, horizon, shown, finished)
        else:
            jobs = min(jobs, len(names))
            results = _on_workers(table, out, names, horizon, jobs, shown, finished)
        bar.set_description(f"{len(names)}/{len(names)} scenarios done")
    return results


class _Bar:
    """The bar's count, the sum of the scenarios' whole progress steps, and its description: the
    scenario each process runs now, and how many are done."""

    def __init__(self, bar: tqdm, names: Sequence[str]) -> None:
        self.bar, self.names = bar, list(names)
        self.steps = dict.fromkeys(names, 0)
        self.running: dict[int, str] = {}  # process id: its scenario
        self.done: set[str] = set()
        self.describe()

    def describe(self) -> None:
        running = [n for n in self.running.values() if n not in self.done]
        self.bar.set_description(
            f"{', '.join(running)}{' ' if running else ''}({len(self.done)}/{len(self.names)} done)"
        )

    def progress(self, name: str, fraction: float, process: int = 0) -> None:
        if self.running.get(process) != name:
            self.running[process] = name
            self.describe()
        step = int(PROGRESS_STEPS * min(max(fraction, 0.0), 1.0))
        if step > self.steps[name]:
            self.bar.update(step - self.steps[name])
            self.steps[name] = step

    def finish(self, name: str) -> None:
        self.done.add(name)
        self.bar.update(PROGRESS_STEPS - self.steps[name])
        self.steps[name] = PROGRESS_STEPS
        self.describe()


def _here(table, out, names, horizon, shown: _Bar, finished) -> list[ScenarioResult]:  # noqa: ANN001
    results = []
    for name in names:
        shown.progress(name, 1.0 / PROGRESS_STEPS)  # (named as running from its start)
        progress = lambda f, n=name: shown.progress(n, f)  # noqa: E731
        results.append(table[name](out, progress, horizon=horizon))
        shown.finish(name)
        if finished is not None:
            finished(list(results))
    return results


def _start_worker(progress_queue) -> None:  # noqa: ANN001
    """A worker's initializer: keep the queue; Ctrl-C is for the main process to handle."""
    global _queue
    _queue = progress_queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _worker(scenario: Scenario, name: str, out: Path, horizon: float) -> ScenarioResult:
    sent = [0]

    def progress(fraction: float) -> None:
        step = int(PROGRESS_STEPS * min(max(fraction, 0.0), 1.0))
        if step > sent[0]:  # whole steps only: a scenario may report every integration step
            sent[0] = step
            _queue.put((name, fraction, os.getpid()))

    _queue.put((name, 1.0 / PROGRESS_STEPS, os.getpid()))
    return scenario(out, progress, horizon=horizon)


def _gone(process: int) -> bool:
    """Whether the process has ended (the pool reaps its workers, so an ended one is gone)."""
    try:
        os.kill(process, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _on_workers(table, out, names, horizon, jobs, shown: _Bar, finished) -> list[ScenarioResult]:  # noqa: ANN001
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no forked threads
    progress_queue = context.SimpleQueue()  # (written at once: a dying worker leaves its pid)
    pool = context.Pool(jobs, initializer=_start_worker, initargs=(progress_queue,))
    pending = {name: pool.apply_async(_worker, (table[name], name, out, horizon)) for name in names}
    results: dict[str, ScenarioResult] = {}
    error: BaseException | None = None
    try:
        while pending:
            if progress_queue.empty():
                time.sleep(POLL)
            while not progress_queue.empty():  # take what came, then look at the jobs
                shown.progress(*progress_queue.get())
            for name in [n for n, job in pending.items() if job.ready()]:
                job = pending.pop(name)
                try:
                    results[name] = job.get()
                except Exception as exc:  # noqa: BLE001  (raised below, after the others)
                    error = error or exc
                    continue
                shown.finish(name)
                if finished is not None:
                    finished([results[n] for n in names if n in results])
            for process, name in list(shown.running.items()):
                if name in pending and _gone(process):  # (the pool would wait for it forever)
                    pending.pop(name)
                    error = error or RuntimeError(
                        f"scenario {name}: its worker process {process} ended without a result "
                        "(killed, out of memory, or a crash in compiled code)"
                    )
    finally:  # every result is in (or Ctrl-C): stop the workers now (close() would wait for a
        pool.terminate()  # dead worker's task for ever)
        pool.join()
    if error is not None:
        raise error
    return [results[n] for n in names]
