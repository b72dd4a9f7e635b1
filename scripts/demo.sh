#!/usr/bin/env bash
# The demo: Critical PRM against uniform, Hybrid PRM, the r_n-only ablation and OMPL on
# held-out 2D narrow-passage worlds, with the shipped models; writes runs/demo/report.md.
source "$(dirname "$0")/env.sh" "ompl"
exec cprm demo "$@"
