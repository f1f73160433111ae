"""runs.csv to constants.json: the lift-force laws (b, c, omega_c) fitted across a campaign, with random effects."""
