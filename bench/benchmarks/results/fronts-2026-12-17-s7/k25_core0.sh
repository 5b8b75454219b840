#!/bin/bash
# K = 25 exact fronts, seeds 0-2, 1800 s each, on core 0
cd /work/meas/s7/m-09deda1
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
for s in 0 1 2; do
  echo "start seed $s $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >> ../out/exact25-core0-09deda1.log
  taskset -c 0 python bench/benchmarks/front_figures.py --part exact --sizes 25 --seeds $s --limit 1800 --jsonl ../out/exact25-core0-09deda1.jsonl >> ../out/exact25-core0-09deda1.out 2>&1
  echo "end seed $s $(date +%T) load $(cut -d' ' -f1-3 /proc/loadavg)" >> ../out/exact25-core0-09deda1.log
done
