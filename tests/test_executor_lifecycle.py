"""The local pool's life: started early (its workers warm up before the first task), entered
again without a second pool, told to finish while the caller does its last work, then gone."""

from __future__ import annotations

import os

from dynbench.harness.executors import LocalExecutor


def test_start_spawns_every_worker_before_any_task_and_entering_again_keeps_them():
    executor = LocalExecutor(2).start()
    try:
        pool = executor._pool
        workers = list(pool._processes.values())
        assert len(workers) == 2 and all(w.is_alive() for w in workers)
        with executor:  # a started executor: no second pool
            assert executor._pool is pool
            assert pool.submit(os.getpid).result(timeout=60) in {w.pid for w in workers}
        assert executor._pool is None
        assert not any(w.is_alive() for w in workers)
    finally:
        executor.abort()


def test_finish_lets_the_workers_exit_and_leaving_waits_for_them():
    with LocalExecutor(1) as executor:
        workers = list(executor._pool._processes.values())
        executor.finish()
        executor.finish()  # twice is harmless
    assert [w.exitcode for w in workers] == [0]
    with executor:  # and it can be used again
        assert len(executor._pool._processes) == 1
