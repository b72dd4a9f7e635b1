#!/usr/bin/env bash
# The whole test suite.
source "$(dirname "$0")/env.sh" "test"
exec python -m pytest "$@"
