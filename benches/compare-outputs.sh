#!/usr/bin/env bash
# Runs two afsmc binaries on the shipped studies and diffs what they write, file by file
# (figures included), with what must differ masked: paths, the binary's name, dates, git
# commits, wall times. For a change that must not move a bit (a move of code, a split of a
# function), the output is empty and the exit code 0.
#
#   benches/compare-outputs.sh BIN_BEFORE BIN_AFTER [WORKDIR]
#
# Runs (each with --backend cpu and small sizes, about a minute for both binaries on two
# cores): every study in studies/ with --samples 12 (paper-mc with 24), rare-failure with 100
# samples per level, sensitivity with base = 64, paper-mc as shards 0/2 and 1/2 and their
# merge, reproduce, a small tune (16 plants, 12 + 6 + 6 candidates, 24 validation plants) and
# check-step. Build the "before" binary from a checkout of the base commit first.
set -uo pipefail
A=$(realpath "$1"); B=$(realpath "$2")
W=${3:-$(mktemp -d)}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
S=$ROOT/studies
mkdir -p "$W/studies"
sed -e 's/^samples = 256/samples = 16/' -e 's/^candidates = 256 /candidates = 12 /' \
    -e 's/^refine_candidates = 64 /refine_candidates = 6 /' \
    -e 's/^validation_samples = 1000/validation_samples = 24/' "$S/tune-afsmc.toml" > "$W/studies/tune-small.toml"
sed -e 's/^samples_per_level = 1000/samples_per_level = 100/' "$S/rare-failure.toml" > "$W/studies/rare-small.toml"
sed -e 's/^base = 1024 /base = 64 /' "$S/sensitivity.toml" > "$W/studies/sens-small.toml"

gen() { # BIN OUT
  local bin=$1 out=$2
  rm -rf "$out"; mkdir -p "$out"
  r() { local name=$1; shift; (cd "$ROOT" && "$bin" "$@" > "$out/$name.stdout" 2> "$out/$name.stderr"); echo "$name rc=$?" >> "$out/rc.txt"; }
  r run-default run --samples 24 --backend cpu --out "$out/run-default"
  for s in compare-controllers digital digital-1khz friction payload pick-and-place waypoints paper-nominal; do
    r "run-$s" run "$S/$s.toml" --samples 12 --backend cpu --out "$out/run-$s"
  done
  r run-rare run "$W/studies/rare-small.toml" --samples 20 --backend cpu --out "$out/run-rare"
  r run-sens run "$W/studies/sens-small.toml" --backend cpu --out "$out/run-sens"
  r shard0 run "$S/paper-mc.toml" --samples 20 --backend cpu --shard 0/2 --out "$out/sh/s0"
  r shard1 run "$S/paper-mc.toml" --samples 20 --backend cpu --shard 1/2 --out "$out/sh/s1"
  r merge merge "$out/sh/s0" "$out/sh/s1" --out "$out/merged"
  r repro reproduce "$S/paper-nominal.toml" --out "$out/repro"
  r tune tune "$W/studies/tune-small.toml" --backend cpu --out "$out/tune"
  r checkstep check-step "$S/paper-mc.toml" --samples 1
}
gen "$A" "$W/a"; gen "$B" "$W/b"

# Mask what legitimately differs between two runs (a second run of one binary gives the
# same masked files).
python3 - "$W/a" "$W/b" "$A" "$B" <<'PY'
import os, re, sys
pats = [(r'[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:]{8}Z', 'DATE'),
        (r'("seconds": )[0-9.e+-]+', r'\1S'), (r'("wall_s": )[0-9.e+-]+', r'\1S'),
        (r'"finished_unix": [0-9]+', 'FU'),
        (r'(wall time</td><td class="t">|wall time \| )[0-9.]+ (s|min)', r'\1T'),
        (r'\b[0-9a-f]{40}\b', 'COMMIT'), (r'\b[0-9a-f]{7,12}(-dirty)?\b', 'COMMIT'),
        (r'COMMIT-dirty', 'COMMIT'), (r'runs, [0-9.]+ s', 'runs, T'),
        (r', [0-9.]+ s in all', ', T in all'), (r'(\| [0-9.]+ mm \| )[0-9.]+ \|$', r'\1T |'),
        (r'(mm</td><td>)[0-9.]+(</td></tr>)', r'\1T\2'),
        (r'(in |took )[0-9.]+ ?(s|ms|min)\b', r'\1T')]
for root, binary in ((sys.argv[1], sys.argv[3]), (sys.argv[2], sys.argv[4])):
    for dp, _, fs in os.walk(root):
        for f in fs:
            p = os.path.join(dp, f)
            if f.endswith('.png'):
                continue
            try:
                s = open(p).read()
            except (UnicodeDecodeError, OSError):
                continue
            s = '\n'.join(l for l in s.split('\n') if not l.endswith('plant-steps)'))
            s = s.replace(root, 'OUT').replace(binary, 'BIN')
            for a, b in pats:
                s = re.sub(a, b, s, flags=re.M)
            open(p, 'w').write(s)
PY
cd "$W" && diff -r a b
