#!/usr/bin/env bash
# The whole test suite: lint (ruff), types (mypy), then pytest, with the ray and ompl
# extras (their executor and baselines are tested). Fails on the first that fails.
source "$(dirname "$0")/env.sh" "test,ray,ompl"
ruff check src tests benchmarks
mypy
exec python -m pytest "$@"
