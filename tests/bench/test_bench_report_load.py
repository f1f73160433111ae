"""``washfit bench report --load N``: CPU-burning processes run during the block, only then."""

import os
import time
from pathlib import Path

from washfit.bench.report import cpu_load


def _cpu_seconds(pid):
    # utime + stime of a process from /proc (clock ticks to seconds).
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_cpu_load_burns_while_inside_and_stops_on_leaving():
    with cpu_load(2) as procs:
        assert len(procs) == 2 and all(p.poll() is None for p in procs)
        before = [_cpu_seconds(p.pid) for p in procs]
        time.sleep(1.0)
        used = [_cpu_seconds(p.pid) - b for p, b in zip(procs, before)]
    assert all(u > 0.05 for u in used), used  # each took CPU time, however busy the machine
    assert all(p.poll() is not None for p in procs)  # stopped, and reaped
    with cpu_load(0) as none:
        assert none == []
