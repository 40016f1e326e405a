#!/usr/bin/env bash
# Measures the iceoryx2 0.10 Zenoh link ("tunnel") on the unchanged ECUs against zenoh used
# directly under the port seam (`run --host`, an agent on host B), on the same loops, with the
# same binary, in the same namespace-hosts, one after the other: two namespace-hosts (each its
# own network and mount namespace with a private /dev/shm and /tmp, joined by a veth pair
# 10.77.0.1/24 - 10.77.0.2/24, as supervisor/src/bench/netns.rs builds them), the supervisor and
# the plant and disturbance ECUs in host A, the controller ECU in host B.
#
# Tunnel arm: one tunnel process per host; the controller is an external `command` that enters
# host B and runs the built-in `supervisor ecu controller`, so the ECU code is unchanged and each
# side uses iceoryx2 shared memory only (the tunnel carries it across). The tunnels are stopped
# before the direct arm, so their polling does not load it.
# Direct arm (needs a binary built with `--features supervisor/hosts`): `supervisor agent` in
# host B, `run --host ROLE=tcp/10.77.0.2:7447 --listen tcp/10.77.0.1:7448` in host A.
#
# Loops, per arm: Sc2 lockstep (18,000 steps, `ga` on host B; trace `cmp` with `--in-process`),
# the `bench hosts` lockstep scenario (LS_STEPS steps, `pid` on host B) and its realtime scenario
# (RT_STEPS steps, Ts 10 ms, plant 1 ms, `pid` on host B).
#
# CPU placement in lockstep: host A's chain (plant, controllers) on CPU $PIN (`run --pin PIN`),
# host B's controller ECU under `taskset -c $B_CPUS` (tunnel: on the nsenter'd command; direct:
# on the agent, whose children inherit it). Default B_CPUS = PIN: both hosts' chain on one CPU,
# as a single-host run has it. B_CPUS=all: host B's ECU on every CPU (what an agent that is not
# told the chain CPU gives). Realtime runs are not pinned (the supervisor pins no realtime ECU;
# the agent for the direct realtime run is started without taskset).
#
# A measurement, not a test (not in .ci/run). Needs root. Build first:
#   (cd tools/iceoryx2-tunnel && cargo build --release)    # -> target/iceoryx2-tunnel/release/
#   cargo build --release --features supervisor/hosts       # the supervisor (hosts: direct arm)
# then, from the repository root:
#   sudo [PIN=N] [B_CPUS=LIST|all] [LS_STEPS=N] [ARMS="tunnel direct"] [ALLOW=PATTERNS] \
#       tools/iceoryx2-tunnel/measure.sh [SUPERVISOR] [POLL_US] [RT_STEPS]
# SUPERVISOR: the binary (default target/release/supervisor); POLL_US: the tunnel's loop period
# (default 1000; the upstream CLI's default is 100000); RT_STEPS: realtime steps (default 1000,
# the 10 s of `bench hosts --duration-s 10`); LS_STEPS: default 60000 (`bench hosts --steps`);
# PIN: default 1. ALLOW: the services the tunnels bridge (space-separated wildcard patterns,
# `*` matches `/` too): default every service of a run except `plant_energy` (plant to
# supervisor, both on host A; its QoS allows one publisher, and a tunnel that discovers it
# first takes that slot, so the plant fails to start); ALLOW='cosim/*' bridges everything.
# Prints a table (and the tunnels' CPU time) and ends with one key=value line.
set -uo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
exe=$(realpath "${1:-$root/target/release/supervisor}")
poll_us=${2:-1000}
rt_steps=${3:-1000}
ls_steps=${LS_STEPS:-60000}
pin=${PIN:-1}
b_cpus=${B_CPUS:-$pin}
arms=${ARMS:-tunnel direct}
all_but_energy='cosim/*/reference cosim/*/disturbance cosim/*/plant_output cosim/*/command/*
    cosim/*/run_control cosim/*/heartbeat cosim/*/plant/inbox cosim/*/disturbance/inbox
    cosim/*/controller/*'
set -f # split the patterns on blanks, no globbing
patterns=(${ALLOW:-$all_but_energy})
set +f
allow=()
for p in "${patterns[@]}"; do allow+=(--allow "$p"); done
tunnel=$root/target/iceoryx2-tunnel/release/cosim-iox2-tunnel
work=$root/target/iceoryx2-tunnel/measure
[ "$(id -u)" = 0 ] || { echo "error: needs root (ip netns, unshare -m, mount)" >&2; exit 2; }
[ -x "$exe" ] || { echo "error: supervisor $exe missing" >&2; exit 2; }
case " $arms " in *" tunnel "*)
    [ -x "$tunnel" ] || { echo "error: $tunnel missing: build tools/iceoryx2-tunnel first" >&2; exit 2; }
esac
[[ $pin =~ ^[0-9]+$ ]] || { echo "error: PIN=$pin: expected a CPU number" >&2; exit 2; }
[ "$b_cpus" = all ] && b_cpus=0-$(($(nproc --all) - 1))
rm -rf "$work" && mkdir -p "$work"

na=cosim-iox-a nb=cosim-iox-b
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
    wait 2>/dev/null
    ip netns del $na 2>/dev/null; ip netns del $nb 2>/dev/null
}
trap cleanup EXIT
ip netns del $na 2>/dev/null; ip netns del $nb 2>/dev/null
ip netns add $na && ip netns add $nb
ip link add cvioxa type veth peer name cvioxb
ip link set cvioxa netns $na && ip link set cvioxb netns $nb
ip -n $na addr add 10.77.0.1/24 dev cvioxa && ip -n $nb addr add 10.77.0.2/24 dev cvioxb
for ns in $na $nb; do
    ip -n $ns link set lo up
    ip -n $ns link set "$(ip -n $ns -o link | awk -F': ' '/cviox/{print $2}' | cut -d@ -f1)" up
done
# A holder per host keeps its mount namespace (private tmpfs on /dev/shm and /tmp) alive;
# `ip netns exec` and `unshare` exec, so $! is the holder.
holder() {
    ip netns exec "$1" unshare -m --propagation private sh -c \
        'mount -t tmpfs cosim-shm /dev/shm && mount -t tmpfs cosim-tmp /tmp && exec sleep 86400' &
    pids+=($!)
}
holder $na; ha=$!
holder $nb; hb=$!
sleep 0.3
in_a() { nsenter -t $ha -m -n -- "$@"; }
# Background processes are started with `nsenter ... &` directly (nsenter and taskset exec), so
# $! is the process itself.
stop() { # PID...: stop background processes of this script and reap them
    kill "$@" 2>/dev/null
    for p in "$@"; do wait "$p" 2>/dev/null; done
}

# A scenario with controller SECTION moved to host B through the tunnel: the built-in
# controller ECU entered there, under `taskset -c CPUS` if CPUS is given.
remote_controller() { # FILE SECTION [CPUS]
    local tsk=""
    [ -n "${3:-}" ] && tsk="\"taskset\", \"-c\", \"$3\", "
    local cmd="command = [\"nsenter\", \"-t\", \"$hb\", \"-m\", \"-n\", \"--\", $tsk\"$exe\", \"ecu\", \"controller\"]"
    sed -e "s|^gains = \"gains/|gains = \"$root/scenarios/gains/|" -e "/^\[controllers\.$2\]/a $cmd" "$1"
}
bench_text() { # STEPS: the scenario of `bench lockstep` / `bench hosts` (bench_scenario_text)
    local dur
    dur=$(awk "BEGIN{print $1 * 0.01}")
    cat <<TOML
name = "bench-lockstep"
duration_s = $dur
[reference]
kind = "points"
points = [[0.0, 0.0], [$(awk "BEGIN{print $dur*0.3}"), 20.0], [$(awk "BEGIN{print $dur*0.6}"), 5.0], [$dur, 15.0]]
[[wind_mps]]
kind = "gusts"
seed = 1
amplitude = 3.0
mean_interval_s = 10.0
[controllers.pid]
kind = "pid"
kp = 20.0
ki = 2.0
kd = 0.0
TOML
}
json() { python3 -c "import json,sys; t=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@" 2>/dev/null || echo nan; }

rows=()
kv=()
run_a() { # NAME SCENARIO [ARGS]: a run in host A, bounded to 120 s; records its row
    local name=$1 sc=$2; shift 2
    local t0 t1 rc wall
    t0=$(date +%s.%N)
    timeout 120 nsenter -t $ha -m -n -- "$exe" run "$sc" --out "$work/$name" "$@" \
        >"$work/$name.stdout" 2>"$work/$name.stderr"
    rc=$?
    t1=$(date +%s.%N)
    wall=$(awk "BEGIN{printf \"%.2f\", $t1 - $t0}")
    echo "$name: exit $rc, wall $wall s ($(date -u +%T))"
    [ $rc = 0 ] || grep -v '^\s*$' "$work/$name.stderr" | tail -4 | sed 's/^/    /'
    return $rc
}
record() { # NAME RC LOOP PINNING: a table row and key=values from NAME's timing.json
    local name=$1 rc=$2 loop=$3 placing=$4 t="$work/$1/timing.json" res sps p50 lp50 lp99 miss
    res=$([ "$rc" = 0 ] && echo completes || echo "**fails** (exit $rc)")
    if [[ $loop == sc2* ]] && [ "$rc" = 0 ]; then
        cmp -s "$work/$name/trace.csv" "$work/sc2-in/trace.csv" && res+=", trace = --in-process" \
            || res+=", trace DIFFERS from --in-process"
    fi
    if [ "$rc" != 0 ]; then
        local why # the ECU's or supervisor's first error, without the run id
        why=$(grep '^error: ' "$work/$name.stderr" | grep -v '^error: running' | head -1 |
            sed -E 's/^error: //; s/ \(run [^)]*\)//; s|cosim/[^/]+/|cosim/<run>/|g')
        [ -n "$why" ] || why=$(grep -o 'trace\.csv: .*' "$work/$name.stderr" | head -1 | cut -d' ' -f2- |
            sed -E 's/ \(pid [0-9]+\)//g')
        [ -n "$why" ] && res+=": $why"
        [ "$rc" = 124 ] && res+=": timed out after 120 s"
    fi
    sps=$(json "$t" 'round(t["steps_per_s"])') p50=$(json "$t" 'round(t["step_wall_us"]["p50_us"], 1)')
    miss=$(json "$t" 't["deadline_misses"]')
    if [[ $loop == realtime* ]]; then
        lp50=$(json "$t" 'round(t["realtime"]["links"]["plant_to_controller"]["p50_us"], 1)')
        lp99=$(json "$t" 'round(t["realtime"]["links"]["plant_to_controller"]["p99_us"], 1)')
    else
        lp50=$(json "$t" 'round(t["links"]["plant_to_controller"]["p50_us"], 1)')
        lp99=$(json "$t" 'round(t["links"]["plant_to_controller"]["p99_us"], 1)')
    fi
    [ "$rc" = 0 ] || { sps=- p50=- lp50=- lp99=- miss=-; }
    rows+=("| ${name%%-*} | $loop | $placing | $res | $sps | $p50 | $lp50 | $lp99 | $miss |")
    kv+=("${name//-/_}_ok=$([ "$rc" = 0 ] && echo yes || echo no)" "${name//-/_}_steps_per_s=$sps")
    [[ $loop == realtime* ]] && kv+=("${name//-/_}_p2c_p50_us=$lp50" "${name//-/_}_p2c_p99_us=$lp99" "${name//-/_}_misses=$miss")
}

remote_controller "$root/scenarios/sc2-wind-slope.toml" ga "$b_cpus" >"$work/sc2-tunnel.toml"
bench_text "$ls_steps" >"$work/ls-local.toml"
remote_controller "$work/ls-local.toml" pid "$b_cpus" >"$work/ls-tunnel.toml"
{ bench_text "$rt_steps"; printf '[timing]\nmode = "realtime"\n'; } >"$work/rt-local.toml"
remote_controller "$work/rt-local.toml" pid >"$work/rt-tunnel.toml"
ls_pinning="A: CPU $pin, B: CPUs $b_cpus"
rt_pinning="not pinned"

echo "started $(date -u +%T), load $(cut -d' ' -f1-3 /proc/loadavg); exe $exe; tunnel poll $poll_us us"
echo "tunnels bridge: ${allow[*]}"
run_a sc2-in "$root/scenarios/sc2-wind-slope.toml" --in-process

case " $arms " in *" tunnel "*)
    nsenter -t $ha -m -n -- "$tunnel" --listen tcp/10.77.0.1:7450 "${allow[@]}" --poll-us "$poll_us" 2>"$work/tunnel-a.log" &
    ta=$!
    nsenter -t $hb -m -n -- "$tunnel" --listen tcp/10.77.0.2:7450 --connect tcp/10.77.0.1:7450 "${allow[@]}" \
        --poll-us "$poll_us" 2>"$work/tunnel-b.log" &
    tb=$!
    pids+=($ta $tb)
    tunnel_t0=$(date +%s.%N)
    sleep 1
    run_a tunnel-sc2 "$work/sc2-tunnel.toml" --pin "$pin"; record tunnel-sc2 $? "sc2 lockstep" "$ls_pinning"
    run_a tunnel-ls "$work/ls-tunnel.toml" --pin "$pin"; record tunnel-ls $? "bench lockstep $ls_steps" "$ls_pinning"
    run_a tunnel-rt "$work/rt-tunnel.toml"; record tunnel-rt $? "realtime $rt_steps" "$rt_pinning"
    echo "left in host A's /dev/shm after the tunnel runs (tunnels still up): $(in_a sh -c 'ls /dev/shm | grep -vc global_mgmt')"
    drops_a=$(grep -c 'inbox is full' "$work/tunnel-a.log") drops_b=$(grep -c 'inbox is full' "$work/tunnel-b.log")
    grep -l ExceedsMaxSupportedPublishers "$work"/tunnel-*.stderr 2>/dev/null | sed 's|.*/||; s|^|publisher slot taken by a tunnel: |' 
    echo "tunnel 'inbox is full' drops logged: host A $drops_a, host B $drops_b"
    kv+=("tunnel_drops_a=$drops_a" "tunnel_drops_b=$drops_b")
    tunnel_wall=$(awk "BEGIN{printf \"%.1f\", $(date +%s.%N) - $tunnel_t0}")
    cpu_s() { awk -v hz="$(getconf CLK_TCK)" '{printf "%.1f", ($14 + $15) / hz}' "/proc/$1/stat"; }
    echo "tunnel CPU time over the tunnel arm's ${tunnel_wall} s: host A $(cpu_s $ta) s, host B $(cpu_s $tb) s"
    kv+=("tunnel_wall_s=$tunnel_wall" "tunnel_cpu_a_s=$(cpu_s $ta)" "tunnel_cpu_b_s=$(cpu_s $tb)")
    stop $ta $tb
