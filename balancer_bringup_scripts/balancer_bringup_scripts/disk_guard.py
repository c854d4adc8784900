"""Stopping a recording cleanly before its disk is full, so the bag it leaves is complete.

An MCAP writer that hits ENOSPC leaves a file cut inside a chunk, with no summary and no
metadata.yaml (a bag only ``balancer-bag repair`` can read). :class:`DiskGuard` instead keeps a
reserve file beside the bag and watches the free space: when what is left outside the reserve
could not hold the writer's next chunk, it says so (:attr:`full`) and the recording stops; the
reserve is released before the bag is closed, so the summary and metadata.yaml always fit.
"""

from __future__ import annotations

import os
from pathlib import Path

CHUNK_BYTES = 2**20
"""rosbags' MCAP writer buffers messages into chunks of about 1 MiB, written at once."""
RESERVE_BYTES = 2**20
"""The reserve kept beside a bag being written (1 MiB): the summary, the metadata.yaml and the
last chunk's index need a few kB to a few hundred kB for a long run."""
CHECK_EVERY = 64
"""Free space is read every this many messages (a statvfs call; ~100 kB of messages at most)."""


class DiskGuard:
    """Watches the free space of the file system that holds ``folder`` while a bag is written."""

    def __init__(self, folder: Path, reserve_bytes: int = RESERVE_BYTES,
                 chunk_bytes: int = CHUNK_BYTES) -> None:
        self.folder = folder
        self.chunk_bytes = chunk_bytes
        self.reserve = folder.parent / f'.{folder.name}.reserve'
        self.full = ''
        """Why recording stopped ('' while there is room)."""
        self._count = 0
        try:
            with self.reserve.open('wb') as stream:
                stream.write(b'\0' * reserve_bytes)
                stream.flush()
                os.fsync(stream.fileno())
        except OSError as error:
            self.reserve.unlink(missing_ok=True)
            raise OSError(error.errno, f'cannot keep a {reserve_bytes // 1024} KiB reserve '
                          f'beside {folder}: {error.strerror}') from None

    def free_bytes(self) -> int:
        """Bytes an unprivileged writer may still use on the bag's file system."""
        stats = os.statvfs(self.folder.parent)
        return stats.f_bavail * stats.f_frsize

    def room(self) -> bool:
        """False (and :attr:`full` says why) once the next chunk might not fit; checked every
        :data:`CHECK_EVERY` calls."""
        if self.full:
            return False
        self._count += 1
        if self._count % CHECK_EVERY:
            return True
        free = self.free_bytes()
        needed = self.chunk_bytes + self.chunk_bytes // 8  # the pending chunk and its index
        if free < needed:
            self.full = (f'the disk holding the bag is full ({free // 1024} KiB free, '
                         f'{needed // 1024} KiB needed for the next chunk): recording stopped, '
                         f'the bag is complete up to there')
        return not self.full

    def release(self) -> None:
        """Delete the reserve: the bag's closing records go into its space."""
        self.reserve.unlink(missing_ok=True)
