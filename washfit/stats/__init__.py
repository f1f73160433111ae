"""Statistics: random-effects pooling (meta-analysis) and the distribution functions it needs."""
