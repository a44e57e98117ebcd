#!/bin/bash
# The dynamic instruction mix of one SIMD pack-step, without hardware counters (this VM has
# none: `perf stat` is not supported, and valgrind has no AVX-512). It runs a 1-thread
# f32x16 bench, attaches gdb to the busiest thread, stops at the top of the step loop of
# `run_plant::<f32x16>`, single-steps one whole iteration and tallies what ran: by kind
# (vector op, load, store, register move, broadcast, scalar) and by source region (the
# inline chain under `sim::step`, from the release build's line tables).
#
#   benches/trace_step.sh [BINARY] [DEPTH]     (default target/release/afsmc, depth 2)
#
# Needs gdb, objdump, addr2line, python3. It found where a step's ~2 700
# instructions go; numbers are in BENCHMARKS.md ("Fourth round").
set -euo pipefail
BIN=$(readlink -f "${1:-target/release/afsmc}")
DEPTH=${2:-2}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"; kill $P 2>/dev/null || true' EXIT
# The f32x16 run_plant: the monomorphization with the most zmm instructions.
best=""; bestn=0
for s in $(nm "$BIN" | awk '$3 ~ /run_plant/ {print $3}'); do
  objdump -d --no-show-raw-insn --disassemble="$s" "$BIN" > "$WORK/$s.s"
  n=$(grep -c zmm "$WORK/$s.s" || true)
  if [ "$n" -gt "$bestn" ]; then best=$s; bestn=$n; fi
done
[ -n "$best" ] || { echo "no run_plant with zmm code in $BIN (not an AVX-512 build?)"; exit 1; }
ASM="$WORK/$best.s"
RAYON_NUM_THREADS=1 "$BIN" bench --plants 4096 --steps 200000 --backends cpu-simd16 >/dev/null 2>&1 &
P=$!
sleep 2
T=$(for t in /proc/$P/task/*; do echo "$(awk '{print $14}' "$t/stat") $(basename "$t")"; done | sort -rn | head -1 | cut -d' ' -f2)
BASE=$(grep -m1 "$BIN" /proc/$P/maps | cut -d- -f1)
# gdb stops the thread where it is on attaching: a random point of the loop. Single-step
# until that instruction comes round again; a short round trip was an inner loop (a tone or
# flush loop), so attach again. The round trip is one step of the pack (rotated).
LO=$(awk -F: '/^ *[0-9a-f]+:/ {print $1; exit}' "$ASM" | tr -d ' ')
HI=$(awk -F: '/^ *[0-9a-f]+:/ {a=$1} END {print a}' "$ASM" | tr -d ' ')
cat > "$WORK/trace.py" <<PY
import gdb
base = 0x$BASE
lo, hi = 0x$LO, 0x$HI
gdb.execute("set pagination off")
start = int(gdb.parse_and_eval("\$pc"))
pcs = []
if lo <= start - base <= hi:
    while True:
        gdb.execute("stepi", to_string=True)
        pc = int(gdb.parse_and_eval("\$pc"))
        pcs.append(pc - base)
        if pc == start or len(pcs) > 20000:
            break
if 1000 < len(pcs) <= 20000:
    open("$WORK/trace.txt", "w").write("\n".join(hex(p) for p in pcs))
gdb.execute("detach")
PY
for attempt in 1 2 3 4 5 6 7 8; do
  timeout 120 gdb -p "$T" -batch -x "$WORK/trace.py" > "$WORK/gdb.log" 2>&1 || true
  [ -s "$WORK/trace.txt" ] && break
  sleep 0.3
done
[ -s "$WORK/trace.txt" ] || { echo "no trace after 8 attaches:"; tail -5 "$WORK/gdb.log"; exit 1; }
python3 - "$BIN" "$ASM" "$WORK/trace.txt" "$DEPTH" <<'PY'
import collections, re, subprocess, sys
binp, asm, tr, depth = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
ins = {}
for l in open(asm):
    m = re.match(r'\s*([0-9a-f]+):\t(\S+)\s*(.*)', l)
    if m:
        ins[int(m.group(1), 16)] = (m.group(2), m.group(3))
trace = [int(l, 16) for l in open(tr)]
def kind(op, arg):
    if op in ('vmovaps', 'vmovups', 'vmovdqa64'):
        if re.match(r'^%zmm\d+,%zmm\d+', arg):
            return 'reg move'
        return 'store' if arg.startswith('%zmm') else 'load'
    if op in ('vbroadcastss', 'vpbroadcastd'):
        return 'broadcast'
    if op.startswith('v'):
        return 'vector op (memory operand)' if '(' in arg else 'vector op'
    if op.startswith('k'):
        return 'mask op'
    return 'scalar / branch'
kinds = collections.Counter(kind(*ins[a]) for a in trace)
print(f"{len(trace)} instructions in one f32x16 pack-step (16 plant-steps)")
for k, v in kinds.most_common():
    print(f"{v:6d}  {k}")
u = sorted(set(trace))
out = subprocess.run(['addr2line', '-a', '-i', '-f', '-C', '-e', binp] + [hex(a) for a in u],
                     capture_output=True, text=True).stdout.splitlines()
chains, cur, i = {}, None, 0
while i < len(out):
    if out[i].startswith('0x') and ':' not in out[i]:
        cur = int(out[i], 16); chains[cur] = []; i += 1; continue
    chains[cur].append((out[i], out[i + 1])); i += 2
reg = collections.Counter()
for a in trace:
    names = []
    for f, l in reversed(chains.get(a, [])):
        loc = l.split(' ')[0]
        if '/rustc/' in loc or 'registry' in loc:
            continue
        name = f.split('<')[0].split('::')[-1]
        if name == 'run_plant':
            continue
        names.append(name + '@' + '/'.join(loc.split('/')[-2:]))
    reg[' > '.join(names[:depth]) or '(no line)'] += 1
print("\nby source region (inline chain under run_plant):")
for k, v in reg.most_common(30):
    print(f"{v:6d}  {k}")
PY
