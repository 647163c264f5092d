"""Studies past one machine (issue #17): simulate_many in chunks on a real Dask LocalCluster
(processes, 2 workers of one thread) and on concurrent.futures executors, equal bit for bit
to the threaded run; a worker killed mid-run; lazy sweeps (grids, seeded draws) with bounded
memory for 10^5 metrics-only cases; results as xarray, netCDF and Parquet; ``tmrac sweep``.
"""

import concurrent.futures
import itertools
import multiprocessing
import os
import signal
import threading
import time

import numpy as np
import pytest
from cli_runner import cli

import tmrac
from tmrac import InvalidParameterError, SimulationError
from tmrac.distributed import DRAW_BLOCK, Cases

distributed = pytest.importorskip("distributed")
xr = pytest.importorskip("xarray")
psutil = pytest.importorskip("psutil")

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIGS = os.path.join(HERE, "..", "examples", "configs")
REF = tmrac.ReferenceModel([[-5.0]], [2.0])


def ctrl(gamma_i=9.0, tube=(-1.0, 1.0)):
    return tmrac.StateFeedbackTMRAC(REF, dt=1e-3, tube=tube, gamma_i=gamma_i, gamma_p=0.6, Q=5.0)


def plant(a=1.0, b=0.5):
    return tmrac.LinearPlant([[a]], [b])


def assert_same(a, b):
    """Two BatchResults equal bit for bit: metrics, every signal, the grid."""
    np.testing.assert_array_equal(a.t, b.t)
    assert a.dt == b.dt
    for k in ("effort", "peak_abs_u", "final_abs_e", "rms_e"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert sorted(a.signals) == sorted(b.signals)
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k], b.signals[k], err_msg=k)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


# --- simulate_many(executor=...) --------------------------------------------------------------


def explicit_cases(n=23, seed=3):
    rng = np.random.default_rng(seed)
    plants = [plant(a, b) for a, b in zip(rng.uniform(0.5, 1.5, n), rng.uniform(0.3, 0.8, n))]
    ctrls = [ctrl(gamma_i=2.0 + k) for k in range(n)]
    return plants, ctrls


def test_simulate_many_on_dask_equals_the_threaded_run_bit_for_bit(client):
    plants, ctrls = explicit_cases()
    steps = 400
    R = np.stack([np.full(steps, 3.0 - 0.1 * k) for k in range(len(plants))])  # per case
    kw = dict(t_final=steps * 1e-3, d=lambda t: 0.1 * np.sin(t), signals=("u", "e", "theta"))
    local = tmrac.simulate_many(plants, ctrls, R, n_threads=2, **kw)
    again = [c.get_state() for c in ctrls]
    for chunk in (1, 7, 100):
        remote = tmrac.simulate_many(plants, ctrls, R, executor=client, chunk_size=chunk, **kw)
        assert_same(remote, local)
    assert remote.params == {}
    # The cluster ran copies: the caller's controllers are as the local run left them.
    for c, s in zip(ctrls, again):
        np.testing.assert_array_equal(c.get_state()["theta_i"], s["theta_i"])
    # One controller for every plant: sent once per chunk, cloned on the worker.
    one = tmrac.simulate_many(plants, ctrl(), 3.0, 0.3, signals=("u",))
    assert_same(tmrac.simulate_many(plants, ctrl(), 3.0, 0.3, signals=("u",), executor=client), one)


