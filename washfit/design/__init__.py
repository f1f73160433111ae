"""Which runs to do next: Fisher information of the laws and the c/D-optimal choice over a feasible grid."""
