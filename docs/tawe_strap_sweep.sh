#!/usr/bin/env bash
# The TAWE attachment sweep of docs/results-tawe.md ("Compliant and misaligned attachment"):
# tawe_no_wki runs (default 20 s) against strap stiffness and misalignment, the rigid weld
# as the reference, then one table from the runs' metrics.json (a diverged run: the time
# from its one-line error).
#
#   bash docs/tawe_strap_sweep.sh [OUT_DIR]        (DURATION=20 by default; TABLE_ONLY=1
#                                                  prints the table of an earlier sweep;
#                                                  INTERACTION_ROBUST=1 runs every case with
#                                                  --interaction-robust, docs/tawe.md T24)
#
# Run from the repository root with the project's Python environment active.
set -u
out=${1:-runs/strap_sweep}
dur=${DURATION:-20}
law=()
if [ -n "${INTERACTION_ROBUST:-}" ]; then law=(--interaction-robust); fi
mkdir -p "$out"
if [ -z "${TABLE_ONLY:-}" ]; then
run() {
    name=$1
    shift
    python -m experiments.tawe_no_wki --no-progress --no-mcap --duration "$dur" --out "$out/$name" ${law[@]+"${law[@]}"} "$@" \
        > /dev/null 2> "$out/$name.err" || true
    echo "$*" > "$out/$name.args"
}
run rigid
# stiffness: KT [N/m] with KR [N m/rad] = KT / 300 (the defaults' ratio, docs/tawe.md T16.3),
# damping critical on the exoskeleton's mass and end-link inertia: BT = 2 sqrt(0.212 KT),
# BR = 2 sqrt(2e-5 KR) (the defaults' rule)
for kd in 100,0.33,9.2,0.0051 1000,3.3,29,0.016 3000,10,50,0.03 10000,33,92,0.051 \
          30000,100,160,0.089 100000,330,290,0.16; do
    IFS=, read -r kt kr bt br <<< "$kd"
    run "k_$kt" --strap compliant --strap-stiffness "$kt,$kr" --strap-damping "$bt,$br"
done
# damping ratio at the default stiffness (zeta = 1 is the default row k_3000 above)
for z in 0.2,10,0.006 0.5,25,0.015 2,100,0.06; do
    IFS=, read -r zeta bt br <<< "$z"
    run "zeta_$zeta" --strap compliant --strap-damping "$bt,$br"
done
# misalignment: M mm along each IMU2 axis, M degrees about each axis; rigid and default strap
for m in 2 5 10; do
    run "rigid_t$m" "--misalignment=$m,$m,$m,0,0,0"
    run "rigid_r$m" "--misalignment=0,0,0,$m,$m,$m"
    run "strap_tr$m" --strap compliant "--misalignment=$m,$m,$m,$m,$m,$m"
done
fi
python - "$out" <<'EOF'
import json, math, re, sys
from pathlib import Path

out = Path(sys.argv[1])
print("| run | options | RMS error RUD, FE after 10 s [mrad] | max error after 10 s [mrad] | force RMS / peak [N] | moment RMS / peak [N m] | displacement peak [mm] / [deg] | sub-steps |")
print("|---|---|---|---|---|---|---|---|")
for args in sorted(out.glob("*.args"), key=lambda p: p.with_suffix(".err").stat().st_mtime):
    name, opts = args.stem, args.read_text().strip()
    metrics = out / name / "metrics.json"
    if not metrics.exists():
        err = (out / f"{name}.err").read_text()
        t = re.search(r"stopped at t = ([0-9.]+) s", err)
        print(f"| {name} | `{opts}` | diverged at t = {t.group(1) if t else '?'} s | | | | | |")
        continue
    run = json.loads(metrics.read_text())["run"]
    e, i = run["tracking_error"]["after_10s"], run["interaction"]
    print(
        f"| {name} | `{opts or '(rigid)'}` | {1e3 * e['rms'][0]:.2f}, {1e3 * e['rms'][1]:.2f} "
        f"| {1e3 * max(e['max']):.2g} | {i['force_rms']:.2f} / {i['force_peak']:.1f} "
        f"| {i['moment_rms']:.3f} / {i['moment_peak']:.2f} "
        f"| {1e3 * i['displacement_peak']:.3g} / {math.degrees(i['rotation_peak']):.3g} | {i['substeps']} |"
    )
EOF
