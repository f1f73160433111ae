"""The designed runs as a campaign config: a TOML file that `washfit simulate` and an operator read.

Each run is a ``[[run]]`` table with every field explicit (the simulator snaps nothing in
``[[run]]``: the excitation and record length are the design's own, between lap harmonics on whole
laps), preceded by comments in the operator's words: what to set on the rig, why this run, and
what it buys. ``[truth]`` holds the campaign's fitted constants: the simulator needs a truth, the
rig ignores it.
"""

from __future__ import annotations

import math

from washfit.records import schema

__all__ = ["config_text", "run_id", "run_ids"]


def run_id(i, row, prefix="DZ"):
    """A campaign-unique run_id naming the run's order and setting.

    E.g. ``DZ03-IF-M1.50-v1.20-k012.21``.

    The scene's tag is its run_id prefix in the scene registry (``simulate.run_id_prefix``).
    """
    tag = schema.scene(row["scene"]).simulate.get("run_id_prefix", row["scene"])
    return (
        f"{prefix}{i + 1:02d}-{tag}-M{row['plowed_mass']:.2f}-v{row['velocity']:.2f}"
        f"-k{row['wavenumber']:06.2f}"
    )


def run_ids(runs, prefix="DZ"):
    """The run_ids of a design's runs, in their order (:func:`run_id`)."""
    rows = runs.reset_index(drop=True).iterrows()
    return [run_id(i, row, prefix) for i, (_, row) in enumerate(rows)]


def _num(x):
    """A TOML float that reads back to the same double."""
    return repr(float(x))


def _evidence_lines(row):
    """The run's role, where it lies against the fitted runs, its amplitude and the laws'
    prediction (the columns washfit.design.evidence adds; nothing when they are absent)."""
    lines = []
    if row.get("role") == "test":
        lines.append(
            f"#   a test run ({row.get('test_point') or 'onset'}: v near v_c, <M> = m/mu, omega "
            "near k* v): the laws' prediction where the target is decided is put to the test"
        )
    if isinstance(row.get("region_verdict"), str) and row["region_verdict"]:
        lines.append(
            "#   inside the runs the laws were fitted on"
            if row["region_verdict"] == "inside"
            else f"#   OUTSIDE the runs the laws were fitted on: {row['region_verdict']}"
        )
    scale = float(row.get("amplitude_scale", 1.0) or 1.0)
    if scale < 1:
        lines.append(
            f"#   stage amplitude lowered to {scale:.2f} of the one asked, so that the lift stays "
            "within the force sensors' range"
        )
    if "pred_re" in row and "run_stderr" in row:
        sym = "G" if "G" in schema.scene(row["scene"]).ratios else "H"
        lines.append(
            f"#   the laws predict {sym} = {row['pred_re']:.4g} {row['pred_im']:+.4g}i N/m "
            f"(model 1 sigma {row['pred_stderr_re']:.2g}, {row['pred_stderr_im']:.2g}; "
            f"this run's {row['run_stderr']:.2g} a component)"
        )
    return lines


def _run_comment(i, n, row, targets, track_length):
    f = row["omega"] / (2 * math.pi)
    lines = [
        (
            f"# run {i + 1} of {n}: {row['scene']}, v = {row['velocity']:g} m/s, "
            f"<M> = {row['plowed_mass']:g} kg of sand in front of the blade"
        )
    ]
    if schema.scene(row["scene"]).simulate.get("whole_laps"):
        j, j1 = int(row["harmonic_j"]), int(row["harmonic_j_next"])
        lines.append(
            f"#   stage: omega = {row['omega']:.4f} rad/s ({f:.4f} Hz, period {1 / f:.3f} s, "
            f"{row['omega_over_omega_c']:.2f} omega_c), k = {row['wavenumber']:.4f} 1/m"
        )
        lines.append(
            f"#   between lap harmonics j = {j} and {j1} (2 pi j / {track_length:g} m), "
            f"{row['harmonic_distance']:.0f} frequency resolutions from the nearest"
        )
    else:
        lines.append(
            f"#   shaped ripple: track mode j = {int(row['harmonic_j'])}, k = "
            f"{row['wavenumber']:.4f} 1/m, omega = {row['omega']:.4f} rad/s ({f:.4f} Hz)"
        )
    lines.append(
        f"#   record: {int(row['n_laps'])} whole laps = {row['duration']:.2f} s, "
        f"{int(row['n_periods'])} excitation periods"
    )
    lines += _evidence_lines(row)
    buys = ", ".join(
        f"{t} stderr -> {row[f'{t}_stderr_after']:.4g} {u['unit']}"
        for t, u in targets.items()
        if f"{t}_stderr_after" in row
    )
    if buys:
        lines.append(f"#   with this run and those above: {buys}")
    return lines


