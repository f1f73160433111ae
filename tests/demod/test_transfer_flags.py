"""The loader's QC flags reach the run's row: informational ones as notes, apart from the flags."""

import washfit.io
from washfit.demod.transfer import analyze_run


def test_masked_telemeter_samples_are_noted_in_the_row(rig_file):
    clean = analyze_run(
        washfit.io.read_run(rig_file("clean.tdms", "imposed_flat", duration=6.0)),
        tier="fast",
    )
    ds = washfit.io.read_run(
        rig_file(
            "drop.tdms",
            "imposed_flat",
            duration=6.0,
            dropouts=[("telemeter_rear", 2.0, 2.2)],
        )
    )
    assert "masked_telemeter_rear" in ds.attrs["qc_flags"]
    row = analyze_run(ds, tier="fast")
    assert "masked_telemeter_rear" in row["notes"].split(";")
    assert "masked_telemeter_rear" not in clean["notes"].split(";")
    # Flags carry news: a dropout within tolerance is a note, so the flags are the clean run's.
    assert row["flags"] == clean["flags"] and not any(
        f.startswith("masked") for f in row["flags"].split(";")
    )
    # A dropout is information, not a reason to doubt the numbers: the status is the clean run's.
    assert (row["status"], row["reason"]) == (clean["status"], clean["reason"])
