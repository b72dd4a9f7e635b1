#!/usr/bin/env bash
# The whole test suite (with the ray extra, whose executor the tests cover).
source "$(dirname "$0")/env.sh" "test,ray"
exec python -m pytest "$@"
