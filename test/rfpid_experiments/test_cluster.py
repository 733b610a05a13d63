"""rfpid_experiments.cluster against a real Dask cluster on localhost: a scheduler and two
workers (``dask worker --nworkers 1 --nthreads 1``, each a nanny and its worker process) started
as subprocesses from this Python with this process's PYTHONPATH, so they fly this source tree.

- split_batches: every index once, sorted stably by (controller, scenario, case), chunks of at
  most batch_size, deterministic;
- a grid through fly_on_cluster (4 batches over 2 workers; or 2, batch_size capped at a share
  per worker) equals fly_batch run here, summary for summary (dict equality: bitwise), in spec
  order, with the caller's spec objects; on_progress gets each batch's vehicle-seconds;
- a worker SIGKILLed while the scheduler shows it processing one of our batches: the run still
  completes, every flight present and equal to the local run (its nanny restarts it);
- the check before a run: a worker whose fingerprint (code, configuration files) differs, which
  lacks the configuration folder, or which cannot import the code, is a one-line ConfigFileError;
- an unreachable address (nothing listening; a peer that accepts and stays silent; a peer that
  answers non-Dask bytes; a malformed address) is a one-line ConfigFileError naming the address,
  within the connect timeout; a worker-side ConfigFileError comes back as one line too;
- Ctrl-C (a KeyboardInterrupt out of on_progress): GridInterrupted with the gathered flights, no
  task of the run left on the scheduler, the client closed.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import distributed
import pytest
from repo_paths import CONFIG_DIR

import rfpid_experiments.batch_engine
from rfpid_common.config_files import ConfigFileError
from rfpid_experiments.batch_engine import fly_batch
from rfpid_experiments.cluster import KEY_PREFIX, check_fingerprints, flight_fingerprint, fly_on_cluster, split_batches
from rfpid_experiments.flights import FlightSpec, GridInterrupted

pytestmark = pytest.mark.process

RFPID_PACKAGES = ("rfpid_common", "rfpid_sim", "rfpid_control", "rfpid_trajectory", "rfpid_recording",
                  "rfpid_experiments", "rfpid_bringup")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _child_env() -> dict[str, str]:
    """This process's environment with an absolute PYTHONPATH, the source tree of the rfpid
    packages this process imported first: the workers (whose cwd differs) import the same code."""
    import importlib

    roots = [str(Path(importlib.import_module(p).__file__).resolve().parents[1]) for p in RFPID_PACKAGES]
    inherited = [os.path.abspath(p) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(roots + inherited))
    return env


class LocalCluster:
    """A scheduler and worker subprocesses on 127.0.0.1; every process in its own session."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.env = _child_env()
        self.processes: list[subprocess.Popen] = []
        self.client: distributed.Client | None = None

    def _start(self, name: str, args: list[str]) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "wb")
        process = subprocess.Popen([sys.executable, "-m", *args], cwd=self.folder, env=self.env, stdout=log,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        log.close()
        self.processes.append(process)
        return process

    def start(self, workers: int) -> None:
        self._start("scheduler", ["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                  "--no-dashboard", "--idle-timeout", "300"])  # idle timeout: no orphan
        for n in range(workers):
            self._start(f"worker{n}", ["distributed.cli.dask_worker", self.address, "--nworkers", "1",
                                       "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
                                       "--local-directory", str(self.folder), "--death-timeout", "60"])
        self.client = distributed.Client(self.address, timeout=30, set_as_default=False)
        self.wait_for_workers(workers)

    def wait_for_workers(self, n: int, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while len(self.client.scheduler_info(n_workers=-1)["workers"]) < n:
            dead = [p.args for p in self.processes if p.poll() is not None]
            assert not dead and time.monotonic() < deadline, f"cluster not up ({dead}); logs in {self.folder}"
            time.sleep(0.1)

    def worker_pids(self) -> dict[str, int]:
        return self.client.run(os.getpid)

    def is_our_worker(self, pid: int) -> bool:
        """``pid`` is a worker process started by one of our nannies (nothing else gets killed)."""
        try:
            parent = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            return False
        return parent in {p.pid for p in self.processes[1:]}

    def stop(self) -> None:
        """Scheduler and workers (nannies included) shut down through the scheduler; then SIGTERM,
        then SIGKILL of the session we started for each process, for any that stays."""
        if self.client is not None:
            try:
                self.client.shutdown()
            except Exception:  # noqa: BLE001 - the signals below do it
                pass
        for signum, grace_s in ((None, 10.0), (signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
            alive = [p for p in self.processes if p.poll() is None]
            for process in alive:
                if signum == signal.SIGKILL:
                    os.killpg(process.pid, signum)
                elif signum is not None:
                    process.send_signal(signum)
            deadline = time.monotonic() + grace_s
            for process in alive:
                try:
                    process.wait(timeout=max(deadline - time.monotonic(), 0.01))
                except subprocess.TimeoutExpired:
                    pass


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = LocalCluster(tmp_path_factory.mktemp("dask"))
    try:
        c.start(workers=2)
        here = str(Path(rfpid_experiments.batch_engine.__file__).resolve())
        there = c.client.run(lambda: str(Path(__import__("rfpid_experiments.batch_engine").batch_engine.__file__)
                                         .resolve()))
        assert set(there.values()) == {here}, there  # the workers fly this source tree
        yield c
    finally:
        c.stop()


def grid(duration_s: float, seeds: int) -> list[FlightSpec]:
    """Interleaved on purpose (seed outermost), so that batching has to regroup them."""
    return [FlightSpec(case, controller, seed=seed, duration_s=duration_s)
            for seed in range(seeds) for case in ("figure8", "saddle") for controller in ("pid", "rfpid")]


def assert_same_flights(got, expected, specs) -> None:
    assert len(got) == len(expected) == len(specs)
    for g, e, s in zip(got, expected, specs):
        assert g.spec is s
        assert g.status == e.status
        assert g.summary == e.summary  # exact: the same code on the same spec
        assert g.samples is None


# ---- split_batches (no cluster) ----

def test_split_batches_groups_and_cuts():
    specs = grid(2.0, 3)  # 12 specs, (case, controller) cycling within each seed
    batches = split_batches(specs, 3)
    assert batches == split_batches(specs, 3)  # deterministic
    assert sorted(i for b in batches for i in b) == list(range(12))
    def key(i):
        return (specs[i].controller, specs[i].scenario, specs[i].case)
    flat = [i for b in batches for i in b]
    assert flat == sorted(range(12), key=key)  # stable: seeds ascending within a group
    assert [[(specs[i].controller, specs[i].case) for i in b] for b in batches] == [
        [("pid", "figure8")] * 3, [("pid", "saddle")] * 3, [("rfpid", "figure8")] * 3, [("rfpid", "saddle")] * 3]
    assert [len(b) for b in split_batches(specs, 5)] == [4, 4, 4]  # ceil(12/5) chunks, balanced, <= 5
    assert [len(b) for b in split_batches(specs, 12)] == [12]
    assert [len(b) for b in split_batches(specs, 100)] == [12]
    assert [len(b) for b in split_batches(specs, 1)] == [1] * 12
    assert split_batches([], 4) == []
    mixed = [FlightSpec("saddle", "pid", scenario="windy"), FlightSpec("figure8", "pid"),
             FlightSpec("figure8", "fpid", scenario="windy"), FlightSpec("saddle", "pid")]
    assert split_batches(mixed, 4) == [[2, 1, 3, 0]]
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ConfigFileError, match="batch size"):
            split_batches(specs, bad)


# ---- on the cluster ----

@pytest.mark.slow
def test_grid_on_cluster_equals_local_run(cluster):
    specs = grid(2.0, 3)
    progress: list[float] = []
    flights = fly_on_cluster(specs, cluster.address, batch_size=3, on_progress=progress.append)
    assert_same_flights(flights, fly_batch(specs), specs)
    assert all(f.status == "ok" for f in flights)
    assert progress == [6.0] * 4  # one call per batch: 3 flights x 2 s
    progress.clear()
    again = fly_on_cluster(specs, cluster.address, on_progress=progress.append)  # batch_size 256, 2 workers
    assert_same_flights(again, flights, specs)
    assert progress == [12.0, 12.0]  # a batch per worker, not one batch of all
    assert fly_on_cluster([], cluster.address) == []
    by_path = [FlightSpec("saddle", "fpid", seed=4, duration_s=1.0, config_dir=str(CONFIG_DIR))]  # workers see it
    assert_same_flights(fly_on_cluster(by_path, cluster.address), fly_batch(by_path), by_path)
    plugin = [FlightSpec("figure8", "pd_ff", seed=s, duration_s=1.0) for s in (0, 1)]   # the example plug-in
    flown = fly_on_cluster(plugin, cluster.address)
    assert_same_flights(flown, fly_batch(plugin), plugin) and all(f.status == "ok" for f in flown)


def test_fingerprint_check_names_the_differing_worker(tmp_path):
    ours = flight_fingerprint([None, str(CONFIG_DIR)])
    assert ours == flight_fingerprint([None, str(CONFIG_DIR)]) and all(ours["config"].values())
    check_fingerprints(ours, {"tcp://w1:1": ours, "tcp://w2:1": dict(ours)}, "tcp://s:8786")  # all alike: passes
    other_code = {**ours, "code": "0123456789abcdef numpy 0.0"}
    no_folder = {**ours, "config": {**ours["config"], str(CONFIG_DIR): None}}
    other_files = {**ours, "config": {**ours["config"], None: "fedcba9876543210"}}
    assert ours["plugins"]["pd_ff"] == "rfpid-example-controller==0.1.0"   # the example plug-in, installed by setup
    no_plugin = {**ours, "plugins": {k: v for k, v in ours["plugins"].items() if k != "pd_ff"}}
    other_plugin = {**ours, "plugins": {**ours["plugins"], "pd_ff": "rfpid-example-controller==0.0.9"}}
    cases = [(other_code, "runs other code than this client"),
             (no_plugin, "has other controller plug-ins than this client (pd_ff: absent there, "
                         "rfpid-example-controller==0.1.0 here)"),
             (other_plugin, "(pd_ff: rfpid-example-controller==0.0.9 there, rfpid-example-controller==0.1.0 here)"),
             (no_folder, f"has no configuration folder {CONFIG_DIR}"),
             (other_files, "sees other files in the default configuration folder"),
             (ModuleNotFoundError("No module named 'rfpid_experiments.batch_engine'"), "cannot run rfpid")]
    for theirs, expected in cases:
        with pytest.raises(ConfigFileError) as err:
            check_fingerprints(ours, {"tcp://w1:1": ours, "tcp://w2:1": theirs}, "tcp://s:8786")
        assert str(err.value).startswith("dask: worker tcp://w2:1 of tcp://s:8786 ") and expected in str(err.value)
        assert "\n" not in str(err.value)
    copy = tmp_path / "config"  # one changed file changes the folder's digest
    copy.mkdir()
    for f in CONFIG_DIR.rglob("*"):
        if f.is_file():
            (copy / f.relative_to(CONFIG_DIR)).parent.mkdir(parents=True, exist_ok=True)
            (copy / f.relative_to(CONFIG_DIR)).write_bytes(f.read_bytes())
    assert flight_fingerprint([str(copy)])["config"][str(copy)] == ours["config"][str(CONFIG_DIR)]
    (copy / "uav.yaml").write_text((copy / "uav.yaml").read_text() + "\n# changed\n")
    assert flight_fingerprint([str(copy)])["config"][str(copy)] != ours["config"][str(CONFIG_DIR)]


@pytest.mark.slow
def test_worker_killed_mid_run_run_completes(cluster):
    cluster.wait_for_workers(2)
    specs = grid(6.0, 3)  # 12 flights of 6 s, 6 batches of 2 over 2 workers
    pids = cluster.worker_pids()
    killed: dict = {}

    def kill_first_busy_worker() -> None:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            for addr, keys in cluster.client.processing().items():
                ours = [k for k in keys if str(k).startswith(KEY_PREFIX)]
                if ours and cluster.is_our_worker(pids[addr]):
                    os.kill(pids[addr], signal.SIGKILL)
                    killed.update(address=addr, keys=ours)
                    return
            time.sleep(0.005)

    watcher = threading.Thread(target=kill_first_busy_worker, daemon=True)
    watcher.start()
    flights = fly_on_cluster(specs, cluster.address, batch_size=2)
    watcher.join(5)
    assert killed, "no worker was seen processing a batch"
    assert_same_flights(flights, fly_batch(specs), specs)
    assert killed["address"] not in cluster.worker_pids()  # the scheduler saw it go
    cluster.wait_for_workers(2)  # its nanny started a new worker process


@pytest.mark.parametrize("peer", ["nothing", "silent", "not_dask", "malformed"])
def test_unreachable_address_is_one_line_config_error(peer):
    listener = None
    if peer == "malformed":
        address = "tcp://127.0.0.1:notaport"
    elif peer == "nothing":
        address = f"tcp://127.0.0.1:{_free_port()}"
    else:
        listener = socket.socket()
        listener.bind(("127.0.0.1", 0))
        listener.listen(4)
        address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
        accepted = []

        def answer() -> None:
            while True:
                try:
                    conn, _ = listener.accept()
                except OSError:
                    return
                accepted.append(conn)
                if peer == "not_dask":  # e.g. an HTTP server on the given port
                    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 16)

        threading.Thread(target=answer, daemon=True).start()
    outcome: dict = {}

    def call() -> None:  # in a thread: a connection that hangs fails the test instead of hanging it
        try:
            fly_on_cluster(grid(1.0, 1), address, connect_timeout_s=1.0)
        except BaseException as err:  # noqa: BLE001 - checked below
            outcome["error"] = err

    caller = threading.Thread(target=call, daemon=True)
    try:
        caller.start()
        caller.join(4.0)
    finally:
        if listener is not None:
            listener.close()
    assert not caller.is_alive(), "still connecting 4 s into a 1 s connect timeout"
    err = outcome.get("error")
    assert isinstance(err, ConfigFileError), repr(err)
    message = str(err)
    assert message.startswith(f"dask: cannot connect to a Dask scheduler at {address}: ")
    assert "\n" not in message and err.__cause__ is None
    assert err.__context__ is None or err.__suppress_context__  # printed without a chain


def test_worker_side_config_error_is_one_line(cluster):
    spec = FlightSpec("figure8", duration_s=1.0, config_dir="/nonexistent/rfpid-config")
    with pytest.raises(ConfigFileError) as err:
        fly_on_cluster([spec], cluster.address, retries=0)
    assert str(err.value).startswith(f"dask: on a worker of {cluster.address}: /nonexistent/rfpid-config")
    assert "\n" not in str(err.value)


def test_ctrl_c_cancels_the_run_and_closes_the_client(cluster):
    specs = grid(2.0, 3)

    def interrupt(_vehicle_seconds: float) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as stop:
        fly_on_cluster(specs, cluster.address, batch_size=2, on_progress=interrupt)
    assert isinstance(stop.value, GridInterrupted)
    done = [i for i, f in enumerate(stop.value.flights) if f is not None]
    assert 2 <= len(done) < len(specs)  # the batch that finished, not the others
    reference = fly_batch([specs[i] for i in done])
    assert [stop.value.flights[i].summary for i in done] == [f.summary for f in reference]

    def ours(dask_scheduler) -> tuple[list, list]:
        return ([str(k) for k in dask_scheduler.tasks if str(k).startswith("rfpid-")],
                [c for c in dask_scheduler.clients if c != "fire-and-forget"])

    deadline = time.monotonic() + 10
    while True:
        tasks, clients = cluster.client.run_on_scheduler(ours)
        if (not tasks and clients == [cluster.client.id]) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert tasks == [] and clients == [cluster.client.id]
