"""runs.csv to constants.json: the lift-force laws (b, c, omega_c) fitted across a campaign.

The laws are fitted across the campaign's groups and runs, with the sand's run-to-run random
effects (:mod:`washfit.laws.randeff`).
"""
