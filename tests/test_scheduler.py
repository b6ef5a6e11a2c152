"""The shared scheduler's bookkeeping, over an in-memory transport that answers on demand.

The real transports (worker processes, Ray actors) are tested with real deaths and hangs in
test_robustness.py and test_ray.py; this checks the algorithm they share with hand-made
event sequences: pipelining depth, results by task index, requeueing first, the retry limit.
"""

import pytest

from escli.backends.scheduler import PIPELINE, Answer, Loss, Scheduler
from escli.errors import WorkerError


class Scripted:
    """Slot s answers its oldest task with task * 10, except where `script` says a wait
    loses a slot instead."""

    def __init__(self, workers, script=()):
        self.held = {s: [] for s in range(workers)}
        self.script, self.sent, self.replaced = list(script), [], []

    def submit(self, slot, task):
        self.held[slot].append(task)
        self.sent.append((slot, task))
        return None

    def wait(self, timeout):
        if self.script:
            slot = self.script.pop(0)
            self.held[slot] = []
            return [Loss(slot, "killed")]
        slot = next(s for s, q in self.held.items() if q)
        return [Answer(slot, None, self.held[slot].pop(0) * 10, 0.5)]

    def replace(self, slot, kill):
        self.replaced.append(slot)

    def name(self, slot):
        return f"worker {slot}"


def test_results_by_index_with_pipelining():
    t = Scripted(2)
    s = Scheduler(t, 2, task_timeout=0, task_retries=2)
    assert s.execute(list(range(7))) == [0, 10, 20, 30, 40, 50, 60]
    assert t.sent[: 2 * PIPELINE] == [(0, 0), (0, 1), (1, 2), (1, 3)]  # two each, in order
    assert s.busy_s == 3.5 and not s.notices


def test_a_lost_slot_has_its_tasks_run_again_first():
    t = Scripted(2, script=[0])  # slot 0 dies holding tasks 0 and 1
    s = Scheduler(t, 2, task_timeout=0, task_retries=2)
    assert s.execute(list(range(5))) == [0, 10, 20, 30, 40]
    assert t.replaced == [0] and s.notices == [
        "worker 0 lost (killed); restarted it and re-ran its 2 tasks"]
    assert t.sent[4:6] == [(0, 0), (0, 1)]  # re-sent before task 4


def test_a_task_that_keeps_killing_workers_stops_the_run():
    t = Scripted(1, script=[0, 0, 0])
    with pytest.raises(WorkerError, match="worker 0 died 3 times on the same task 0"):
        Scheduler(t, 1, task_timeout=0, task_retries=2).execute([0, 1])


def test_batches_give_the_same_results_and_fewer_messages():
    from escli.backends.scheduler import TaskBatch, batch_size

    class Batched(Scripted):
        def wait(self, timeout):
            if self.script:
                return super().wait(timeout)
            slot = next(s for s, q in self.held.items() if q)
            batch = self.held[slot].pop(0)
            assert isinstance(batch, TaskBatch)
            return [Answer(slot, None, [t * 10 for t in batch.tasks], 0.5)]

    t = Batched(2, script=[1])  # slot 1 dies holding its first batches: they run again whole
    s = Scheduler(t, 2, task_timeout=0, task_retries=2, batch=3)
    assert s.execute(list(range(10))) == [10 * i for i in range(10)]
    sent = [task.tasks for _, task in t.sent]
    assert sent[:4] == [(0, 1, 2), (3, 4, 5), (6, 7, 8), (9,)]
    assert len(sent) == 4 + 2  # the two batches slot 1 held, sent again
    assert batch_size(40, 2, 0, auto_batches=True) == 5 and batch_size(40, 2, 0, False) == 1
    assert batch_size(5, 8, 0, auto_batches=True) == 1 and batch_size(40, 2, 7, False) == 7


def test_pipeline_depth_drops_to_one_for_the_last_tasks():
    from escli.backends.scheduler import PIPELINE, pipeline_depth

    assert pipeline_depth(10, 2) == PIPELINE and pipeline_depth(3, 2) == PIPELINE
    assert pipeline_depth(2, 2) == 1 and pipeline_depth(1, 2) == 1 and pipeline_depth(0, 4) == 1
