#!/usr/bin/env bash
# probe.sh MODE(on|off) DURATION_S OUTDIR: two bare floor timers (`supervisor ecu floor`), one pinned
# to each of CPU 0 and 1 at SCHED_FIFO 53, with the guest's DAMON kdamond 0 in state MODE (restored
# to its state before by a trap, also on failure); ftrace records kthreads' on-CPU time and workqueue items,
# mon.py samples /proc/stat and /proc/vmstat every 100 ms. Run as root under /work/bin/quiet.
set -u
MODE=$1; DUR=$2; OUT=$3; mkdir -p $OUT
K=/sys/kernel/mm/damon/admin/kdamonds/0
T=/sys/kernel/tracing
EXE=${EXE:-target/release/supervisor}
WAS=$(cat $K/state); CLOCK=$(grep -o '\[.*\]' $T/trace_clock | tr -d '[]'); BUF=$(cat $T/buffer_size_kb | cut -d' ' -f1); ON=$(cat $T/tracing_on)
restore() { echo $WAS > $K/state 2>/dev/null; echo > $T/set_event; echo 0 > $T/events/sched/sched_switch/filter; echo $CLOCK > $T/trace_clock; echo $BUF > $T/buffer_size_kb; echo $ON > $T/tracing_on; echo "[exp] DAMON restored: $(cat $K/state)" >&2; }
trap restore EXIT INT TERM
if [ "$MODE" = off ]; then echo off > $K/state; fi
echo "[exp] $(date -u +%T) DAMON $(cat $K/state) load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
echo 0 > $T/tracing_on; echo > $T/trace; echo mono > $T/trace_clock; echo 8192 > $T/buffer_size_kb
echo > $T/set_event
echo 'prev_comm ~ "kdamond*" || next_comm ~ "kdamond*" || prev_comm ~ "kcompactd*" || next_comm ~ "kcompactd*" || prev_comm == "khugepaged" || next_comm == "khugepaged" || prev_comm ~ "kswapd*" || next_comm ~ "kswapd*"' > $T/events/sched/sched_switch/filter
echo 1 > $T/events/sched/sched_switch/enable
echo 1 > $T/events/workqueue/workqueue_execute_start/enable
echo 1 > $T/events/workqueue/workqueue_execute_end/enable
echo 1 > $T/tracing_on
python3 "$(dirname "$0")/mon.py" $OUT/mon.txt $((DUR+3)) &
MON=$!
for c in 0 1; do COSIM_SCHED=fifo:53 COSIM_CPUS=$c $EXE ecu floor --duration-s $DUR > $OUT/floor$c.json & eval P$c=$!; done
wait $P0 $P1 $MON
echo 0 > $T/tracing_on
cat $T/trace > $OUT/trace.txt
echo "[exp] $(date -u +%T) done" >&2
