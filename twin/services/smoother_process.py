"""The twin service's fixed-lag smoother in a process of its own.

The smoother (``twin.estimate.smoother``) takes about a third of the estimator's time per
sample, in matrix products that the GIL would run one after the other with the filter's;
in its own process it runs on another core and the worker only copies each step record
out. A record goes over in two parts: its arrays into a slot of a ring in shared memory,
its slot number and scalars down a pipe. The smoothed estimates come back up a second
pipe and are handed out by the next ``push``.

Live, nothing here blocks the worker: with the ring full (the smoother process behind or
stalled) a record is dropped, its surface samples counted (``dropped``: estimates that
will not come); the smoother sees the step gap and starts its buffer over, as after a
re-initialization. A producer that can wait (an offline run) sets ``wait_when_full_s``:
a full ring then holds it back until a slot is free, so what it gets does not depend on
how busy the machine is; only a process stalled for that long costs a drop.

A smoother process that dies (seen as a broken pipe) is started again
on the next push and counted (``restarts``); the estimates of what it held are lost and
counted (``lost``: surface samples handed to it and not answered). ``flush`` waits for
the process to smooth everything it holds.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import time
from collections.abc import Iterable
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np

from twin.errors import TwinError
from twin.estimate.output import GridStep
from twin.estimate.smoother import FixedLagSmoother, SmoothedEstimate

SLOTS = 1024  # step records in flight: 0.5 s of a 20x replay's grid steps
BATCH = 16  # records announced at a time
BATCH_S = 0.02  # and at least this often, estimates taken back as often
START_TIMEOUT_S = 60.0
FLUSH_TIMEOUT_S = 60.0


class SmootherProcessError(TwinError):
    """The smoother process could not be started or did not answer."""


def _layout(n: int) -> list[tuple[str, tuple[int, ...]]]:
    """The arrays of a record in a slot, in order, with their shapes."""
    return [
        ("x_prior", (n,)),
        ("p_prior", (n, n)),
        ("f", (n, n)),
        ("x_post", (n,)),
        ("p_post", (n, n)),
        ("tob_grad", (n,)),
    ]


def _slot_size(n: int) -> int:
    """Float64 values in a slot."""
    return sum(int(np.prod(shape)) for _, shape in _layout(n))


def _ring(buf: Any, n: int, slots: int) -> np.ndarray:
    return np.ndarray((slots, _slot_size(n)), dtype=np.float64, buffer=buf)


def _slot_views(buf: Any, n: int, slots: int) -> list[dict[str, np.ndarray]]:
    ring = _ring(buf, n, slots)
    views = []
    for i in range(slots):
        at, slot = 0, {}
        for name, shape in _layout(n):
            count = int(np.prod(shape))
            slot[name] = ring[i, at : at + count].reshape(shape)
            at += count
        views.append(slot)
    return views


def _serve(
    shm_name: str, n: int, slots: int, cmd: Connection, out: Connection, consumed: Any
) -> None:
    """The smoother process: records in, smoothed estimates out, until told to stop;
    ``consumed`` (a shared ``RawValue``) counts the records taken out of the ring."""
    shm = SharedMemory(shm_name)
    try:
        views = _slot_views(shm.buf, n, slots)
        np.add.reduce(_ring(shm.buf, n, slots), axis=None)  # map the whole ring in now
        smoother: FixedLagSmoother | None = None
        reported = 0  # the smoother's resets already sent
        out.send(("ready",))
        while True:
            try:
                msg = pickle.loads(cmd.recv_bytes())
            except EOFError:  # the service is gone
                return
            kind = msg[0]
            if kind == "recs":
                done: list[SmoothedEstimate] = []
                for slot, k, tob_nm, mode, surface_t_ns, bit_var in msg[1]:
                    v = views[slot]
                    rec = GridStep(
                        k,
                        v["x_prior"].copy(),
                        v["p_prior"].copy(),
                        v["f"].copy(),
                        v["x_post"].copy(),
                        v["p_post"].copy(),
                        tob_nm,
                        v["tob_grad"].copy(),
                        mode,
                        surface_t_ns,
                        bit_var,
                    )
                    consumed.value += 1  # the slot is free again
                    if smoother is not None:
                        done += smoother.push((rec,))
                if done and smoother is not None:
                    out.send(("est", done, smoother.resets - reported))
                    reported = smoother.resets
            elif kind == "reset":
                smoother, reported = FixedLagSmoother(msg[1], msg[2]), 0
            elif kind == "flush":
                done = smoother.flush() if smoother is not None else []
                resets = smoother.resets - reported if smoother is not None else 0
                reported += resets
                out.send(("est", done, resets))
                out.send(("flushed", msg[1]))
            else:  # stop
                return
    finally:
        del views
        shm.close()


class SmootherProcess:
    """A ``FixedLagSmoother`` (``push``/``flush``, ``lag``) served by a child process.

    ``start(n)`` starts the process for records of ``n`` states; ``new_chain(lag,
    bit_index)`` starts a new smoother (a new chain of records) and returns this object,
    so it serves as the estimator's smoother factory."""

    def __init__(self, slots: int = SLOTS, wait_when_full_s: float = 0.0) -> None:
        self.slots = slots
        self.wait_when_full_s = wait_when_full_s
        self.lag = 1
        self.bit_index = 0
        self.dropped = 0
        self.restarts = 0
        self.lost = 0
        self.resets = 0  # the served smoother's (``FixedLagSmoother.resets``)
        self._ctx = mp.get_context("spawn")  # the service's Zenoh threads must not fork
        self._n = 0
        self._shm: SharedMemory | None = None
        self._proc: Any = None
        self._cmd: Connection | None = None
        self._out: Connection | None = None
        self._consumed: Any = None
        self._written = 0  # records put in the ring
        self._handed = self._returned = 0  # surface samples in records, estimates back
        self._dead = False
        self._flushes = 0
        self._ring = np.empty((0, 0))
        self._names: list[str] = []  # the record's arrays in the order of a slot
        self._pending: list[tuple[Any, ...]] = []  # records in the ring, not yet announced
        self._sent_at = self._polled_at = 0.0

    # ------------------------------------------------------------ the smoother's face

    def new_chain(self, lag_steps: int, bit_index: int) -> SmootherProcess:
        self.lag, self.bit_index = max(1, int(lag_steps)), bit_index
        if self._proc is not None:
            self._send(("reset", self.lag, self.bit_index))
        return self

    def start(self, n: int) -> None:
        """Start the process (again when it died, or for another state size)."""
        if self._proc is not None and self._n == n and not self._dead:
            return
        if self._dead:
            self.restarts += 1
            self.lost += self._handed - self._returned
        self._start(n)

    def push(self, records: Iterable[GridStep]) -> list[SmoothedEstimate]:
        got: list[SmoothedEstimate] = []
        for r in records:
            if len(r.x_post) != self._n or self._dead:
                self.start(len(r.x_post))
            if self._full() and not self._wait_for_slot(got):
                self.dropped += len(r.surface_t_ns)
                continue
            slot = self._written % self.slots
            np.concatenate([getattr(r, name).ravel() for name in self._names], out=self._ring[slot])
            self._pending.append(
                (slot, r.k, r.tob_nm, r.mode, r.surface_t_ns, r.bit_var_unresolved)
            )
            self._written += 1
            self._handed += len(r.surface_t_ns)
        # records go over in batches, estimates come back in batches: a few pipe
        # operations a grid step would cost the worker more than the copies
        now = time.monotonic()
        if len(self._pending) >= BATCH or (self._pending and now - self._sent_at >= BATCH_S):
            self._send_pending(now)
        if now - self._polled_at < BATCH_S:
            return got
        self._polled_at = now
        return got + self._received()

    def _full(self) -> bool:
        return bool(self._written - self._consumed.value >= self.slots)

    def _wait_for_slot(self, got: list[SmoothedEstimate]) -> bool:
        """Wait up to ``wait_when_full_s`` for a free slot, taking the estimates that come
        back meanwhile (the process must not block on a full pipe); False: none came."""
        if self.wait_when_full_s <= 0:
            return False
        if self._pending:  # the process can free only the slots it was told of
            self._send_pending(time.monotonic())
        deadline = time.monotonic() + self.wait_when_full_s
        while self._full():
            if self._dead or not self._proc.is_alive() or time.monotonic() > deadline:
                return False
            if (msg := self._recv(timeout_s=0.001)) is not None:
                self._take(msg, got)
        return True

    def collect(self) -> list[SmoothedEstimate]:
        """Hand over the records not yet announced and take back what is smoothed (a
        caller with no new records, so that the last estimates do not wait for more)."""
        if self._pending:
            self._send_pending(time.monotonic())
        return self._received()

    def _send_pending(self, now: float) -> bool:
        batch, self._pending, self._sent_at = self._pending, [], now
        return self._send(("recs", batch))

    def flush(self) -> list[SmoothedEstimate]:
        """Everything the process holds, smoothed (end of the data)."""
        if self._proc is None:
            return []
        self._flushes += 1
        token = self._flushes
        got = self._received()
        if self._pending:
            self._send_pending(time.monotonic())
        if not self._send(("flush", token)):
            return got
        deadline = time.monotonic() + FLUSH_TIMEOUT_S
        while time.monotonic() < deadline:
            msg = self._recv(timeout_s=max(deadline - time.monotonic(), 0.0))
            if msg is None:
                break
            self._take(msg, got)
            if msg[0] == "flushed" and msg[1] == token:
                return got
        raise SmootherProcessError(f"the smoother process did not flush in {FLUSH_TIMEOUT_S} s")

    def close(self) -> None:
        """Stop the process and free the shared memory."""
        self._stop_process()
        self._free_ring()

    def _free_ring(self) -> None:
        if self._shm is not None:
            self._ring = np.empty((0, 0))
            self._shm.close()
            self._shm.unlink()
            self._shm = None

    # ------------------------------------------------------------ the process

    def _start(self, n: int) -> None:
        """(Re)start the process, with a ring laid out for records of ``n`` states."""
        self._stop_process()
        if n != self._n or self._shm is None:
            self._free_ring()
            self._shm = SharedMemory(create=True, size=_slot_size(n) * 8 * self.slots)
            self._ring = _ring(self._shm.buf, n, self.slots)
            self._ring[:] = 0.0  # resident from the start: no page faults on the hot path
            self._names = [name for name, _ in _layout(n)]
            self._n = n
        cmd_child, self._cmd = self._ctx.Pipe(duplex=False)
        self._out, out_child = self._ctx.Pipe(duplex=False)
        self._consumed = self._ctx.RawValue("q", 0)
        self._written = self._handed = self._returned = 0
        self._pending = []
        self._dead = False
        self._proc = self._ctx.Process(
            target=_serve,
            args=(self._shm.name, n, self.slots, cmd_child, out_child, self._consumed),
            name="twin-smoother",
            daemon=True,
        )
        self._proc.start()
        cmd_child.close()
        out_child.close()
        msg = self._recv(timeout_s=START_TIMEOUT_S)
        if msg is None or msg[0] != "ready":
            self._stop_process()
            raise SmootherProcessError(f"the smoother process did not start in {START_TIMEOUT_S} s")
        self._send(("reset", self.lag, self.bit_index))

    def _send(self, msg: tuple[Any, ...]) -> bool:
        try:
            # plain pickle: multiprocessing's own pickler is built anew for every message
            self._cmd.send_bytes(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))  # type: ignore[union-attr]
        except OSError:  # the process is gone (broken pipe): the next push starts it again
            self._dead = True
            return False
        return True

    def _recv(self, timeout_s: float) -> tuple[Any, ...] | None:
        try:
            if self._out is not None and self._out.poll(timeout_s):
                return self._out.recv()  # type: ignore[no-any-return]
        except (EOFError, OSError):  # the process is gone
            self._dead = True
        return None

    def _received(self) -> list[SmoothedEstimate]:
        got: list[SmoothedEstimate] = []
        while (msg := self._recv(0.0)) is not None:
            self._take(msg, got)
        return got

    def _take(self, msg: tuple[Any, ...], got: list[SmoothedEstimate]) -> None:
        """Estimates in a message from the process join ``got`` and are counted."""
        if msg[0] == "est":
            got += msg[1]
            self._returned += len(msg[1])
            self.resets += msg[2]

    def _stop_process(self) -> None:
        proc = self._proc
        if proc is None:
            return
        self._send(("stop",))
        proc.join(timeout=5.0)
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=5.0)
        for conn in (self._cmd, self._out):
            if conn is not None:
                conn.close()
        self._proc = self._cmd = self._out = None
