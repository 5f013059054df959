"""Batches whose arrays share one block of memory, and a pool that reuses the blocks no caller
still holds.

A remote step with ``copy=True`` must hand out fresh arrays, and a batch of 64 envs is several
hundred kilobytes: allocated array by array, each large one is a fresh ``mmap`` that the kernel
faults in page by page and takes back when it is freed, which costs as much as moving the reply
over the socket. Here a batch's arrays are views of one block, and a block returns to service
only when no view of it is alive (its reference count says so), so the arrays a caller keeps are
never written again and the batches stay as fresh as ``np.empty`` would make them.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import numpy.typing as npt

from crona.backend import Batch
from crona.spec import EnvSpec

#: Each array starts on a cache line.
_ALIGN = 64
#: References to a block that no batch holds: the pool's list, a local variable and
#: ``sys.getrefcount``'s argument.
_UNHELD = 3
#: Reference counts tell whether a block is held only on CPython; elsewhere every batch is new.
_REUSE = sys.implementation.name == "cpython"


class BatchLayout:
    """Where each array of a batch of ``spec`` lies in its block. The arrays that a reply writes
    only for envs that ended (final observations, metrics, final episode ids) come first, so one
    fill zeroes them; the others follow and every reply writes them whole."""

    def __init__(self, spec: EnvSpec) -> None:
        n = spec.num_envs
        zeroed: list[tuple[str, str, tuple[int, ...], np.dtype[Any]]] = [
            *(("final_observations", t.name, t.shape, t.dtype) for t in spec.observations),
            *(("metrics", m, (n,), np.dtype(np.float32)) for m in spec.metrics),
            ("", "final_episode_id", (n,), np.dtype(np.uint32)),
        ]
        written: list[tuple[str, str, tuple[int, ...], np.dtype[Any]]] = [
            *(("observations", t.name, t.shape, t.dtype) for t in spec.observations),
            ("", "reward", (n,), np.dtype(np.float32)),
            ("", "terminated", (n,), np.dtype(np.bool_)),
            ("", "truncated", (n,), np.dtype(np.bool_)),
            ("", "collided", (n, spec.num_agents), np.dtype(np.bool_)),
            ("", "episode_id", (n,), np.dtype(np.uint32)),
            *(("state", t.name, t.shape, t.dtype) for t in spec.state),
        ]
        self.num_envs = n
        #: ``(group, name, shape, dtype, byte offset)``; group "" is a top-level key.
        self.arrays: list[tuple[str, str, tuple[int, ...], np.dtype[Any], int]] = []
        offset = 0
        for i, (group, name, shape, dtype) in enumerate(zeroed + written):
            if i == len(zeroed):
                #: Bytes at the block's start that a fresh batch holds as zeros.
                self.zeroed_bytes = offset
            self.arrays.append((group, name, tuple(shape), dtype, offset))
            offset += -(-int(np.prod(shape, dtype=np.int64)) * dtype.itemsize // _ALIGN) * _ALIGN
        self.block_bytes = max(offset, 1)

    def new_block(self) -> npt.NDArray[np.uint8]:
        """A block whose zeroed part is zero (``np.zeros``: the kernel's zero pages)."""
        return np.zeros(self.block_bytes, np.uint8)

    def views(self, block: npt.NDArray[np.uint8]) -> Batch:
        """A batch of arrays that are views of ``block``."""
        batch: dict[str, Any] = {"observations": {}, "final_observations": {}, "metrics": {}, "state": {}}
        for group, name, shape, dtype, offset in self.arrays:
            arr = np.ndarray(shape, dtype, buffer=block, offset=offset)
            if group:
                batch[group][name] = arr
            else:
                batch[name] = arr
        batch["instruction"] = [()] * self.num_envs
        return batch  # type: ignore[return-value]


class BatchPool:
    """Fresh batches of one layout from a pool of ``keep`` blocks: a block comes back only when
    no array of the batch it held is alive, with the rows that batch's finals wrote
    (:meth:`ended`) zero again."""

    def __init__(self, layout: BatchLayout, keep: int = 4) -> None:
        self.layout = layout
        self.keep = keep
        self._blocks: list[npt.NDArray[np.uint8]] = []
        #: Per block: the env rows its batch's finals wrote.
        self._ended: list[list[npt.NDArray[np.intp]]] = []
        self._current = -1
        #: The pool's slot that a new block takes when every pooled block is held.
        self._oldest = 0
        #: Blocks allocated so far (the others were reused).
        self.allocated = 0

    def batch(self) -> Batch:
        """A batch as fresh as a new one: its finals are zero."""
        if _REUSE:
            for i in range(len(self._blocks)):  # not enumerate: its tuple would hold a reference
                block = self._blocks[i]
                if sys.getrefcount(block) == _UNHELD:
                    batch = self.layout.views(block)
                    self._zero_ended(block, batch, self._ended[i])
                    self._current, self._ended[i] = i, []
                    return batch
        block = self.layout.new_block()
        self.allocated += 1
        self._current = -1
        if _REUSE:
            # The pool keeps the newest blocks: one still held after ``keep`` newer batches is
            # left to its holder, so batches a caller keeps do not crowd out the pool.
            if len(self._blocks) < self.keep:
                self._blocks.append(block)
                self._ended.append([])
                self._current = len(self._blocks) - 1
            else:
                self._current = self._oldest
                self._blocks[self._oldest], self._ended[self._oldest] = block, []
                self._oldest = (self._oldest + 1) % self.keep
        return self.layout.views(block)

    def ended(self, envs: npt.NDArray[np.intp]) -> None:
        """The last batch's finals wrote rows ``envs``."""
        if self._current >= 0:
            self._ended[self._current].append(envs)

    def _zero_ended(self, block: npt.NDArray[np.uint8], batch: Batch, ended: list[npt.NDArray[np.intp]]) -> None:
        if not ended:
            return
        envs = np.concatenate(ended) if len(ended) > 1 else ended[0]
        if 4 * len(envs) > self.layout.num_envs:  # many rows: one fill is cheaper
            block[: self.layout.zeroed_bytes] = 0
            return
        for arr in batch["final_observations"].values():
            arr[envs] = 0
        for arr in batch["metrics"].values():
            arr[envs] = 0
        batch["final_episode_id"][envs] = 0
