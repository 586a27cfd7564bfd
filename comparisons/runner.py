"""Running the main job's scenarios, in this process or on worker processes, with one progress bar.

The scenarios are independent (each builds its own models, runs and figure), so with ``jobs > 1``
they run on ``jobs`` fresh (spawned) worker processes, each scenario whole in one worker, and give
the same results as in this process. Each worker has its own pipe, on which it sends its progress
and then its result, and this process knows which scenario each worker holds, so a worker that
dies (killed, out of memory, a crash in compiled code, a scenario module that cannot be imported)
fails that scenario with a message, and a new worker takes the rest. The bar counts whole steps
(PROGRESS_STEPS per scenario) and names the scenario each worker runs.

``finished`` is called in this process after each scenario with every result so far, in the order
of `names`, and the failures so far (name: traceback), so the caller can keep them on disk. A
scenario that fails to run (raises, or its worker dies) does not stop the others: they finish,
``finished`` sees them, and then :class:`ScenarioFailed` is raised with every failure's traceback
(or the worker's exit code) and the finished results. Ctrl-C stops the workers at once and
raises KeyboardInterrupt after the finished results are passed on.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import traceback
from collections.abc import Callable, Mapping, Sequence
from multiprocessing.connection import wait
from pathlib import Path

from tqdm import tqdm

from comparisons.scenarios import SCENARIOS
from comparisons.scenarios.result import ScenarioResult

#: Progress-bar steps per scenario.
PROGRESS_STEPS = 1000
#: How often (s) this process looks for worker progress and finished scenarios.
POLL = 0.2
#: Seconds to wait for a worker whose pipe has closed to be reaped, so its exit code is known: the
#: pipe closes as the process exits, a moment before the system reports its status.
REAP_WAIT = 10.0

Finished = Callable[[list[ScenarioResult], dict[str, str]], None]
Scenario = Callable[..., ScenarioResult]


class ScenarioFailed(RuntimeError):
    """Scenarios that did not run to a result: `failures` maps each one's name to its traceback
    (or to why its worker ended); `results` holds the others, finished, in the order of `names`."""

    def __init__(self, failures: dict[str, str], results: list[ScenarioResult]) -> None:
        self.failures, self.results = failures, results
        details = "\n".join(f"scenario {name} failed:\n{text}" for name, text in failures.items())
        super().__init__(details)


def _whole_steps(fraction: float) -> int:
    """A scenario's progress fraction in the bar's whole steps (0 to PROGRESS_STEPS)."""
    return int(PROGRESS_STEPS * min(max(fraction, 0.0), 1.0))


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
        step = _whole_steps(fraction)
        if step > self.steps[name]:
            self.bar.update(step - self.steps[name])
            self.steps[name] = step

    def finish(self, name: str) -> None:
        """The scenario has ended (with a result or an error): it is no longer running."""
        self.done.add(name)
        self.bar.update(PROGRESS_STEPS - self.steps[name])
        self.steps[name] = PROGRESS_STEPS
        self.describe()


def _here(table, out, names, horizon, shown: _Bar, finished) -> list[ScenarioResult]:  # noqa: ANN001
    results, failures = [], {}
    for name in names:
        shown.progress(name, 1.0 / PROGRESS_STEPS)  # (named as running from its start)
        progress = lambda f, n=name: shown.progress(n, f)  # noqa: E731
        try:
            results.append(table[name](out, progress, horizon=horizon))
        except Exception:  # noqa: BLE001  (raised below, after the others)
            failures[name] = traceback.format_exc()
        finally:
            shown.finish(name)
        if finished is not None:
            finished(list(results), dict(failures))
    if failures:
        raise ScenarioFailed(failures, results)
    return results


def _serve(tasks, replies, out: Path, horizon: float) -> None:  # noqa: ANN001
    """A worker process (until it is terminated): run each scenario sent on `tasks`, and send on
    `replies` ("progress", fraction) in whole steps, then ("ok", result) or ("error", text)."""
    import matplotlib

    matplotlib.use("Agg")  # figures to files, whatever display the main process has
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the main process to handle
    while True:
        try:
            task = tasks.recv()  # (unpickling imports the scenario's module)
            sent = [0]

            def progress(fraction: float, sent: list[int] = sent) -> None:
                step = _whole_steps(fraction)
                if step > sent[0]:  # whole steps only: a scenario may report every step
                    sent[0] = step
                    replies.send(("progress", fraction))

            result = task(out, progress, horizon=horizon)
            replies.send(("ok", result))
        except Exception:  # noqa: BLE001  (the main process raises it)
            replies.send(("error", traceback.format_exc()))


class _Worker:
    """One worker process, its two pipes, and the scenario it runs (None when idle)."""

    def __init__(self, context, out: Path, horizon: float) -> None:  # noqa: ANN001
        their_tasks, self.tasks = context.Pipe(duplex=False)
        self.replies, their_replies = context.Pipe(duplex=False)
        self.process = context.Process(
            target=_serve, args=(their_tasks, their_replies, out, horizon), daemon=True
        )
        self.process.start()
        their_tasks.close()  # (this process keeps its own ends only: EOF when the worker dies)
        their_replies.close()
        self.name: str | None = None

    def give(self, name: str, scenario: Scenario, shown: _Bar) -> None:
        self.name = name
        shown.progress(name, 1.0 / PROGRESS_STEPS, self.process.pid)  # (named as running)
        try:
            self.tasks.send(scenario)
        except OSError:  # it has ended: _read reports the scenario
            pass

    def stop(self) -> None:
        if self.process.is_alive():
            self.process.terminate()
        self.process.join()


def _on_workers(table, out, names, horizon, jobs, shown: _Bar, finished) -> list[ScenarioResult]:  # noqa: ANN001
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no forked threads
    waiting = list(names)
    workers = [_Worker(context, out, horizon) for _ in range(jobs)]
    results: dict[str, ScenarioResult] = {}
    failures: dict[str, str] = {}
    try:
        for worker in workers[: len(waiting)]:
            name = waiting.pop(0)
            worker.give(name, table[name], shown)
        while any(worker.name is not None for worker in workers):
            busy = [worker for worker in workers if worker.name is not None]
            wait([w.replies for w in busy] + [w.process.sentinel for w in busy], timeout=POLL)
            for k, worker in enumerate(workers):
                name = worker.name
                if name is None:
                    continue
                kind, payload = _read(worker)
                while kind == "progress":
                    shown.progress(name, payload, worker.process.pid)
                    kind, payload = _read(worker)
                if kind is None:  # still running
                    continue
                worker.name = None
                shown.finish(name)
                if kind == "ok":
                    results[name] = payload
                elif kind == "error":
                    failures[name] = str(payload)
                else:  # the worker ended: a new one takes the rest
                    worker.process.join(REAP_WAIT)  # (its exit code, not None, once reaped)
                    failures[name] = (
                        f"its worker process ended without a result (exit code "
                        f"{worker.process.exitcode}: killed, out of memory, a crash in compiled "
                        "code, or the scenario's module failed to import)"
                    )
                    worker.stop()
                    worker = workers[k] = _Worker(context, out, horizon)
                if finished is not None:
                    finished(*_in_order(names, results, failures))
                if waiting:
                    following = waiting.pop(0)
                    worker.give(following, table[following], shown)
    finally:  # every result is in (or Ctrl-C): stop the workers now
        for worker in workers:
            worker.stop()
    finished_results, failed = _in_order(names, results, failures)
    if failed:
        raise ScenarioFailed(failed, finished_results)
    return finished_results


def _in_order(
    names: Sequence[str], results: dict[str, ScenarioResult], failures: dict[str, str]
) -> tuple[list[ScenarioResult], dict[str, str]]:
    """The results and the failures so far, each in the order of `names`."""
    ordered = [results[n] for n in names if n in results]
    return ordered, {n: failures[n] for n in names if n in failures}


def _read(worker: _Worker) -> tuple[str | None, object]:
    """The worker's next message, (None, None) while it runs and has sent nothing, or
    ("ended", None) when it has ended without a result (its pipe closed, or unreadable)."""
    try:
        if not worker.replies.poll():
            return ("ended", None) if not worker.process.is_alive() else (None, None)
        return worker.replies.recv()
    except (EOFError, OSError):
        return "ended", None
    except Exception:  # noqa: BLE001  (a result that cannot be unpickled here)
        return "error", traceback.format_exc()
