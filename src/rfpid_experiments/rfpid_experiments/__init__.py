"""rfpid_experiments: experiments on the controllers, without DDS.

The Python API (:mod:`rfpid_experiments.flights`)::

    import rfpid_experiments as rx
    flight = rx.fly(case="urban", controller="rfpid", seed=3, overrides={"position_loop.rbf.eta_p": 10.0})
    flight.summary["rmse_m"], flight.samples.position_m

    flights = rx.fly_batch([rx.FlightSpec("figure8", "rfpid", seed=s) for s in range(1000)])  # as arrays, at once

Modules: flights (the API: fly, fly_grid), headless_run (the closed loop of plant, cascade and
route in one process), batch_engine (fly_batch: many closed loops at once as arrays, the same
flights), batch_grid and cluster (batches on every core, or on a Dask cluster), variants
(controller variants and tuned files as data), tuning (the protocol of ``rfpid tune``),
flight_metrics (Table 3 and the metrics beside it), statistics (paired comparisons),
comparison (controllers x routes x seeds), run_analysis (flights read back from MCAP
recordings), analysis_report and flight_plots (the paper's tables and Figs. 8-13 for our
flights). No module imports rclpy.
"""

from rfpid_experiments.batch_engine import fly_batch  # noqa: E402 - after flights, which it uses
from rfpid_experiments.flights import Flight, FlightSpec, fly, fly_grid

__all__ = ["Flight", "FlightSpec", "fly", "fly_batch", "fly_grid"]
