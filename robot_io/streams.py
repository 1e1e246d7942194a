"""Latest-wins observation streams.

Every consumer gets its own bounded queue that drops the oldest item when full, so a slow
consumer (a browser on a bad link, a heavy perception worker) never builds a backlog and
never slows the producer: it simply sees the newest data when it gets round to it.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class LatestQueue(Generic[T]):
    """A thread-safe bounded queue; ``put`` never blocks and drops the oldest item when full."""

    def __init__(self, maxsize: int = 1) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self._items: deque[T] = deque(maxlen=maxsize)
        self._cond = threading.Condition()
        self._closed = False
        self.dropped = 0

    def put(self, item: T) -> None:
        with self._cond:
            if self._closed:
                return
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(item)
            self._cond.notify()

    def get(self, timeout_s: float | None = None) -> T | None:
        """The oldest queued item, waiting up to ``timeout_s``; None on timeout or close."""
        with self._cond:
            if not self._items and not self._closed:
                self._cond.wait(timeout_s)
            return self._items.popleft() if self._items else None

    def get_latest(self, timeout_s: float | None = None) -> T | None:
        """The newest item, discarding older ones (what a UI wants)."""
        with self._cond:
            if not self._items and not self._closed:
                self._cond.wait(timeout_s)
            if not self._items:
                return None
            item = self._items.pop()
            self.dropped += len(self._items)
            self._items.clear()
            return item

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


class Hub(Generic[T]):
    """Fan-out of one stream to many latest-wins subscribers."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subscribers: list[tuple[LatestQueue[T], Callable[[T], bool]]] = []

    def subscribe(self, *, maxsize: int = 4, accept: Callable[[T], bool] | None = None) -> LatestQueue[T]:
        """A new queue that receives every item ``accept`` returns True for (all by default)."""
        queue: LatestQueue[T] = LatestQueue(maxsize)
        with self._lock:
            self._subscribers.append((queue, accept or (lambda _item: True)))
        return queue

    def unsubscribe(self, queue: LatestQueue[T]) -> None:
        queue.close()
        with self._lock:
            self._subscribers = [(q, a) for q, a in self._subscribers if q is not queue]

    def publish(self, item: T) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for queue, accept in subscribers:
            if accept(item):
                queue.put(item)

    def close(self) -> None:
        with self._lock:
            subscribers, self._subscribers = self._subscribers, []
        for queue, _ in subscribers:
            queue.close()
