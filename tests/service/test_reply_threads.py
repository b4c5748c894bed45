"""The reply threads of the optimiser service (pure logic: channels are stand-ins)."""

import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass

from graspbo_optimizer.service import _Done, _Reply, _ReplyThreads


@dataclass
class Payload:
    data: bytes

    def to_bytes(self) -> bytes:
        return self.data


@dataclass
class Sample:
    payload: Payload


@dataclass
class Reply:
    ok: Sample | None = None
    err: Sample | None = None


def channel(replies: list[Reply], release: threading.Event | None = None) -> Iterator[Reply]:
    if release is not None:
        release.wait(10)
    yield from replies


def test_a_query_that_hangs_does_not_hold_up_the_next() -> None:
    events: queue.SimpleQueue = queue.SimpleQueue()
    threads = _ReplyThreads(events)
    release = threading.Event()
    threads.follow(channel([], release), 1, 0, "w")  # a frozen worker's old query
    threads.follow(channel([Reply(ok=Sample(Payload(b"r2")))]), 2, 0, "w")
    assert events.get(timeout=5) == _Reply(2, 0, "w", True, b"r2")
    assert events.get(timeout=5) == _Done(2, 0, "w")
    assert events.empty()
    release.set()
    assert events.get(timeout=5) == _Done(1, 0, "w")
    threads.close()


def test_error_replies_and_reuse_of_idle_threads() -> None:
    events: queue.SimpleQueue = queue.SimpleQueue()
    threads = _ReplyThreads(events)
    for trial in range(5):
        threads.follow(channel([Reply(err=Sample(Payload(b"bad")))]), trial, 1, "w")
        assert events.get(timeout=5) == _Reply(trial, 1, "w", False, b"bad")
        assert events.get(timeout=5) == _Done(trial, 1, "w")
    assert threads._threads == 1  # sequential queries reuse the thread that is idle again
    threads.close()


def test_a_channel_that_breaks_still_ends_the_query() -> None:
    def broken() -> Iterator[Reply]:
        raise RuntimeError("session closed")
        yield  # pragma: no cover

    events: queue.SimpleQueue = queue.SimpleQueue()
    threads = _ReplyThreads(events)
    threads.follow(broken(), 7, 0, "w")
    assert events.get(timeout=5) == _Done(7, 0, "w")
    threads.close()
