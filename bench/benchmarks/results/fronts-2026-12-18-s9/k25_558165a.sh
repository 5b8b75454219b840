#!/bin/bash
# K = 25 exact fronts, 1800 s each (session 9)
cd /work/meas/s9/m-558165a
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
for s in $@; do
  flock /work/meas/core1.lock bash -c "echo \"start seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/exact25-558165a.log; taskset -c 1 python bench/benchmarks/front_figures.py --part exact --sizes 25 --seeds $s --limit 1800 --jsonl ../out/exact25-558165a.jsonl >> ../out/exact25-558165a.out 2>&1; echo \"end seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/exact25-558165a.log"
  sleep 2
done
