"""One scheduler for every multi-worker backend: pipelining, timeouts and requeueing.

The local and Ray backends differ only in how a task reaches a worker and how an answer or a
death comes back. Each supplies a `Transport` with three operations:

- `submit(slot, task)`: send a task to the worker in `slot`; returns a handle that its answer
  will carry (a Ray object ref), or None where answers come back in order (a pipe);
- `wait(timeout)`: block until something happens (or `timeout` s pass) and return the
  `Answer`s and `Loss`es that arrived;
- `replace(slot, kill)`: start a new worker in `slot`, killing the old one first if `kill`;
- `name(slot)`: the worker in `slot`, for messages ("rollout worker 4711").

`Scheduler.execute` runs a list of tasks to completion: each worker holds at most
`pipeline_depth` tasks, so it never waits for the master between episodes; a worker that dies,
or holds a task longer than `task_timeout` seconds, is replaced and its tasks run again, first.
Results are placed by task index, so the order workers finish in never changes the outcome.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any, NamedTuple, Protocol

from escli.errors import WorkerError
from escli.words import plural

PIPELINE = 2
MESSAGES_PER_WORKER = 4  # batch = 0 on a cluster: about this many batches per worker per call


def batch_size(tasks: int, workers: int, setting: int, auto_batches: bool) -> int:
    """Tasks per message: `setting` if given (> 0); else, where batching pays (`auto_batches`,
    a cluster), enough for about `MESSAGES_PER_WORKER` messages per worker; else 1."""
    if setting > 0:
        return setting
    if not auto_batches:
        return 1
    return max(1, -(-tasks // (MESSAGES_PER_WORKER * workers)))


class TaskBatch(NamedTuple):
    """Several tasks in one message; the worker answers with their results, in order."""

    tasks: tuple


def pipeline_depth(todo_left: int, workers: int) -> int:
    """How many tasks a worker may hold: `PIPELINE`, so that it never waits for the master
    between episodes; but one once no more tasks are left than workers, so that the last tasks
    go to whichever worker is free instead of queueing behind a busy one."""
    return PIPELINE if todo_left > workers else 1


class Answer(NamedTuple):
    """A worker's result for one task (`handle` as returned by `submit`, or None: the oldest
    task the slot holds); `busy_s`: seconds the worker spent on it."""

    slot: int
    handle: Any
    result: Any
    busy_s: float


class Loss(NamedTuple):
    """The worker in `slot` is gone (`why`); the tasks it held must run again."""

    slot: int
    why: str


class Transport(Protocol):
    def submit(self, slot: int, task: Any) -> Any: ...
    def wait(self, timeout: float | None) -> list[Answer | Loss]: ...
    def replace(self, slot: int, kill: bool) -> None: ...
    def name(self, slot: int) -> str: ...


class _Held(NamedTuple):
    position: int  # in the task list
    task: Any
    handle: Any


class Scheduler:
    """Runs task lists on the `workers` slots of a `Transport`. `task_retries`: how many times
    one task may lose its worker before the run stops (a task that kills every worker it meets
    is a deterministic crash, not bad luck)."""

    def __init__(self, transport: Transport, workers: int, task_timeout: float,
                 task_retries: int, batch: int = 0, auto_batches: bool = False):
        self.transport, self.workers = transport, workers
        self.task_timeout, self.task_retries = task_timeout, task_retries
        self.batch, self.auto_batches = batch, auto_batches
        self.busy_s = 0.0  # worker seconds inside tasks (a diagnostic, never used in math)
        self.notices: list[str] = []

    def execute(self, tasks: list) -> list:
        """Every task's result, in task order. Tasks travel in batches (`batch_size`); a lost
        batch runs again whole, so the results are the same whatever the batch size."""
        k = batch_size(len(tasks), self.workers, self.batch, self.auto_batches)
        if k == 1:
            return self._execute(tasks)
        batches = [TaskBatch(tuple(tasks[i : i + k])) for i in range(0, len(tasks), k)]
        return [r for results in self._execute(batches) for r in results]

    def _execute(self, tasks: list) -> list:
        results: list = [None] * len(tasks)
        todo: deque[tuple[int, Any]] = deque(enumerate(tasks))
        failures = [0] * len(tasks)
        held: list[deque[_Held]] = [deque() for _ in range(self.workers)]
        since = [time.monotonic()] * self.workers  # when each slot's oldest task started
        remaining = len(tasks)
        while remaining:
            self._hand_out(todo, held, since)
            lost_now: set[int] = set()
            for event in self.transport.wait(self._wait_timeout(held, since)):
                if event.slot in lost_now:
                    continue  # from the worker replaced a moment ago
                if isinstance(event, Loss):
                    self._lose(event.slot, event.why, held, since, todo, failures, kill=False)
                    lost_now.add(event.slot)
                    continue
                q = held[event.slot]
                k = 0 if event.handle is None else next(
                    j for j, h in enumerate(q) if h.handle is event.handle)
                results[q[k].position] = event.result
                del q[k]
                since[event.slot] = time.monotonic()
                self.busy_s += event.busy_s
                remaining -= 1
            for slot in self._hung(held, since):
                self._lose(slot, f"no answer for {self.task_timeout:g} s", held, since, todo,
                           failures, kill=True)
        return results

    def _hand_out(self, todo, held, since) -> None:
        depth = pipeline_depth(len(todo), self.workers)
        for slot, q in enumerate(held):
            while todo and len(q) < depth:
                if not q:
                    since[slot] = time.monotonic()
                index, task = todo.popleft()
                q.append(_Held(index, task, self.transport.submit(slot, task)))

    def _wait_timeout(self, held, since) -> float | None:
        busy = [since[s] for s, q in enumerate(held) if q]
        if not self.task_timeout or not busy:
            return None
        return max(0.0, min(busy) + self.task_timeout - time.monotonic())

    def _hung(self, held, since) -> list[int]:
        if not self.task_timeout:
            return []
        now = time.monotonic()
        return [s for s, q in enumerate(held) if q and now - since[s] > self.task_timeout]

    def _lose(self, slot, why, held, since, todo, failures, kill: bool) -> None:
        """Replace the worker in `slot`; its tasks go back to the front of `todo`, each loss
        counted against its task; a task lost more than `task_retries` times stops the run."""
        lost, who = [(h.position, h.task) for h in held[slot]], self.transport.name(slot)
        for index, task in lost:
            failures[index] += 1
            if failures[index] > self.task_retries:
                raise WorkerError(f"{who} died {failures[index]} times on the same task "
                                  f"{task} ({why}); the environment fails deterministically")
        todo.extendleft(reversed(lost))
        held[slot].clear()
        self.transport.replace(slot, kill)
        since[slot] = time.monotonic()
        self.notices.append(f"{who} lost ({why}); restarted it and re-ran its {plural(len(lost), 'task')}")