def test_simulate_many_mimo_and_output_feedback_on_dask(client):
    A = np.array([[0.0, 1.0], [1.0, -0.2]])
    B = np.array([[1.0, 0.0], [0.0, 1.0]])
    ref2 = tmrac.ReferenceModel(A=np.array([[-4.0, 0.0], [0.0, -3.0]]), B=2.0 * B)
    mimo = [
        tmrac.StateFeedbackTMRAC(ref2, dt=1e-3, tube=(-0.5, 0.5), gamma_i=g, Q=np.eye(2), B=B)
        for g in (5.0, 10.0, 15.0)
    ]
    plants = [tmrac.LinearPlant(A=A, B=B * s) for s in (0.6, 0.8, 1.0)]
    rs = [[1.0, -1.0], [0.5, 0.2], [0.0, 1.0]]  # one (m,) reference per case
    local = tmrac.simulate_many(plants, mimo, rs, 0.3, signals=("u", "theta"))
    assert_same(
        tmrac.simulate_many(
            plants, mimo, rs, 0.3, signals=("u", "theta"), executor=client, chunk_size=2
        ),
        local,
    )
    # Output feedback, one plant for all, a band per case (rows split across the chunks).
    of_ref = tmrac.ReferenceModel.from_transfer_function([1.0], [1.0, 1.0])
    of_plant = tmrac.LinearPlant.from_transfer_function([1.0, 3.0], [1.0, 3.0, -10.0])
    ofs = [
        tmrac.OutputFeedbackTMRAC(
            of_ref, order=2, lam=[1.0, 2.0], dt=1e-3, tube=(-1, 1), gamma_i=g, gamma_p=0.5
        )
        for g in (2.0, 5.0, 8.0)
    ]
    lo = np.stack([np.full(500, -a) for a in (0.5, 1.0, 2.0)])
    kw = dict(tube=(lo, 1.0), signals=("y", "uc"))
    local = tmrac.simulate_many(of_plant, ofs, -2.0, 0.5, n_threads=2, **kw)
    assert_same(
        tmrac.simulate_many(of_plant, ofs, -2.0, 0.5, executor=client, chunk_size=2, **kw), local
    )


def test_concurrent_futures_executors_give_the_same_numbers(client):
    plants, ctrls = explicit_cases(9)
    local = tmrac.simulate_many(plants, ctrls, 3.0, 0.3, signals=("u",))
    ramp = lambda t: 3.0 + 0.0 * t  # noqa: E731 - a lambda does not pickle
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        remote = tmrac.simulate_many(
            plants, ctrls, 3.0, 0.3, signals=("u",), executor=pool, chunk_size=4
        )
        assert_same(remote, local)
    # Dask's concurrent.futures face of the cluster: the generic path, over processes.
    grid = {"a": [0.5, 1.0], "gamma_i": [3.0, 9.0]}
    with client.get_executor() as pool:
        assert_same(
            tmrac.sweep(plant, ctrl, ramp, 0.3, grid=grid, executor=pool, chunk_size=3),
            tmrac.sweep(plant, ctrl, ramp, 0.3, grid=grid),
        )
    spawn = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=spawn) as pool:
        # Plain pickle: the lambda r is sampled here, as simulate_many would, once.
        remote = tmrac.simulate_many(
            plants, ctrls, ramp, 0.3, signals=("u",), executor=pool, chunk_size=4
        )
        assert_same(remote, local)


def test_one_controller_on_a_thread_executor_runs_as_copies():
    """Chunks on threads share the caller's objects: one controller for all the plants is
    cloned per chunk, else two chunks step it at once ("in use by another thread")."""
    plants = [plant(a) for a in np.linspace(0.5, 1.5, 12)]
    one = ctrl()
    local = tmrac.simulate_many(plants, ctrl(), 3.0, 0.5)
    for _ in range(5):
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            remote = tmrac.simulate_many(plants, one, 3.0, 0.5, executor=pool, chunk_size=1)
        assert_same(remote, local)
    assert one.u == 0.0 and np.all(one.theta_i_state == 0.0)  # the caller's: never stepped


