#!/bin/bash
# K = 20 exact fronts, seeds 0-4, 600 s each, one seed per lock slot
cd /work/meas/s7/m-09deda1
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
for s in 0 1 2 3 4; do
  flock /work/meas/core1.lock bash -c "echo \"queued/start seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/exact20-09deda1.log; taskset -c 1 python bench/benchmarks/front_figures.py --part exact --sizes 20 --seeds $s --limit 600 --jsonl ../out/exact20-09deda1.jsonl >> ../out/exact20-09deda1.out 2>&1; echo \"end seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/exact20-09deda1.log"
  sleep 5
done
