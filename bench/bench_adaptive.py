"""Issue 3's speed targets in one run: fuzzy inference vs scikit-fuzzy, RBF update, RFPID flight.

    .venv/bin/python bench/bench_adaptive.py

Prints (1) our fuzzy inference time per call against scikit-fuzzy's on the same rule base
(target >= 200x faster), (2) the RBF compensator's time per update, and (3) the headless
real-time factor of a 20 s figure-8 RFPID flight (target >= 20).
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_fuzzy  # noqa: E402
import bench_headless  # noqa: E402
import bench_rbf  # noqa: E402

if __name__ == "__main__":
    print("== fuzzy inference (bench_fuzzy.py)")
    bench_fuzzy.main()
    print("== RBF compensator update (bench_rbf.py)")
    sys.argv = [sys.argv[0]]
    bench_rbf.main()
    print("== headless RFPID flight (bench_headless.py)")
    sys.argv = [sys.argv[0], "--controller", "rfpid"]
    bench_headless.main()
