"""Any value in a sidecar gives a dataset or a WashfitError that names the field, never a crash."""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from washfit.core.errors import WashfitError
from washfit.io import read_run

JSON_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-10, 10),
    st.floats(allow_nan=True, allow_infinity=False),
    st.text(max_size=5),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
)
CHANNEL_KEYS = [
    "calibration_slope",
    "calibration_offset",
    "physical_unit",
    "error_level",
    "wf_increment",
]


@pytest.fixture(scope="module")
def base(rigfiles, tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    path = rigfiles.write_csv_run(folder / "r.csv", "imposed_flat", duration=0.5)
    return path, json.loads(path.with_suffix(".json").read_text())


def _check(path, field):
    try:
        read_run(path)
    except WashfitError as exc:
        assert field in str(exc), (field, str(exc))


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_any_property_value(base, data):
    path, meta = base
    # Every run property of the sidecar (those of rigfiles.default_properties("imposed_flat")).
    key = data.draw(st.sampled_from(sorted(k for k in meta if k != "channels")), label="key")
    value = data.draw(JSON_VALUES, label="value")
    meta = json.loads(json.dumps(meta))
    meta[key] = value
    path.with_suffix(".json").write_text(json.dumps(meta))
    _check(path, key)


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    channel=st.sampled_from(["force_a", "stage_command", "telemeter_rear", "lap_index"]),
    key=st.sampled_from(CHANNEL_KEYS),
    value=JSON_VALUES,
)
def test_any_channel_property_value(base, channel, key, value):
    path, meta = base
    meta = json.loads(json.dumps(meta))
    meta["channels"][channel][key] = value
    path.with_suffix(".json").write_text(json.dumps(meta))
    _check(path, channel)
