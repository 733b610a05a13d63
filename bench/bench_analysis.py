"""Analysis time per recorded 20 s flight: reading the MCAP, the metrics, the figures and report.

    .venv/bin/python bench/bench_analysis.py [--case figure8] [--duration 20] [--keep DIR]

Records one flight per controller (PID, FPID, RFPID; headless, written as the graph's messages by
test/support/recorded_flight.py), then times `load_flight` and `analyze` per file and `write_report` for
all of them, and prints each as wall seconds per flight and as a ratio to the simulated time.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test" / "support"))

from recorded_flight import record_flight  # noqa: E402

from rfpid_control.gain_schedule import CONTROLLERS  # noqa: E402
from rfpid_experiments.analysis_report import write_report  # noqa: E402
from rfpid_experiments.flight_setup import load_run_setup  # noqa: E402
from rfpid_experiments.run_analysis import analyze, load_flight  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="figure8")
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds per flight (default 20)")
    ap.add_argument("--config-dir", type=Path, default=ROOT / "config")
    ap.add_argument("--keep", type=Path, default=None, help="write recordings and report here (default: a temp dir)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        for controller in CONTROLLERS:
            path = folder / f"{args.case}_{controller}.mcap"
            path.unlink(missing_ok=True)
            record_flight(load_run_setup(args.config_dir, args.case, controller, 0, args.duration), path)
            paths.append(path)
        flights, analyses = [], []
        t_load = t_analyze = 0.0
        for path in paths:
            t0 = time.perf_counter()
            flight = load_flight(path)
            t1 = time.perf_counter()
            analyses.append(analyze(flight))
            t2 = time.perf_counter()
            flights.append(flight)
            t_load += t1 - t0
            t_analyze += t2 - t1
        t0 = time.perf_counter()
        files = write_report(flights, folder / "report", analyses)
        t_report = time.perf_counter() - t0
    n = len(paths)
    sim = float(flights[0].samples.t_s[-1])
    size_mb = sum(p.stat().st_size for p in paths) / n / 1e6 if args.keep else float("nan")
    per_flight = (t_load + t_analyze + t_report) / n
    print(f"analysis of {n} recorded {sim:.0f} s {args.case} flights ({', '.join(CONTROLLERS)}):")
    print(f"  read MCAP + rebuild samples  {t_load / n:6.3f} s per flight  ({t_load / n / sim:.4f} s per sim s)")
    print(f"  metrics (analyze)            {t_analyze / n:6.3f} s per flight")
    print(f"  figures + report ({len(files['figures'])} PNG)   {t_report / n:6.3f} s per flight")
    print(f"  total                        {per_flight:6.3f} s per flight -> {sim / per_flight:.1f} sim s analysed "
          f"per wall s" + (f"; {size_mb:.2f} MB per recording" if args.keep else ""))


if __name__ == "__main__":
    main()