def test_an_error_names_its_case_in_the_whole_run(client):
    plants, ctrls = explicit_cases()
    R = np.full((len(plants), 300), 3.0)
    R[13] = 30.0  # only case 13 leaves |u| <= 20
    with pytest.raises(SimulationError) as local:
        tmrac.simulate_many(plants, ctrls, R, 0.3, max_abs=20.0, n_threads=2)
    with pytest.raises(SimulationError) as remote:
        tmrac.simulate_many(plants, ctrls, R, 0.3, max_abs=20.0, executor=client, chunk_size=5)
    assert "case 13" in str(local.value)
    assert str(remote.value) == str(local.value)
    with pytest.raises(InvalidParameterError, match="plants: case 17 has order 2"):
        bad = list(plants)
        bad[17] = tmrac.LinearPlant(np.eye(2), [1.0, 1.0])
        tmrac.simulate_many(bad, ctrls, 3.0, 0.3, executor=client, chunk_size=5)
    with pytest.raises(InvalidParameterError, match="cases 2 and 9 share one controller"):
        tmrac.simulate_many(plants[:10], ctrls[:9] + [ctrls[2]], 3.0, 0.3, executor=client)
    with pytest.raises(InvalidParameterError, match="23 rows"):
        tmrac.simulate_many(plants, ctrls, R[:20], 0.3, executor=client)
    with pytest.raises(InvalidParameterError, match="executor"):
        tmrac.simulate_many(plants, ctrls, 3.0, 0.3, executor=object())
    # A sweep's error names the case and its parameters, the same with and without Dask.
    grid = {"b": [0.5] * 13 + [0.1] + [0.5] * 6}  # case 13 needs |u| > 10
    msgs = []
    for ex in (None, client):
        with pytest.raises(SimulationError) as err:
            tmrac.sweep(plant, ctrl(), 3.0, 0.5, grid=grid, max_abs=10.0, executor=ex, chunk_size=4)
        msgs.append(str(err.value))
    assert msgs[0] == msgs[1] and "(case 13)" in msgs[0] and "b=0.1" in msgs[0], msgs


def _rerun_chunks(dask_scheduler):
    """On the scheduler: tmrac chunks sent to a worker more than once."""
    runs = {}
    for entry in getattr(dask_scheduler, "transition_log", ()):
        key, finish = str(entry[0]), entry[2]
        if key.startswith("tmrac-chunk") and finish == "processing":
            runs[key] = runs.get(key, 0) + 1
    return {k: v for k, v in runs.items() if v > 1}


def test_a_worker_killed_mid_run_leaves_the_result_unchanged(client):
    kw = dict(draws={"a": ("uniform", 0.5, 1.5)}, n_draws=2400, seed=11, t_final=0.5)
    local = tmrac.sweep(plant, ctrl(), 3.0, kw.pop("t_final"), **kw)
    pids = client.run(os.getpid)  # worker address -> pid
    victim = sorted(pids.values())[0]
    killed = []

    def progress(done, total):
        if not killed:  # the first chunk is back: the others are running or queued
            os.kill(victim, signal.SIGKILL)
            killed.append(done)

    remote = tmrac.sweep(
        plant, ctrl(), 3.0, 0.5, **kw, executor=client, chunk_size=200, progress=progress
    )
    assert killed and killed[0] < 2400
    assert_same(remote, local)
    # Dask ran again the chunks the dead worker held (the scheduler's log, where it has one).
    assert client.run_on_scheduler(_rerun_chunks) != {}
    client.wait_for_workers(2, timeout=60)  # the nanny restarts it
    assert victim not in client.run(os.getpid).values()


# --- sweeps -----------------------------------------------------------------------------------


