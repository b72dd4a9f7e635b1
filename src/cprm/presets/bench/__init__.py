"""Benchmark presets for `cprm bench --preset NAME` (see ``cprm.bench``)."""
