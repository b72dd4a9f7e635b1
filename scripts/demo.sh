#!/usr/bin/env bash
# The demo: generate a 2D narrow-passage world, plan in it, write demo_out/{world.json,result.json,plan.png}.
source "$(dirname "$0")/env.sh" ""
exec cprm demo --out-dir demo_out "$@"
