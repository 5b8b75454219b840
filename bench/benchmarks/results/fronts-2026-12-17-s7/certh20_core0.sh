#!/bin/bash
# certified, heuristic route, K = 20 seeds 0-2, 600 s, core 0 after the K = 25 runs
cd /work/meas/s7/m-c515b1c
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
while pgrep -f "sizes 25" > /dev/null; do sleep 5; done
for s in 0 1 2; do
  echo "start seed $s $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >> ../out/certh20-core0-c515b1c.log
  taskset -c 0 python bench/benchmarks/front_figures.py --part certified-heuristic --sizes 20 --seeds $s --limit 600 --jsonl ../out/certh20-core0-c515b1c.jsonl >> ../out/certh20-core0-c515b1c.out 2>&1
  echo "end seed $s $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >> ../out/certh20-core0-c515b1c.log
done
