# spread.py DIR...: stalls on one vCPU vs both at once, and the wall-clock instants of those >= 5 ms.
import json, sys, time
for d in sys.argv[1:]:
    fl = [json.load(open(f"{d}/floor{c}.json")) for c in (0, 1)]
    out = {}
    for thr in (1e6, 2e6, 5e6, 10e6):
        single = both = 0
        for c in (0, 1):
            for s in fl[c]['stalls']:
                if s['late_ns'] < thr: continue
                a, b = s['due_ns'], s['due_ns'] + s['late_ns']
                # the other CPU's stall overlapping at least half of this one
                ov = max((min(b, o['due_ns'] + o['late_ns']) - max(a, o['due_ns']) for o in fl[1 - c]['stalls']), default=0)
                if ov >= 0.5 * (b - a): both += 1
                else: single += 1
        out[f">={thr/1e6:.0f}ms"] = f"{single} one CPU, {both} both"
    print(d, out)
off = time.time() - time.clock_gettime(time.CLOCK_MONOTONIC)
for d in sys.argv[1:]:
    fl = [json.load(open(f"{d}/floor{c}.json")) for c in (0, 1)]
    st = sorted((s['due_ns'], s['late_ns'], c) for c, f in enumerate(fl) for s in f['stalls'] if s['late_ns'] >= 5e6)
    print(d, "stalls >= 5 ms (UTC, ms, cpu):", ' '.join(f"{time.strftime('%H:%M:%S', time.gmtime(off + due/1e9))}.{int((off+due/1e9)%1*10)}/{l/1e6:.0f}/{c}" for due, l, c in st))
