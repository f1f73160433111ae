"""``washfit simulate CONFIG --out DIR``: write a synthetic campaign with known truth.

Example (regenerates the shipped example campaign)::

    washfit simulate synthetic_data/example_campaign.toml \
        --out synthetic_data/example_campaign --force

A campaign in another lab's layout (names, millivolts, a logbook; see the manual's "bring your
own rig") is written with ``--foreign``::

    washfit simulate synthetic_data/foreign_campaign.toml \
        --out synthetic_data/foreign_campaign --foreign --force

``--out`` must be a new or empty folder unless ``--force`` is given (the runs and truth.json
written there replace files of the same names).
"""

from __future__ import annotations

import sys

EXAMPLE = (
    "washfit simulate synthetic_data/example_campaign.toml --out synthetic_data/example_campaign "
    "--force"
)


def register(subparsers):
    """Add ``washfit simulate`` to the command line."""
    parser = subparsers.add_parser(
        "simulate",
        help="write a synthetic campaign (raw runs + truth.json) from a TOML config",
        description="Simulate the rig's four scenes from a campaign config (TOML) and write the "
        "runs in the rig's own format (TDMS or CSV + JSON) plus truth.json (the constants and, per "
        "run, the exact H, G, chi or sigma).",
        epilog=f"example:\n  {EXAMPLE}",
        formatter_class=__import__("argparse").RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "config", help="campaign config (TOML), e.g. synthetic_data/example_campaign.toml"
    )
    parser.add_argument("--out", required=True, help="output folder (created; must be empty)")
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into a folder that is not empty (files of the same names are replaced)",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="override the config's [campaign] seed"
    )
    parser.add_argument(
        "--run",
        action="append",
        dest="only",
        metavar="RUN_ID",
        help="simulate only this run (repeatable)",
    )
    parser.add_argument(
        "--foreign",
        action="store_true",
        help="write the runs in another lab's layout (TDMS, CSV and .mat in millivolts, with "
        "layout.toml and logbook.csv) instead of the rig's own",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.set_defaults(func=run)


def run(args):
    """Simulate the campaign; return 0, or 2 when --out is not an empty folder (without --force).

    Errors of the config or of the folder are raised as ConfigError / OSError.
    """
    from pathlib import Path

    from washfit.simulate import simulate_campaign

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"washfit simulate: error: {args.out} is a file, not a folder", file=sys.stderr)
        return 2
    held = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    if held and not args.force:
        print(
            f"washfit simulate: error: {args.out} is not empty ({len(held)} entries, e.g. "
            f"{held[0]}): the runs and truth.json written there would replace files of the same "
            "names; choose an empty folder, or add --force",
            file=sys.stderr,
        )
        return 2

    tty = sys.stderr.isatty() and not args.quiet

    def progress(i, n, run_id):
        if tty:
            print(
                f"\r[{i}/{n}] {run_id:<40}", end="" if i < n else "\n", file=sys.stderr, flush=True
            )

    if getattr(args, "foreign", False):
        if args.only:
            print("washfit simulate: error: --foreign writes every run (no --run)", file=sys.stderr)
            return 2
        from washfit.simulate.foreign import write_foreign_campaign

        truth = write_foreign_campaign(args.config, args.out, seed=args.seed)
    else:
        truth = simulate_campaign(
            args.config, args.out, seed=args.seed, only=args.only, progress=progress
        )
    if not args.quiet:
        scenes = {}
        for r in truth["runs"].values():
            scenes[r["scene"]] = scenes.get(r["scene"], 0) + 1
        summary = ", ".join(f"{n} {s}" for s, n in sorted(scenes.items()))
        print(f"wrote {len(truth['runs'])} runs ({summary}) and truth.json to {args.out}")
    return 0
