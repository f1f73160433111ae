"""Which runs to do next: the laws' Fisher information, c/D-optimal choice over a feasible grid."""
