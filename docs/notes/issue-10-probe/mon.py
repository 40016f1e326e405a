# Samples per-CPU steal, selected vmstat counters and kdamond CPU time every 100 ms (CLOCK_MONOTONIC).
import time, sys, os
out = open(sys.argv[1], 'w'); dur = float(sys.argv[2])
kd = open('/sys/kernel/mm/damon/admin/kdamonds/0/pid').read().strip()
keys = ('workingset_refault_file','pgactivate','nr_free_pages','pgfault','pgmajfault','nr_file_pages','pgsteal_proactive','pgscan_proactive','compact_stall','thp_collapse_alloc','nr_isolated_file','pgrotated','nr_unevictable','nr_mlock')
end = time.clock_gettime(time.CLOCK_MONOTONIC) + dur
while True:
    t = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
    if t/1e9 > end: break
    st = [l.split() for l in open('/proc/stat') if l.startswith('cpu')]
    steal = ' '.join(f"{s[0]}:{s[8]}" for s in st[1:])
    vm = dict(l.split() for l in open('/proc/vmstat'))
    try:
        f = open(f'/proc/{kd}/stat').read().rsplit(')',1)[1].split()
        kdt = int(f[11]) + int(f[12])
    except Exception: kdt = -1
    out.write(f"{t} {steal} kd:{kdt} " + ' '.join(f"{k}:{vm.get(k,'-')}" for k in keys) + "\n")
    time.sleep(0.1)
