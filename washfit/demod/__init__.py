"""One run to one runs.csv row: its clock, lock-in demodulation and the transfer functions H, G, chi."""
