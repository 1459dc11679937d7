#!/usr/bin/env bash
# Replicas of `flatmpc serve` behind one nginx (docs/scaling.md):
#   scripts/cluster.sh start  --replicas N --store S --http HOST:PORT --tcp HOST:PORT --dir RUNDIR
#   scripts/cluster.sh reload --dir RUNDIR --store NEW
#   scripts/cluster.sh status --dir RUNDIR
#   scripts/cluster.sh stop   --dir RUNDIR
# The work (a supervisor process, the nginx config, the rolling reload) is in
# scripts/cluster.py; `cluster.sh COMMAND --help` lists each command's options.
set -euo pipefail
exec /usr/bin/python3 "$(dirname "$(readlink -f "$0")")/cluster.py" "$@"
