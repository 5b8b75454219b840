#!/bin/bash
# K = 15 two-phase (forced) against pareto-dp, seeds 0-2 (session 8)
cd /work/meas/s8/m-266534d
source /work/venvs/main/bin/activate
export PYTHONPATH=$PWD OMP_NUM_THREADS=1
flock /work/meas/core1.lock bash -c "echo \"start \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/small15-266534d.log; taskset -c 1 python bench/benchmarks/front_figures.py --part small --sizes 15 --seeds 0-2 --limit 1800 --jsonl ../out/small15-266534d.jsonl >> ../out/small15-266534d.out 2>&1; echo \"end \$(date +%T) load \$(cut -d' ' -f1-3 /proc/loadavg)\" >> ../out/small15-266534d.log"