esac

case " $arms " in *" direct "*)
    agent() { # [CPUS]: an agent in host B (under taskset -c CPUS if given)
        local tsk=()
        [ -n "${1:-}" ] && tsk=(taskset -c "$1")
        nsenter -t $hb -m -n -- "${tsk[@]}" "$exe" agent --listen tcp/10.77.0.2:7447 >/dev/null 2>>"$work/agent.log" &
        ag=$!
        pids+=($ag)
        sleep 0.5
    }
    remote=(--listen tcp/10.77.0.1:7448)
    agent "$b_cpus"
    run_a direct-sc2 "$root/scenarios/sc2-wind-slope.toml" --host ga=tcp/10.77.0.2:7447 "${remote[@]}" --pin "$pin"
    record direct-sc2 $? "sc2 lockstep" "$ls_pinning"
    run_a direct-ls "$work/ls-local.toml" --host pid=tcp/10.77.0.2:7447 "${remote[@]}" --pin "$pin"
    record direct-ls $? "bench lockstep $ls_steps" "$ls_pinning"
    stop $ag
    agent
    run_a direct-rt "$work/rt-local.toml" --host pid=tcp/10.77.0.2:7447 "${remote[@]}"
    record direct-rt $? "realtime $rt_steps" "$rt_pinning"
    stop $ag
esac

echo
echo "controller on host B; lockstep pinning $ls_pinning; realtime $rt_pinning"
echo "| arm | loop | CPUs | result | steps/s | step p50 (us) | plant->controller p50 (us) | p99 (us) | deadline misses |"
echo "|---|---|---|---|---|---|---|---|---|"
printf '%s\n' "${rows[@]}"
echo "finished $(date -u +%T), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "tunnel_poll_us=$poll_us pin=$pin b_cpus=$b_cpus ${kv[*]}"
