#!/usr/bin/env bash
# The whole test suite, with the ray and ompl extras (their executor and baselines are tested).
source "$(dirname "$0")/env.sh" "test,ray,ompl"
exec python -m pytest "$@"
