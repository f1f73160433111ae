"""washfit's exceptions survive pickling (process pools and dask return them) unchanged."""

import pickle

import pytest

from washfit.core.errors import RunFormatError, RunSchemaError, SchemaError


@pytest.mark.parametrize(
    "exc",
    [
        RunFormatError("runs/a.tdms", "not a TDMS file", field="lead_in"),
        RunFormatError("runs/b.csv", "no sidecar"),
        SchemaError(["velocity: expected > 0, found -1", "scene: unknown 'x'"], source="c.tdms"),
        RunSchemaError("d.tdms", ["sample_rate: expected > 0, found 0"]),
    ],
    ids=lambda e: type(e).__name__,
)
def test_pickle_round_trip_keeps_message_and_fields(exc):
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc)
    assert str(back) == str(exc)
    for attr in ("path", "field", "problems", "source"):
        assert getattr(back, attr, None) == getattr(exc, attr, None)
