"""FIFO locks for simulated threads: the interpreter lock and the executor's wait mutex."""

from __future__ import annotations

from collections import deque

import simpy


class FifoLock:
    """A mutex handed to waiters in arrival order."""

    def __init__(self, env: simpy.Environment):
        self.env = env
        self.holder = None
        self.waiters: deque = deque()

    def acquire(self, owner) -> simpy.Event:
        ev = self.env.event()
        if self.holder is None:
            self.holder = owner
            ev.succeed()
        else:
            self.waiters.append((owner, ev))
        return ev

    def try_acquire(self, owner) -> bool:
        """Take the lock now if it is free (an uncontended acquire costs no simulated step)."""
        if self.holder is None and not self.waiters:
            self.holder = owner
            return True
        return False

    def release(self) -> None:
        if self.waiters:
            owner, ev = self.waiters.popleft()
            if hasattr(owner, "waker"):  # a simulated thread: the releaser wakes it, placed as it arrives
                owner.waker = self.holder
                owner.wake_core = None
            self.holder = owner
            ev.succeed()
        else:
            self.holder = None

    @property
    def contended(self) -> bool:
        return bool(self.waiters)
