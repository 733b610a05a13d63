"""What watching a flight in Foxglove costs the lockstep: real-time factor with and without the bridge.

    .venv/bin/python bench/bench_foxglove.py [--duration 20] [--vehicles 1]

Flies the same figure-8 RFPID flight through the composed graph three times: without a bridge,
with ``--foxglove`` and no client, and with a client that subscribes to every channel and reads
everything (a viewer showing all of it: a bare ``websockets`` loop in a process of its own). Prints
each run's lockstep real-time factor (simulated seconds per wall second of the flight, as the
plant measures it), its ratio to the run without a bridge, the bridge process's CPU seconds per
simulated second, and how many messages the client received. One run each, on this machine's
cores: the bridge shares them with the graph.
"""

import argparse
import json
import multiprocessing
import re
import tempfile
from pathlib import Path

from rfpid_bringup.launcher import launch_flight

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"


def _read(url: str, stop, counted) -> None:
    """A viewer in a process of its own: subscribe to every channel as it is advertised, count
    the message frames until ``stop`` is set."""
    from websockets.sync.client import connect

    with connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None, ping_interval=None) as ws:
        subscribed: set[int] = set()
        count = 0
        while not stop.is_set():
            try:
                data = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 - the server closed the connection
                break
            if isinstance(data, str):
                message = json.loads(data)
                if message.get("op") == "advertise":
                    new = [c["id"] for c in message["channels"] if c["id"] not in subscribed]
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": i} for i in new]}))
                    subscribed |= set(new)
            elif data[:1] == b"\x01":
                count += 1
    counted.value = count


class Reader:
    """:func:`_read` in another process (a viewer does not share the launcher's interpreter)."""

    def __init__(self, url: str):
        context = multiprocessing.get_context("spawn")
        self.stop, self.counted = context.Event(), context.Value("q", -1)
        self.process = context.Process(target=_read, args=(url, self.stop, self.counted), daemon=True)
        self.process.start()

    def close(self) -> int:
        self.stop.set()
        self.process.join(10)
        return self.counted.value


def fly(duration: float, vehicles: int, foxglove: bool, read: bool):
    readers: list[Reader] = []

    def announce(line: str) -> None:
        found = re.search(r"foxglove: (ws://\S+)", line)
        if found and read:
            readers.append(Reader(found.group(1)))

    with tempfile.TemporaryDirectory() as tmp:
        result = launch_flight(CONFIG_DIR, "figure8", "rfpid", seed=0, duration_s=duration, vehicles=vehicles,
                               progress=False, log_dir=Path(tmp), composed=True, profile=True,
                               foxglove=0 if foxglove else None, announce=announce)
    received = readers[0].close() if readers else None
    summaries = result.summaries()
    assert all(s["status"] == "ok" for s in summaries), [s["status"] for s in summaries]
    rtf = min(s["real_time_factor"] for s in summaries)
    bridge_cpu = result.process_cpu_s.get("foxglove_bridge")
    return rtf, bridge_cpu, received


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="sim seconds per flight (default 20)")
    parser.add_argument("--vehicles", type=int, default=1, help="vehicles per flight (default 1)")
    args = parser.parse_args()
    runs = (("no bridge", False, False), ("bridge, no client", True, False), ("bridge + reading client", True, True))
    print(f"figure-8 RFPID, {args.duration:g} s sim, {args.vehicles} vehicle(s), composed graph, lockstep")
    print(f"{'run':<26}{'real-time factor':>18}{'x no bridge':>13}{'bridge CPU s / sim s':>22}{'messages read':>15}")
    base = None
    for name, foxglove, read in runs:
        rtf, cpu, received = fly(args.duration, args.vehicles, foxglove, read)
        base = base or rtf
        cpu_text = f"{cpu / args.duration:.3f}" if cpu is not None else "-"
        print(f"{name:<26}{rtf:>18.2f}{rtf / base:>13.2f}{cpu_text:>22}{received if received is not None else '-':>15}")


if __name__ == "__main__":
    main()
