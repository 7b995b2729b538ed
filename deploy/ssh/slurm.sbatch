#!/bin/bash
# Slurm batch script for `sparsecast-remote --slurm`. remote-job.sh submits
# it with sbatch's --ntasks (the render ranks + 1) and --time, and passes the
# job's values as its arguments, unchanged:
#
#   DIR RELAY RENDER_NODE ADDRESS [RELAY OPTIONS...]
#
# the job directory (on a shared file system: home), the two programs, the
# address the relay is to listen on (empty: the node's first) and the
# relay's --scene=/--dataset= options. Copy this file and pass
# --slurm-template to add a partition, an account or module loads; keep
# reading the values from "$@" (nothing is filled into the file).
#SBATCH --job-name=sparsecast
set -euo pipefail

dir=$1 relay=$2 render_node=$3 address=$4
shift 4
# The relay (rank 0) runs on the allocation's first node, so the tunnel ends
# there: it listens on that node's cluster address, which the front end can
# reach but the outside cannot (--allow-remote says so explicitly); the token
# is still required, and the launcher reads it over ssh from $dir (home).
[ -n "$address" ] || address="$(hostname -I | awk '{print $1}')"
exec mpirun -n 1 "$relay" --state-dir="$dir" --listen="$address:0" --allow-remote "$@" \
    : -n $((SLURM_NTASKS - 1)) "$render_node"
