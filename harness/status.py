"""How a run ends: one type for the adapter, the batch, the store's records and every summary.

A :class:`RunState` is a ``str``, so records, JSON and comparisons with plain strings (``"ok"``)
keep working; spell states through this type, never as literals, so a new state cannot be
forgotten by one of the places that counts them.
"""

from __future__ import annotations

from enum import Enum


class RunState(str, Enum):
    #: Planned, not yet submitted.
    PENDING = "pending"
    #: The store already had the key; the run's outcome is the stored record's status.
    SKIPPED = "skipped"
    #: Another batch holds the key's lock and is running it.
    BUSY = "busy"
    #: The method exited 0 and its output passed validation and was scored.
    OK = "ok"
    #: It could not start, exited non-zero, or its output could not be scored.
    FAILED = "failed"
    #: It ran past its time limit; its whole process tree was killed.
    TIMEOUT = "timeout"
    #: It exited 0 but its output fails validation (a wrong point count, NaNs, garbage).
    INVALID = "invalid"
    #: The harness lost the run (a worker died, a cluster task raised).
    ERROR = "error"
    #: The batch was interrupted before the run finished.
    CANCELLED = "cancelled"

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


#: What a method run ends in (``adapters/run.py``), and so what a record's ``status`` can be.
METHOD_STATES = (RunState.OK, RunState.FAILED, RunState.TIMEOUT, RunState.INVALID)
#: Every state a run of a batch can be in when the batch returns, in the order summaries list them.
ALL_STATES = tuple(RunState)
#: Final states that are a problem to report (a stored record can be one of the method's ones).
PROBLEM_STATES = (RunState.FAILED, RunState.TIMEOUT, RunState.INVALID, RunState.ERROR)
