#!/bin/bash
# certified (auto: two-phase + fill at K = 20) seeds 0-2, 600 s, core 1 after the exact K = 20 runs
cd /work/meas/s7/m-c515b1c
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
while pgrep -f k20_core1.sh > /dev/null; do sleep 5; done
for s in 0 1 2; do
  flock /work/meas/core1.lock bash -c "echo \"start seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/cert20-c515b1c.log; taskset -c 1 python bench/benchmarks/front_figures.py --part certified --sizes 20 --seeds $s --limit 600 --jsonl ../out/cert20-c515b1c.jsonl >> ../out/cert20-c515b1c.out 2>&1; echo \"end seed $s \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/cert20-c515b1c.log"
done
