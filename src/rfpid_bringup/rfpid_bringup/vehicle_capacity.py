"""How many vehicles this machine can fly in one launched graph (no rclpy).

``rfpid launch --vehicles N`` starts four node processes per vehicle, plus the launcher and the
recorder. Above what the machine can run the graph does not start within its timeout, or starts
and misses its real-time deadlines, so :func:`check_vehicles` refuses such an N in one line before
anything starts. The bound follows from the machine's CPUs and memory (:func:`machine_resources`)
and from costs measured on a 2-CPU, 24 GB machine (the constants below; docs/architecture.md,
"Processes").
"""

from __future__ import annotations

import os
from pathlib import Path

from rfpid_common.config_files import ConfigFileError
from rfpid_common.parameter_spec import ConfigError, ParamSpec

#: Measured on a 2-CPU, 24 GB machine (Python 3.11, rmw_fastrtps): a node process holds 79-86 MB
#: RSS (more with more participants in the graph: 79 MB at 1 vehicle, 86 MB at 8), the launcher
#: 84-98 MB, the recorder about as much as a node. Budget: 100 MB a process, half the memory
#: available, 4 node processes a vehicle plus the launcher and the recorder.
PROCESS_BYTES = 100_000_000
#: Lockstep start-up and flight on the same machine: 8 vehicles (33 processes) started in 7 s and
#: flew while other jobs kept the load at ~13; 12 vehicles (4 per CPU more) never got past the
#: plants' start gate (stalled 30 s at tick -1); 25 took 26 s only to start their processes.
LOCKSTEP_VEHICLES_PER_CPU = 4
#: Real time: one vehicle's nodes take 45 % of a CPU (plant 16 %, each loop and the trajectory
#: 9-11 %), the recorder 10 % and the monitor 8 %; 2 vehicles 119 % in all: 0.6 CPU a vehicle,
#: within 75 % of the CPUs so that the 4 ms ticks keep their pace.
REAL_TIME_CPU_PER_VEHICLE = 0.6
#: One DDS participant per process; ROS 2 documents that more than 120 on one host spill over
#: into other domains' ports (About Domain ID): 4 a vehicle + the recorder + the launcher.
MAX_PARTICIPANTS = 120
VEHICLES = ParamSpec("vehicles", 1, "vehicles flown in one launched graph (4 node processes each)",
                     lo=1, hi=(MAX_PARTICIPANTS - 2) // 4)


def machine_resources() -> tuple[float, int]:
    """CPUs this process may use (affinity, and a cgroup v2 quota) and bytes of memory available
    (/proc/meminfo MemAvailable, and a cgroup v2 limit)."""
    cpus = float(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
    try:
        quota, period = Path("/sys/fs/cgroup/cpu.max").read_text().split()
        if quota != "max":
            cpus = min(cpus, int(quota) / int(period))
    except (OSError, ValueError):
        pass
    available = 0
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                available = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text())
            available = min(available, max(int(limit) - used, 0)) if available else max(int(limit) - used, 0)
    except (OSError, ValueError):
        pass
    return cpus, available


def vehicle_limit(real_time: bool, cpus: float | None = None, available_bytes: int | None = None) -> tuple[int, str]:
    """The most vehicles this machine can fly in one graph, and how that follows from its CPUs and
    memory (see the measured constants above). At least 1: a single vehicle is always tried."""
    if cpus is None or available_bytes is None:
        measured = machine_resources()
        cpus = measured[0] if cpus is None else cpus
        available_bytes = measured[1] if available_bytes is None else available_bytes
    by_memory = int((available_bytes / 2 - 2 * PROCESS_BYTES) // (4 * PROCESS_BYTES))
    if real_time:
        by_cpu = int(0.75 * cpus / REAL_TIME_CPU_PER_VEHICLE)
        cpu_text = f"real time: {REAL_TIME_CPU_PER_VEHICLE:g} CPU a vehicle within 75 % of {cpus:g} CPUs"
    else:
        by_cpu = int(LOCKSTEP_VEHICLES_PER_CPU * cpus)
        cpu_text = f"lockstep: {LOCKSTEP_VEHICLES_PER_CPU} a CPU, {cpus:g} CPUs"
    limit = max(1, min(by_cpu, by_memory, int(VEHICLES.hi)))
    if limit == int(VEHICLES.hi) and by_cpu > limit and by_memory > limit:
        return limit, f"{MAX_PARTICIPANTS} DDS participants on one host"
    if by_memory < by_cpu:
        return limit, (f"memory: {available_bytes / 1e9:.1f} GB available, half of it at "
                       f"{4 * PROCESS_BYTES / 1e9:.1f} GB a vehicle")
    return limit, cpu_text


def check_vehicles_bounds(vehicles) -> int:
    """``vehicles`` if :data:`VEHICLES` allows it (whatever the machine), else a ConfigError."""
    try:
        return VEHICLES.check(vehicles)
    except ConfigError as err:
        if isinstance(vehicles, int) and vehicles > VEHICLES.hi:
            raise ConfigError("vehicles", f"{err.reason}: one host holds at most {MAX_PARTICIPANTS} DDS participants, "
                                          f"4 a vehicle plus the launcher and the recorder") from None
        raise


def check_vehicles(vehicles, real_time: bool = False) -> int:
    """``vehicles`` if this machine can fly that many in one graph, else a one-line ConfigFileError."""
    try:
        check_vehicles_bounds(vehicles)
    except ConfigError as err:
        raise ConfigFileError(str(err)) from None
    limit, why = vehicle_limit(real_time)
    if vehicles > limit:
        raise ConfigFileError(f"vehicles: {vehicles} is more than this machine can fly in one graph: at most {limit} "
                              f"({why})")
    return vehicles