def test_cases_are_made_from_their_index_whatever_the_chunks():
    cases = Cases(
        grid={"g": [1.0, 2.0, 3.0], "t": [(0, 1), None]},
        draws={"a": ("uniform", 0.5, 1.5), "v": ("normal", [0.0, 1.0], [1.0, 0.1])},
        n_draws=2 * DRAW_BLOCK + 5,
        seed=4,
    )
    n = len(cases)
    assert n == 6 * (2 * DRAW_BLOCK + 5) and cases.names == ["g", "t", "a", "v"]
    whole = cases.values(0, n)
    for lo, hi in ((0, 1), (1000, 3100), (n - 7, n)):
        part = cases.values(lo, hi)
        assert part["g"] == whole["g"][lo:hi] and part["t"] == whole["t"][lo:hi]
        np.testing.assert_array_equal(part["a"], whole["a"][lo:hi])
        np.testing.assert_array_equal(part["v"], whole["v"][lo:hi])
    # The grid in itertools.product order (last name fastest), each point with the same draws.
    k = cases.n_draws
    points = list(itertools.product([1.0, 2.0, 3.0], [(0, 1), None]))
    assert [(whole["g"][i * k], whole["t"][i * k]) for i in range(6)] == points
    np.testing.assert_array_equal(whole["a"][:k], whole["a"][k : 2 * k])
    assert whole["v"].shape == (n, 2) and 0.5 <= whole["a"].min() <= whole["a"].max() <= 1.5
    cols = cases.columns(0, n)
    assert cols["t"].shape == (n, 2) and np.isnan(cols["t"][k]).all()  # None: NaN
    # The same seed draws the same values; a callable draw gets the block's generator.
    again = Cases(draws={"a": ("uniform", 0.5, 1.5)}, n_draws=10, seed=4)
    np.testing.assert_array_equal(again.values(0, 10)["a"], whole["a"][:10])
    mine = Cases(draws={"s": lambda rng, size: rng.integers(0, 5, size)}, n_draws=7)
    assert set(mine.values(0, 7)["s"]) <= set(range(5)) and "7 draws" in repr(mine)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(grid={"a": []}), "empty"),
        (dict(grid={"a": "abc"}), "sequence"),
        (dict(draws={"a": ("uniform", 2.0, 1.0)}, n_draws=3), "low > high"),
        (dict(draws={"a": ("gamma", 2.0, 1.0)}, n_draws=3), "expected one of"),
        (dict(draws={"a": ("normal", 0.0, 1.0)}), "n_draws"),
        (dict(grid={"a": [1.0]}, n_draws=3), "without draws"),
        (dict(draws={"a": ("normal", 0.0, 1.0)}, n_draws=3, seed=-1), "seed"),
    ],
)
def test_bad_cases_are_refused_by_name(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        Cases(**kw)


def test_sweep_equals_simulate_many_of_the_same_cases_on_dask_and_here(client):
    kw = dict(
        grid={"gamma_i": [3.0, 9.0], "tube": [(-1.0, 1.0), (-0.5, 0.5)]},
        draws={"a": ("uniform", 0.5, 1.5)},
        n_draws=10,
        seed=2,
        signals=("u", "uc"),
    )
    make_plant = lambda a: plant(a)  # noqa: E731
    make_ctrl = lambda gamma_i, tube: ctrl(gamma_i, tube)  # noqa: E731
    here = tmrac.sweep(make_plant, make_ctrl, 3.0, 0.4, **kw)
    cases = Cases(kw["grid"], kw["draws"], kw["n_draws"], kw["seed"])
    v = cases.values(0, len(cases))
    fresh = tmrac.simulate_many(
        [plant(a) for a in v["a"]],
        [ctrl(g, t) for g, t in zip(v["gamma_i"], v["tube"])],
        3.0,
        0.4,
        signals=("u", "uc"),
        n_threads=2,
    )
    assert_same(here, fresh)  # shared constructions, reset copies: new controllers bit for bit
    for ex, chunk in ((client, 7), (client, None), (None, 1)):
        assert_same(
            tmrac.sweep(make_plant, make_ctrl, 3.0, 0.4, **kw, executor=ex, chunk_size=chunk), here
        )
    np.testing.assert_array_equal(here.params["a"], v["a"])
    assert here.params["tube"].shape == (40, 2)
    parts = list(
        tmrac.distributed.iter_sweep(
            make_plant, make_ctrl, 3.0, 0.4, **kw, executor=client, chunk_size=15
        )
    )
    assert [p.n_cases for p in parts] == [15, 15, 10]
    np.testing.assert_array_equal(np.concatenate([p.effort for p in parts]), here.effort)
    np.testing.assert_array_equal(parts[2].params["a"], v["a"][30:])


def test_sweep_refuses_parameters_nobody_takes():
    with pytest.raises(InvalidParameterError, match="neither"):
        tmrac.sweep(
            plant(), lambda gamma_i: ctrl(gamma_i), 3.0, 0.1, grid={"gamma_i": [1.0], "x": [1.0]}
        )
    with pytest.raises(InvalidParameterError, match="needs"):
        tmrac.sweep(plant(), lambda gamma_i, q: ctrl(gamma_i), 3.0, 0.1, grid={"gamma_i": [1.0]})
    with pytest.raises(InvalidParameterError, match="reserved"):
        tmrac.sweep(lambda time: plant(), ctrl(), 3.0, 0.1, grid={"time": [1.0]})
    with pytest.raises(InvalidParameterError, match=r"case 1 \(a=nan\): building the plant: A"):
        tmrac.sweep(plant, ctrl(), 3.0, 0.1, grid={"a": [1.0, float("nan")]})


def _rss(procs):
    out = []
    for p in procs:
        try:
            out.append(p.memory_info().rss)
        except psutil.Error:
            out.append(0)
    return out


#: Plants of the memory test, picked per case by a drawn index (building a LinearPlant
#: costs ~50 us, 5 s of the test's 10^5 cases; bench_distributed.py builds every one).
PLANTS = [plant(a) for a in np.linspace(0.5, 1.5, 64)]


def pick_plant(k):
    return PLANTS[k]


def test_memory_stays_bounded_for_1e5_metrics_only_cases(client):
    n = 100_000
    draws = {"k": lambda rng, size: rng.integers(0, len(PLANTS), size)}
    procs = [psutil.Process()] + [psutil.Process(p) for p in client.run(os.getpid).values()]
    base = _rss(procs)
    peak = list(base)
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            peak[:] = [max(a, b) for a, b in zip(peak, _rss(procs))]
            time.sleep(0.01)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    start = time.perf_counter()
    try:
        res = tmrac.sweep(
            pick_plant,
            ctrl(),
            3.0,
            0.005,
            draws=draws,
            n_draws=n,
            seed=5,
            executor=client,
            chunk_size=5000,
        )
    finally:
        stop.set()
        sampler.join()
    elapsed = time.perf_counter() - start
    grown = [(p - b) / 2**20 for p, b in zip(peak, base)]
    # Made all at once, the cases would take about 5 kB each (a controller and a plant):
    # 500 MB. Lazily: the client holds the metrics and draws (4 MB), a worker one chunk.
    print(
        f"\n1e5 cases in {elapsed:.1f} s; peak RSS growth client {grown[0]:.1f} MiB, "
        f"workers {', '.join(f'{g:.1f}' for g in grown[1:])} MiB"
    )
    assert res.n_cases == n and res.signals == {}
    assert np.isfinite(res.effort).all() and res.params["k"].shape == (n,)
    assert grown[0] < 64, grown
    assert all(g < 128 for g in grown[1:]), grown
    # The first cases are those of a smaller study with the same seed, run here.
    head = tmrac.sweep(pick_plant, ctrl(), 3.0, 0.005, draws=draws, n_draws=2000, seed=5)
    np.testing.assert_array_equal(res.effort[:2000], head.effort)
    np.testing.assert_array_equal(res.params["k"][:2000], head.params["k"])


# --- results: xarray, netCDF, Parquet ---------------------------------------------------------


def small_sweep(signals=("u", "e")):
    return tmrac.sweep(
        plant,
        ctrl,
        3.0,
        0.05,
        grid={"tube": [(-1.0, 1.0), None], "gamma_i": [3.0, 9.0]},
        draws={"a": ("uniform", 0.5, 1.5)},
        n_draws=3,
        signals=signals,
    )


def test_to_xarray_has_case_time_and_the_swept_parameters():
    res = small_sweep()
    ds = res.to_xarray()
    assert ds.sizes["case"] == 12 and ds.sizes["time"] == 50
    assert ds["u"].dims == ("case", "time") and ds["e"].dims == ("case", "time", "e_dim0")
    assert ds["effort"].dims == ("case",) and ds.attrs["dt"] == 1e-3
    np.testing.assert_array_equal(ds["gamma_i"].values, res.params["gamma_i"])
    np.testing.assert_array_equal(ds["u"].values, res.u)
    assert np.isnan(ds["tube"].values[6:]).all()  # tube = None (classical): NaN
    # Selecting by a parameter works as on any coordinate.
    nine = ds.where(ds.gamma_i == 9.0, drop=True)
    assert nine.sizes["case"] == 6
    np.testing.assert_array_equal(ds.time.values, res.t)


def test_save_netcdf_and_parquet_round_trip(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    res = small_sweep()
    path = res.save(tmp_path / "study.nc")
    with xr.open_dataset(path) as back:
        np.testing.assert_array_equal(back["u"].values, res.u)
        np.testing.assert_array_equal(back["effort"].values, res.effort)
        np.testing.assert_array_equal(back["a"].values, res.params["a"])
    with pytest.raises(InvalidParameterError, match="netCDF"):
        res.save(tmp_path / "study.parquet")
    table = small_sweep(signals=())
    table.save(tmp_path / "study.parquet")
    df = pd.read_parquet(tmp_path / "study.parquet")
    assert list(df.columns) == [
        "tube_0",
        "tube_1",
        "gamma_i",
        "a",
        "effort",
        "peak_abs_u",
        "final_abs_e",
        "rms_e",
    ]
    np.testing.assert_array_equal(df["effort"].to_numpy(), table.effort)
    np.testing.assert_array_equal(df["a"].to_numpy(), table.params["a"])
    with pytest.raises(InvalidParameterError, match="format"):
        table.save(tmp_path / "study.txt")
    # A plain simulate_many result converts too (no parameters).
    plain = tmrac.simulate_many(plant(), ctrl(), 3.0, 0.05)
    assert set(plain.to_xarray().data_vars) >= {"u", "e", "effort"}
    assert list(plain.to_dataframe().index) == [0]


# --- the command ------------------------------------------------------------------------------


def run_cli(capsys, *args):
    """``tmrac ARGS`` in this process: (status, stdout, stderr)."""
    from tmrac.cli import main

    status = main([str(a) for a in args])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_cli_sweep_on_a_dask_scheduler_equals_threads(client, tmp_path, capsys):
    config = os.path.join(CONFIGS, "sweep_gamma.toml")
    addr = client.scheduler.address
    out = {}
    for name, extra in (
        ("dask", ["--scheduler", addr, "--workers", "2", "--chunk-size", "2"]),
        ("threads", ["--scheduler", "threads"]),
    ):
        status, stdout, stderr = run_cli(
            capsys, "sweep", config, "--outdir", tmp_path / name, *extra
        )
        assert status == 0, stderr
        assert "sweep of controller.gamma_i over 5 values" in stdout and "cases/s" in stdout
        assert "5/5 cases" in stderr
        out[name] = xr.load_dataset(tmp_path / name / "sweep_gamma_sweep.nc")
    a, b = out["dask"], out["threads"]
    for k in ("effort", "peak_abs_u", "u", "e", "uc", "gamma_i"):
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)
    np.testing.assert_array_equal(a["gamma_i"].values, [1.0, 3.0, 9.0, 27.0, 81.0])
    assert a.attrs["parameter"] == "gamma_i" and "[sweep]" in a.attrs["config"]
    # The same numbers as `tmrac run`'s sweep (batches on threads).
    from tmrac.config import load_config
    from tmrac.sweeps import run_sweep

    ref = run_sweep(load_config(config))
    np.testing.assert_array_equal(a["effort"].values, ref.metrics["effort"])
    np.testing.assert_array_equal(a["u"].values, ref.signals["u"])
    # Parquet: the per-case table.
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    status, _, stderr = run_cli(
        capsys,
        "sweep",
        config,
        "--scheduler",
        "threads",
        "--format",
        "parquet",
        "--outdir",
        tmp_path / "pq",
        "-q",
    )
    assert status == 0 and stderr == "", stderr
    df = pd.read_parquet(tmp_path / "pq" / "sweep_gamma_sweep.parquet")
    np.testing.assert_array_equal(df["effort"].to_numpy(), ref.metrics["effort"])


def test_cli_sweep_errors(tmp_path, capsys):
    status, _, stderr = run_cli(
        capsys,
        "sweep",
        os.path.join(CONFIGS, "example1.toml"),
        "--scheduler",
        "threads",
        "--outdir",
        tmp_path,
    )
    assert status == 2 and "needs a [sweep] table" in stderr
    assert len(stderr.splitlines()) == 1, stderr
    # The real command line, once: the parser knows the command and its options.
    run = cli("sweep", "--help")
    assert run.returncode == 0 and "--scheduler" in run.stdout and "--workers" in run.stdout
