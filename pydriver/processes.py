"""Child processes die with their parent.

The driver starts LAMMPS (directly, or under the wheel's MPICH `mpirun`) and,
for sweeps, a pool of worker processes.  Each child asks the kernel to kill
it when its parent dies (Linux `prctl(PR_SET_PDEATHSIG, SIGKILL)`), so a
`kill -9` of the driver, or of one worker, leaves no LAMMPS or worker running.
`mpirun` (Hydra) takes its proxies and ranks down with it.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

_PR_SET_PDEATHSIG = 1
# libc is opened here, in the parent: a preexec_fn runs between fork and exec,
# where a dlopen in a process with threads (a Dask worker) could deadlock
_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def die_with_parent(parent_pid: int | None = None):
    """Call in a child (preexec_fn or pool initializer): SIGKILL when the
    parent dies.  If the parent is already gone, exit at once."""
    if _libc is None:
        return
    _libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)                  # the parent died before the prctl took effect


def worker_init(parent_pid: int):
    """ProcessPoolExecutor initializer for sweep workers."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the parent's to handle
