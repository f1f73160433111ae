"""One run to one runs.csv row: its clock, lock-in demodulation and transfer functions H, G, chi."""
