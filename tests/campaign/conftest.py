"""Fixtures of the campaign tests (washfit.campaign, ``washfit analyze``).

``imposed_runs``: imposed_flat runs of one (<M>, v) group, written as TDMS with npTDMS or as CSV +
JSON sidecar, following data_schema/ACQUISITION.md, with lift forces from the paper's model
(H = -b + i(Pv/w - c w)); independent of the rig files of tests/conftest.py (whose writers the io
tests check), so that ``washfit analyze`` is tested on files written another way::

    def test_x(imposed_runs, tmp_path):
        imposed_runs.write_tdms(tmp_path / "run_00.tdms", "R00", k=3.0, seed=0)
        imposed_runs.write_csv(tmp_path / "run_01.csv", "R01", 8.0, seed=1, drop=("velocity",))
        imposed_runs.h_true(imposed_runs.VELOCITY * 3.0)  # the H the analysis must recover
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from nptdms import ChannelObject, RootObject, TdmsWriter

from washfit.simulate.truth import transfer_H

# The paper's constants (docs/physics.md) and one (<M>, v) group.
MU, CHI, RHO, B0, C0, V0, G = 0.56, 0.9, 180.0, 560.0, 0.087, 0.10, 9.81
M_PLOWED, VELOCITY = 0.58, 0.3
P = MU * G * RHO * CHI


def h_true(omega, v=VELOCITY, m=M_PLOWED):
    """H(omega) of the paper's model (the simulator's truth, whose constants are the above).
    [N m-1]"""
    return transfer_H(omega, v, m)


def imposed_run(
    run_id, k, seed, velocity=VELOCITY, rate=200.0, duration=30.0, amplitude=2e-3, drop=()
):
    """Run properties and {channel: (volts, channel properties)} of an imposed_flat run."""
    rng = np.random.default_rng(seed)
    n = int(rate * duration)
    t = np.arange(n) / rate
    omega = velocity * k
    y = amplitude * np.cos(omega * t)
    H = h_true(omega, velocity)
    lift = MU * M_PLOWED * G + (H * amplitude * np.exp(1j * omega * t)).real
    lift = lift + 0.01 * rng.standard_normal(n)
    d_front = d_rear = 0.05
    h_rear = CHI * amplitude * np.cos(omega * (t - d_rear / velocity)) + 2e-5 * rng.standard_normal(
        n
    )
    h_front = 2e-5 * rng.standard_normal(n)
    x = (velocity * (t - 1.0)) % 5.0
    lap = np.where(x < velocity * 0.05, 5.0, 0.0)
    lap[t < 1.0] = 0.0
    props = {
        "run_id": run_id,
        "campaign": "testcampaign",
        "scene": "imposed_flat",
        "velocity": velocity,
        "track_length": 5.0,
        "plow_width": 0.145,
        "plow_angle": 45.0,
        "telemeter_front_offset": d_front,
        "telemeter_rear_offset": d_rear,
        "sample_rate": rate,
        "plowed_mass": M_PLOWED,
        "excitation_amplitude": amplitude,
        "excitation_wavenumber": float(k),
    }
    for key in drop:
        props.pop(key)
    cal = {  # name: (volts, slope, offset, unit); telemeters read distance = 0.1 m - h
        "force_a": (lift / 2 / 2.0, 2.0, 0.0, "N"),
        "force_b": (lift / 2 / 2.0, 2.0, 0.0, "N"),
        "stage_command": (y / 1e-3, 1e-3, 0.0, "m"),
        "telemeter_front": (-h_front / 0.01, 0.01, 0.1, "m"),
        "telemeter_rear": (-h_rear / 0.01, 0.01, 0.1, "m"),
        "lap_index": (lap, 1.0, 0.0, "V"),
    }
    channels = {}
    for name, (volts, slope, offset, unit) in cal.items():
        cprops = {
            "wf_increment": 1.0 / rate,
            "wf_start_offset": 0.0,
            "unit_string": "V",
            "calibration_slope": slope,
            "calibration_offset": offset,
            "physical_unit": unit,
        }
        if name.startswith("telemeter"):
            cprops["error_level"] = 10.0
        channels[name] = (np.asarray(volts, dtype=np.float64), cprops)
    return props, channels


def write_imposed_run(path, run_id, k, seed, **kwargs):
    """Write an imposed_flat run as TDMS (data_schema/ACQUISITION.md); `drop` leaves root
    properties out."""
    props, channels = imposed_run(run_id, k, seed, **kwargs)
    objects = [RootObject(properties=props)]
    objects += [
        ChannelObject("daq", name, volts, properties=cprops)
        for name, (volts, cprops) in channels.items()
    ]
    with TdmsWriter(str(path)) as writer:
        writer.write_segment(objects)


def write_imposed_csv(path, run_id, k, seed, **kwargs):
    """Write an imposed_flat run as CSV + JSON sidecar (data_schema/ACQUISITION.md)."""
    props, channels = imposed_run(run_id, k, seed, **kwargs)
    n = len(next(iter(channels.values()))[0])
    table = {"time": np.arange(n) / props["sample_rate"]}
    table.update({name: volts for name, (volts, _) in channels.items()})
    pd.DataFrame(table).to_csv(path, index=False, float_format="%.9g")
    sidecar = dict(props, channels={name: cprops for name, (_, cprops) in channels.items()})
    Path(path).with_suffix(".json").write_text(json.dumps(sidecar, indent=1))


@pytest.fixture(scope="session")
def imposed_runs():
    """The imposed_flat runs of the paper's model: ``write_tdms(path, run_id, k, seed, **kw)``,
    ``write_csv(...)`` (keywords: velocity, rate, duration, amplitude, drop), ``imposed_run(...)``
    (properties and channels unwritten), ``h_true(omega, v, m)`` and the constants ``MU``,
    ``CHI``, ``RHO``, ``B0``, ``C0``, ``V0``, ``G``, ``P``, ``M_PLOWED``, ``VELOCITY``."""
    return SimpleNamespace(
        MU=MU,
        CHI=CHI,
        RHO=RHO,
        B0=B0,
        C0=C0,
        V0=V0,
        G=G,
        P=P,
        M_PLOWED=M_PLOWED,
        VELOCITY=VELOCITY,
        h_true=h_true,
        imposed_run=imposed_run,
        write_tdms=write_imposed_run,
        write_csv=write_imposed_csv,
    )