def config_text(
    runs,
    targets,
    constants,
    name="next_runs",
    seed=0,
    track_length=5.0,
    sample_rate=100.0,
    amplitude=0.002,
    ripple_amplitude=0.001,
    fmt="tdms",
    header=(),
):
    """The TOML text of a designed campaign.

    Parameters
    ----------
    runs : pandas.DataFrame
        The chosen runs (``washfit.design.optimal.plan(...)["runs"]``): scene, velocity [m s-1],
        plowed_mass [kg], omega [rad s-1], wavenumber [m-1], omega_over_omega_c, n_laps,
        n_periods, duration [s], harmonic_distance, harmonic_j, harmonic_j_next and
        ``<target>_stderr_after``.
    targets : dict
        ``plan(...)["targets"]``: name -> {"value", "stderr_now", "stderr_after", "unit"}.
    constants : dict
        Fitted constants mu, chi, B0, C0, v0, rho (the simulator's truth). [their units]
    name : str
        Campaign name.
    seed : int
        Simulator seed.
    track_length : float
        Track length L. [m]
    sample_rate : float
        DAQ rate. [Hz]
    amplitude : float
        Stage amplitude A_y (scenes whose registry ``simulate.amplitude`` is "amplitude"). [m]
    ripple_amplitude : float
        Ripple amplitude A_h (those whose is "ripple_amplitude"). [m]
    fmt : {"tdms", "csv"}
        File format the simulator writes.
    header : sequence of str
        Extra comment lines for the top (the command, the noise model).

    Returns
    -------
    str
        The config; ``washfit.simulate.config.load_config`` reads it back.
    """
    out = [f"# {len(runs)} runs designed by `washfit design` for the campaign's next session."]
    for t, e in targets.items():
        n_test = int((runs["role"] == "test").sum()) if "role" in runs else 0
        line = (
            f"# target {t} = {e['value']:.5g} {e['unit']}: predicted stderr now "
            f"{e['stderr_now']:.4g}, after these runs {e['stderr_after']:.4g} {e['unit']}"
        )
        if n_test:
            line = (
                f"# target {t} = {e['value']:.5g} {e['unit']}: predicted stderr now "
                f"{e['stderr_now']:.4g}, after the {len(runs) - n_test} runs chosen "
                f"{e['stderr_after_precision']:.4g}, with the {n_test} test runs too "
                f"{e['stderr_after']:.4g} {e['unit']} (if the laws hold at the onset)"
            )
        out.append(line)
    out += [f"# {h}" for h in header]
    total = float(runs["duration"].sum())
    out += [
        f"# total recording time {total:.0f} s ({total / 60:.1f} min), not counting set-up.",
        "# Simulate them with: washfit simulate THIS_FILE --out DIR",
        "",
        "[campaign]",
        f'name = "{name}"',
        f"seed = {int(seed)}",
        "",
        "[truth]   # the campaign's fitted constants: the simulator's truth; the rig ignores this",
    ]
    for k, unit in (
        ("mu", "1"),
        ("chi", "1"),
        ("B0", "kg m-1 s-1"),
        ("C0", "m2 kg-1"),
        ("v0", "m s-1"),
        ("rho", "kg m-2"),
    ):
        out.append(f"{k} = {_num(constants[k])}   # [{unit}]")
    out += [
        "",
        "[rig]",
        f"track_length = {_num(track_length)}   # [m]",
        "",
        "[defaults]",
        f"sample_rate = {_num(sample_rate)}   # [Hz]",
        f'format = "{fmt}"',
        "",
    ]
    for i, row in runs.reset_index(drop=True).iterrows():
        out += _run_comment(i, len(runs), row, targets, track_length)
        # which amplitude a scene takes: the registry's simulate.amplitude ([defaults] key)
        key = schema.scene(row["scene"]).simulate.get("amplitude", "amplitude")
        amp = ripple_amplitude if key == "ripple_amplitude" else amplitude
        # a run lowered to keep its lift within the sensors' range (design.evidence)
        amp *= float(row.get("amplitude_scale", 1.0) or 1.0)
        out += [
            "[[run]]",
            f'run_id = "{run_id(i, row)}"',
            f'scene = "{row["scene"]}"',
            f"velocity = {_num(row['velocity'])}   # [m s-1]",
            f"plowed_mass = {_num(row['plowed_mass'])}   # [kg]",
            f"wavenumber = {_num(row['wavenumber'])}   # [m-1]",
            f"duration = {_num(row['duration'])}   # [s]",
            f"amplitude = {_num(amp)}   # [m]",
            "",
        ]
    return "\n".join(out)
