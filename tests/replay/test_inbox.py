"""The callbacks-to-worker queue: order, batches, the bound and what it drops."""

from __future__ import annotations

import threading

import pytest

from replay import ReplayError
from replay.inbox import Inbox


def test_takes_in_arrival_order_a_batch_at_a_time() -> None:
    inbox: Inbox[int] = Inbox(batch=4)
    for i in range(10):
        inbox.put(i)
    assert [inbox.take(), inbox.take(), inbox.take()] == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert inbox.take(wait=False) == [] and len(inbox) == 0 and inbox.dropped == 0


def test_a_full_inbox_drops_the_oldest_and_counts_them() -> None:
    inbox: Inbox[int] = Inbox(maxlen=3)
    for i in range(5):
        inbox.put(i)
    assert inbox.dropped == 2
    assert inbox.take() == [2, 3, 4]


def test_an_unbounded_inbox_keeps_everything() -> None:
    inbox: Inbox[int] = Inbox(batch=1000)
    for i in range(5000):
        inbox.put(i)
    taken = []
    while items := inbox.take(wait=False):
        taken += items
    assert taken == list(range(5000)) and inbox.dropped == 0


def test_every_item_from_many_threads_is_taken_or_counted_dropped() -> None:
    inbox: Inbox[tuple[int, int]] = Inbox(maxlen=500, batch=64, idle_s=0.001)
    producers, per = 4, 5000
    taken: list[tuple[int, int]] = []
    done = threading.Event()

    def consume() -> None:
        while not (done.is_set() and not len(inbox)):
            taken.extend(inbox.take())

    worker = threading.Thread(target=consume)
    worker.start()
    threads = [
        threading.Thread(target=lambda p=p: [inbox.put((p, i)) for i in range(per)])
        for p in range(producers)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    done.set()
    worker.join(timeout=10)
    assert len(taken) + inbox.dropped == producers * per
    for p in range(producers):  # each producer's items stay in its order
        mine = [i for q, i in taken if q == p]
        assert mine == sorted(mine)


@pytest.mark.parametrize("kwargs", [{"maxlen": 0}, {"batch": 0}])
def test_refuses_an_empty_bound_or_batch(kwargs: dict[str, int]) -> None:
    with pytest.raises(ReplayError, match="at least one"):
        Inbox(**kwargs)
