"""The scene registry (data_schema/scenes.json): its API, its checks, and a toy scene added to it.

What adding a scene touches, as found by :func:`test_a_toy_scene_needs_only_the_registry`:

- ``data_schema/scenes.json``: one entry (a copy of imposed_flat's, renamed ``toy_stage``, feeding
  only the per-run transfer stage). Nothing else in washfit changes for a run of it to be
  simulated (with an existing generator), written, read, validated against both schemas (the
  scene enum and its required properties and variables come from the registry), and analysed by
  the transfer route into H; the campaign's stability inputs and the laws' χ selection follow the
  scene's ``stages`` and ``ratios``.
- Beyond the registry, a scene with new physics needs: a generator in ``washfit.simulate.scenes``
  (and its name in the ``generator`` enum of ``scenes.schema.json``); a new per-run analysis, a
  ``route`` and its code in ``washfit.demod.transfer.analyze_run``; a new stage, its name in the
  ``stages`` enum and the stage's code reading :func:`washfit.records.schema.scenes_feeding`. The
  report's figures are the paper's figures of the four shipped scenes and select their rows by
  scene name; the rig files of tests/conftest.py write an unknown scene's run with imposed_flat's
  signals.
"""

import copy
import json

import numpy as np
import pandas as pd
import pytest

from washfit.campaign.runner import stability_inputs
from washfit.core.errors import RunSchemaError, SchemaError
from washfit.demod import transfer
from washfit.io import read_run
from washfit.records import schema
from washfit.simulate import simulate_run, write_simulated_run
from washfit.simulate.config import load_config

SHIPPED = ("imposed_flat", "rippled_horizontal", "free_growth", "free_flat")


def _registry_with(tmp_path, **scenes):
    doc = json.loads((schema.SCHEMA_DIR / "scenes.json").read_text(encoding="utf-8"))
    doc["scenes"].update(scenes)
    path = tmp_path / "scenes.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _toy():
    doc = json.loads((schema.SCHEMA_DIR / "scenes.json").read_text(encoding="utf-8"))
    toy = copy.deepcopy(doc["scenes"]["imposed_flat"])
    toy.update(
        description="toy: imposed_flat under another name, feeding only the per-run stage",
        ratios=["H"],
        stages=["transfer"],
    )
    toy["simulate"]["run_id_prefix"] = "TOY"
    return toy


def test_the_registry_is_what_the_schemas_and_api_say(rigfiles):
    assert schema.scene_names() == SHIPPED == schema.SCENES
    assert schema.load_schema("run_properties")["properties"]["scene"]["enum"] == list(SHIPPED)
    imposed = schema.scene("imposed_flat")
    assert (imposed.rig, imposed.route, imposed.reference, imposed.time_channel) == (
        "stage",
        "transfer",
        "plow_height",
        "stage_command",
    )
    assert schema.scene("rippled_horizontal").reference == "bed_ahead"
    assert not schema.scene("free_flat").excited and schema.scene("free_growth").excited
    assert schema.scenes_feeding("stability") == ("free_growth", "free_flat")
    assert schema.scenes_feeding("gcheck") == ("rippled_horizontal",)
    assert schema.scenes_yielding("chi") == ("imposed_flat",)
    assert schema.scenes_routed("transfer") == ("imposed_flat", "rippled_horizontal")
    assert schema.scene_variables("free_flat") == [
        "plow_height",
        "angle",
        "bed_ahead",
        "bed_behind",
    ]
    with pytest.raises(KeyError, match="unknown scene 'nope'.*imposed_flat"):
        schema.scene("nope")
    # each scene's required properties reach the run properties' validation
    props = rigfiles.default_properties("free_flat")
    del props["arm_length"]
    assert schema.property_problems(props) == [
        "property 'arm_length': expected present (needed by scene 'free_flat'), found missing"
    ]


@pytest.mark.parametrize(
    ("field", "value", "says"),
    [
        ("channels", ["force_a", "laser_x"], "unknown channel 'laser_x'"),
        ("variables", ["lift", "torque"], "unknown variable 'torque'"),
        ("reference", "bed_ahead", "reference: 'bed_ahead' is not one of its variables"),
        ("route", "magic", "'magic' is not one of"),
    ],
)
def test_a_bad_registry_is_refused_naming_file_and_field(tmp_path, field, value, says):
    bad = _toy()
    bad[field] = value
    path = _registry_with(tmp_path, toy_stage=bad)
    with pytest.raises(SchemaError) as err, schema.use_scene_registry(path):
        pass
    text = str(err.value)
    assert str(path) in text and says in text and "toy_stage" in text
    assert schema.scene_names() == SHIPPED  # the shipped registry is back in use


TOY_PROPERTIES = {"plowed_mass": 0.58, "excitation_amplitude": 1e-3, "excitation_wavenumber": 20.0}


def test_a_toy_scene_needs_only_the_registry(rig_file, rigfiles, tmp_path):
    raw = rig_file("toy.tdms", "toy_stage", duration=6.0, noise=1e-4, seed=3, **TOY_PROPERTIES)
    twin = rig_file("twin.tdms", "imposed_flat", duration=6.0, noise=1e-4, seed=3)
    with pytest.raises(RunSchemaError, match="toy_stage"):
        read_run(raw)  # not a scene of the shipped registry
    with schema.use_scene_registry(_registry_with(tmp_path, toy_stage=_toy())):
        assert "toy_stage" in schema.load_schema("run_properties")["properties"]["scene"]["enum"]
        ds = read_run(raw)
        assert schema.dataset_problems(ds) == []
        row = transfer.analyze_run(ds, tier="fast")
        ref = transfer.analyze_run(read_run(twin), tier="fast")
        truth = rigfiles.transfer_truth(rigfiles.default_properties("toy_stage", **TOY_PROPERTIES))
        assert row["status"] == ref["status"] != "failed", row["reason"]
        # the same signals as the imposed_flat twin: the same H, within its error of the truth
        assert (row["H_re"], row["H_im"]) == (ref["H_re"], ref["H_im"])
        assert abs(complex(row["H_re"], row["H_im"]) - truth["H"]) < 4 * row["H_stderr"]
        assert np.isnan(row["chi"]) and np.isfinite(ref["chi"])  # chi is not among its ratios
        # the campaign's stages select by the registry: a toy row feeds neither stability's
        # plow masses nor the laws' chi
        table = pd.DataFrame(
            [
                {"scene": "toy_stage", "plow_mass": 7.0, "velocity": 0.3, "wavenumber": 20.0},
                {"scene": "free_flat", "plow_mass": 0.25, "velocity": 1.0, "wavenumber": np.nan},
            ]
        )
        assert 7.0 not in stability_inputs(table)["plow_masses"]
        # and the simulator makes one from the registry's simulate entry
        cfg = load_config(
            {
                "campaign": {"name": "toy", "seed": 1},
                "group": [
                    {
                        "scene": "toy_stage",
                        "velocity": 0.3,
                        "plowed_mass": 0.58,
                        "wavenumbers": [20.0],
                        "format": "csv",
                    }
                ],
            }
        )
        run = simulate_run(cfg.runs[0], cfg)
        assert run.spec.run_id.startswith("TOY-") and run.properties["scene"] == "toy_stage"
        files = write_simulated_run(run, tmp_path / "sim")
        sim = transfer.analyze_run(read_run(files[0]), tier="fast")
        assert sim["status"] in ("ok", "warn") and np.isfinite(sim["H_re"])
    assert schema.scene_names() == SHIPPED
