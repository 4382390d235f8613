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
    pytest.importorskip("distributed")
    from scenarios.executors import local_cluster

    with local_cluster(2) as cluster:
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


def _fail(x):
    raise ValueError(f"bad task {x}")


def test_workers_serve_several_calls_and_submit():
    from scenarios.executors import Workers

    # a preload that cannot be imported is left to the calls (none needs it here)
    with Workers(ExecutorConfig(workers=2), preload=("json", "no_such_module_xyz")) as w:
        assert w.elsewhere
        assert w.map(math.factorial, TASKS) == EXPECTED
        assert run_tasks(math.factorial, TASKS[:5], executor=ExecutorConfig(workers=2),
                         workers=w) == EXPECTED[:5]
        assert w.submit(math.factorial, 6).result() == 720
        with pytest.raises(ValueError, match="bad task 3"):
            w.submit(_fail, 3).result()


def test_one_worker_runs_submitted_calls_here():
    from scenarios.executors import Workers

    with Workers(ExecutorConfig(workers=1)) as w:
        assert not w.elsewhere
        assert w.map(math.factorial, TASKS) == EXPECTED
        assert w.submit(math.factorial, 5).result() == 120
        with pytest.raises(ValueError, match="bad task 4"):
            w.submit(_fail, 4).result()


def test_dask_workers_preload_and_submit():
    distributed = pytest.importorskip("distributed")
    from scenarios.executors import Workers

    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        cfg = ExecutorConfig(scheduler=cluster.scheduler_address)
        with Workers(cfg, preload=("json",)) as w:
            assert w.elsewhere
            assert w.map(math.factorial, TASKS) == EXPECTED
            assert w.submit(math.factorial, 4).result() == 24
