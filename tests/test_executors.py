import math

import pytest

from scenarios.executors import ExecutorConfig, SchedulerUnreachable, run_tasks

TASKS = list(range(12))
EXPECTED = [math.factorial(n) for n in TASKS]


def test_serial_and_pool_agree_and_keep_task_order():
    seen = []
    serial = run_tasks(math.factorial, TASKS, executor=ExecutorConfig(workers=1))
    pooled = run_tasks(
        math.factorial, TASKS, executor=ExecutorConfig(workers=2),
        on_result=lambda i, r: seen.append(i),
    )
    assert serial == pooled == EXPECTED
    assert sorted(seen) == TASKS


def test_dask_local_cluster_agrees():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        out = run_tasks(
            math.factorial, TASKS, executor=ExecutorConfig(scheduler=cluster.scheduler_address)
        )
    assert out == EXPECTED


def test_unreachable_scheduler_is_a_clear_error():
    pytest.importorskip("distributed")
    cfg = ExecutorConfig(scheduler="tcp://127.0.0.1:9", connect_timeout_s=1.0)
    with pytest.raises(SchedulerUnreachable, match=r"--scheduler tcp://127\.0\.0\.1:9"):
        run_tasks(math.factorial, TASKS, executor=cfg)


def test_bad_worker_count():
    with pytest.raises(ValueError, match="--workers"):
        ExecutorConfig(workers=0)
