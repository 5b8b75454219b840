#!/bin/bash
# K = 20 exact fronts, seeds 0-4, 600 s each, one seed per lock slot (session 8)
cd /work/meas/s8/m-b06ab0b
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
for s in 0 1 2 3 4; do
  flock /work/meas/core1.lock bash -c "echo \"start seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/exact20-b06ab0b.log; taskset -c 1 python bench/benchmarks/front_figures.py --part exact --sizes 20 --seeds $s --limit 600 --jsonl ../out/exact20-b06ab0b.jsonl >> ../out/exact20-b06ab0b.out 2>&1; echo \"end seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/exact20-b06ab0b.log"
  sleep 2
done
