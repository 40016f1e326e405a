# reporting.py DIR: page-reporting work items against the floors' stalls, free-memory jumps, steal.
import json, re, sys
d = sys.argv[1]
fl = [json.load(open(f"{d}/floor{c}.json")) for c in (0, 1)]
st = sorted((s['due_ns'], s['late_ns'], c) for c, f in enumerate(fl) for s in f['stalls'])
t0 = fl[0]['stalls'][0]['due_ns'] if fl[0]['stalls'] else 0
# first tick: use mon start instead
mon = [l.split() for l in open(f"{d}/mon.txt")]
t0 = int(mon[0][0])
ws = {}; items = []
for line in open(f"{d}/trace.txt"):
    m = re.search(r'\[(\d+)\] \S+ +([\d.]+): (workqueue_execute_\w+): work struct (\S+): function (\w+)', line)
    if not m or m[5] != 'page_reporting_process': continue
    ts = int(float(m[2]) * 1e9)
    if m[3].endswith('start'): ws[m[1]] = ts
    elif m[1] in ws: items.append((ws.pop(m[1]), ts, int(m[1])))
print("page_reporting_process items (start s, duration ms, cpu; stall ms on the floors overlapping it):")
for a, b, c in items:
    ov = [(round(l/1e6,1), cc) for due, l, cc in st if due <= b and due + l >= a and l >= 2e6]
    print(f"  {(a-t0)/1e9:8.3f} {(b-a)/1e6:7.2f} cpu{c} {ov}")
big = [(due, l, c) for due, l, c in st if l >= 2e6]
inside = sum(1 for due, l, c in big if any(due <= b and due + l >= a for a, b, _ in items))
print(f"stalls >= 2 ms: {len(big)}, overlapping a page-reporting item: {inside}")
tot = sum(l for _, l, _ in big); ov = sum(l for due, l, c in big if any(due <= b and due + l >= a for a, b, _ in items))
print(f"their time {tot/1e6:.0f} ms, of stalls overlapping page reporting {ov/1e6:.0f} ms")
# free pages and refaults over time
def col(row, k):
    for x in row:
        if x.startswith(k + ':'): return int(x.split(':')[1])
prev = None
print("free pages jumps (> 8 MiB in 100 ms), t s, delta MiB:")
for r in mon:
    f = col(r, 'nr_free_pages')
    if prev is not None and abs(f - prev[1]) * 4 / 1024 > 8:
        print(f"  {(int(r[0])-t0)/1e9:8.2f} {(f - prev[1]) * 4 / 1024:+.0f}")
    prev = (r[0], f)
s0 = [int(x.split(':')[1]) for x in mon[0][1:3]]; s1 = [int(x.split(':')[1]) for x in mon[-1][1:3]]
print("steal ticks (10 ms) over the run per cpu:", [b - a for a, b in zip(s0, s1)])
