# analyze.py DIR: per-CPU stall counts of the two floors, coincidences, what ran during each stall.
# analyze.py DIR: stalls of the two pinned floors, coincidences, spacing, what ran then.
import json, sys, re, collections
d = sys.argv[1]
fl = [json.load(open(f"{d}/floor{c}.json")) for c in (0, 1)]
def q(j, p):
    tgt = max(1, int(-(-p * j['wakeups'] // 1))); seen = 0
    for i, n in enumerate(j['buckets']):
        seen += n
        if seen >= tgt:
            return min(i + 1 if i < 1024 else 1024 << (i - 1024), j['max_late_ns'] / 1e3)
t0 = min(s['due_ns'] for f in fl for s in f['stalls']) if any(f['stalls'] for f in fl) else 0
# trace: kdamond on-cpu intervals and workqueue items (mono clock seconds)
kd = collections.defaultdict(list); wq = []; start = {}; wstart = {}
for line in open(f"{d}/trace.txt"):
    m = re.search(r'\[(\d+)\] \S+ +([\d.]+): (\w+): (.*)', line)
    if not m: continue
    cpu, ts, ev, rest = int(m[1]), int(float(m[2]) * 1e9), m[3], m[4]
    if ev == 'sched_switch':
        pc = re.search(r'prev_comm=(.*?) prev_pid', rest)[1]; nc = re.search(r'next_comm=(.*?) next_pid', rest)[1]
        if pc in start and start[pc][0] == cpu:
            kd[pc].append((cpu, start.pop(pc)[1], ts))
        if nc.startswith(('kdamond', 'kcompactd', 'khugepaged', 'kswapd')):
            start[nc] = (cpu, ts)
    elif ev == 'workqueue_execute_start':
        wstart[cpu] = (ts, rest.split('function ')[-1])
    elif ev == 'workqueue_execute_end' and cpu in wstart:
        s, fn = wstart.pop(cpu); wq.append((cpu, s, ts, fn))
for name, iv in kd.items():
    durs = sorted((b - a for _, a, b in iv), reverse=True)
    print(f"{name}: {len(iv)} on-CPU intervals, {sum(durs)/1e6:.1f} ms in all, longest {[round(x/1e6,2) for x in durs[:8]]} ms")
wl = collections.defaultdict(lambda: [0, 0, 0])
for c, a, b, fn in wq:
    w = wl[fn]; w[0] += 1; w[1] += b - a; w[2] = max(w[2], b - a)
print("work items by longest:", sorted(((round(v[2]/1e6, 2), k, v[0]) for k, v in wl.items()), reverse=True)[:6])
for c, f in enumerate(fl):
    j = f['jitter']; st = f['stalls']
    big = [s for s in st if s['late_ns'] >= 2e6]
    print(f"CPU {c}: wakeups {j['wakeups']} p50 {q(j,.5)} p99 {q(j,.99)} p99.9 {q(j,.999)} max {j['max_late_ns']/1e3:.0f} us; stalls >=1 ms {len(st)}, >=2 ms {len(big)}, >=5 ms {sum(s['late_ns']>=5e6 for s in st)}")
def overl(a, b): return a['due_ns'] <= b['due_ns'] + b['late_ns'] and b['due_ns'] <= a['due_ns'] + a['late_ns']
both = [(a, b) for a in fl[0]['stalls'] for b in fl[1]['stalls'] if overl(a, b)]
print(f"stalls overlapping on both CPUs: {len(both)}")
def ran(cpu, a, b):
    out = []
    for name, iv in kd.items():
        ov = sum(max(0, min(y, b) - max(x, a)) for c, x, y in iv if c == cpu)
        if ov: out.append(f"{name} {ov/1e6:.2f} ms")
    for c, x, y, fn in wq:
        if c == cpu and min(y, b) - max(x, a) > 0: out.append(f"wq {fn} {(min(y,b)-max(x,a))/1e6:.2f} ms")
    return out
print("stalls >= 2 ms (t from the first stall, s; CPU; ms; what ran on that CPU during it):")
ev = sorted((s['due_ns'], c, s['late_ns']) for c, f in enumerate(fl) for s in f['stalls'] if s['late_ns'] >= 2e6)
for due, c, late in ev:
    print(f"  t={(due-t0)/1e9:8.3f} cpu{c} {late/1e6:6.1f} ms  {ran(c, due, due+late)}")
# how much of all stall time had kdamond on that CPU
tot = ovk = 0
for c, f in enumerate(fl):
    for s in f['stalls']:
        a, b = s['due_ns'], s['due_ns'] + s['late_ns']; tot += b - a
        ovk += sum(max(0, min(y, b) - max(x, a)) for cc, x, y in kd.get('kdamond.0', []) if cc == c)
print(f"stall time {tot/1e6:.1f} ms, of which kdamond.0 on the stalled CPU {ovk/1e6:.1f} ms")
