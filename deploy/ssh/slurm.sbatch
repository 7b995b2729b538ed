#!/bin/bash
# Slurm template for `sparsecast-remote --slurm`. remote-job.sh fills in the
# @...@ fields; copy this file and pass --slurm-template to add a partition,
# an account or module loads.
#SBATCH --job-name=sparsecast
#SBATCH --ntasks=@RANKS@
#SBATCH --time=@MINUTES@
set -euo pipefail

# The relay (rank 0) runs on the allocation's first node, so the tunnel ends
# there: it listens on that node's cluster address, which the front end can
# reach but the outside cannot (--allow-remote says so explicitly); the token
# is still required, and the launcher reads it over ssh from @DIR@ (home).
# --relay-address picks another address of the node.
address="@ADDRESS@"
[ -n "$address" ] || address="$(hostname -I | awk '{print $1}')"
scene=()
[ -n "@SCENE@" ] && scene=(--scene "@SCENE@")
[ -n "@DATASET@" ] && scene+=(--dataset "@DATASET@")
exec mpirun -n 1 "@RELAY@" --state-dir "@DIR@" --listen "$address:0" --allow-remote "${scene[@]}" \
    : -n $((SLURM_NTASKS - 1)) "@RENDER_NODE@"
