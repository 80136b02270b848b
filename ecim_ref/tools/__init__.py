"""Benchmarks that print their figures (bench) and the rsl_rl cross-check (rslrl). Not part of the
paper's method."""
