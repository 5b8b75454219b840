#!/bin/bash
# exact fronts at commit 4788e40 (session 9): kx.sh K LIMIT CORE SEEDS...; one run per lock slot on core 1
k=$1; lim=$2; core=$3; shift 3
cd /work/meas/s9/m-4788e40
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
tag=exact$k-4788e40-core$core
for s in $@; do
  flock /work/meas/core$core.lock bash -c "echo \"start seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/$tag.log; taskset -c $core python bench/benchmarks/front_figures.py --part exact --sizes $k --seeds $s --limit $lim --jsonl ../out/$tag.jsonl >> ../out/$tag.out 2>&1; echo \"end seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/$tag.log"
  sleep 2
done
