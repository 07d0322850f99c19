#!/usr/bin/env bash
# The exact searches' cost against normal mapping, by process CPU time per
# frame, in interleaved rounds: every configuration on every view once per
# round (so a noisy moment on the shared machine slows them alike), each an
# `asperity accuracy --timed FRAMES --json` run (one warm-up frame, then the
# median of FRAMES), with `normal` in the same round as the baseline. Writes
# a markdown table (command, commit, device, load) to OUT and the raw JSON
# lines beside it (OUT.jsonl).
#
#   scripts/exact-cost.sh OUT [ROUNDS] [FRAMES]
#
# EXACT_COST_SIZES (default "512 1024") and EXACT_COST_VIEWS (default
# "bricks-plane:15 bricks-plane:30 spikes-grazing:15 spikes-grazing:30")
# choose the views; EXACT_COST_BEFORE=COMMIT adds that commit's shaders
# (its glsl/, through ASPERITY_GLSL_DIR) for maxmip, cone-step and pom (1 and 16 layers, gradient), in the
# same rounds; a configuration's "@patch=FILE" runs it with glsl/ patched by
# FILE (a copy, through ASPERITY_GLSL_DIR: variants measured and not landed,
# docs/results/exact-variants/; the "profile:" rows cut maxmip's fragment
# shader down to its parts, to time them, and land off the truth);
# "pom texels S" is pom's layer_mode 1 (S layers per texel the ray
# crosses, 1-32 layers); the "profile: pom 1" rows cut pom's one-layer march (the fixed cost) down
# to its parts the same way, and "profile: normal, bare" normal mapping to
# its rasterisation and write;
# EXACT_COST_TABLE_ONLY=1 writes the table again from OUT.jsonl
# and OUT.meta (the run's commit, load and device). Configurations: the CONFIGS list below ("label|technique|
# tunable=value ...", tunables of the scene's one material);
# EXACT_COST_ONLY="label;label" keeps those (and normal). "pom 1, gradient"
# (one layer) is the march's fixed cost without a search; the "maxmip skip"
# rows are maxmip's skip walk (walk = 1), set beside its descent (the
# "maxmip" row with the same shading) in the same round.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
out=${1:?usage: scripts/exact-cost.sh OUT [ROUNDS] [FRAMES]}
rounds=${2:-3}
frames=${3:-5}
sizes=${EXACT_COST_SIZES:-512 1024}
views=${EXACT_COST_VIEWS:-bricks-plane:15 bricks-plane:30 spikes-grazing:15 spikes-grazing:30}
target="${CARGO_TARGET_DIR:-target}"
bin="$target/release/asperity"
[[ -x $bin ]] || cargo build --release --bin asperity
CONFIGS=(
  "normal|normal|"
  "pom 1, gradient|pom|min_layers=1 max_layers=1 shading=0"
  "pom 12, gradient|pom|min_layers=12 max_layers=12 shading=0"
  "pom 16, gradient|pom|min_layers=16 max_layers=16 shading=0"
  "pom texels 0.35, gradient|pom|layer_mode=1 steps_per_texel=0.35 min_layers=1 max_layers=32 shading=0"
  "pom texels 0.4, gradient|pom|layer_mode=1 steps_per_texel=0.4 min_layers=1 max_layers=32 shading=0"
  "pom-fixed-48|pom|min_layers=48 max_layers=48"
  "maxmip|maxmip|"
  "maxmip, gradient|maxmip|shading=0"
  "cone-step|cone-step|"
  "cone-step, gradient|cone-step|shading=0"
  "maxmip skip, gradient|maxmip|walk=1 shading=0"
  "maxmip skip|maxmip|walk=1"
  "maxmip skip, lazy cell|maxmip|walk=1 shading=0 @patch=docs/results/exact-variants/skip-lazy-cell.patch"
  "maxmip skip, solve after loop|maxmip|walk=1 shading=0 @patch=docs/results/exact-variants/skip-solve-after-loop.patch"
  "maxmip skip, levels 1+2|maxmip|walk=1 shading=0 skip_level=1 @patch=docs/results/exact-variants/skip-two-levels.patch"
  "profile: maxmip, no search|maxmip|walk=1 shading=0 @patch=docs/results/exact-variants/profile-no-search.patch"
  "profile: maxmip, no search, no finish|maxmip|walk=1 shading=0 @patch=docs/results/exact-variants/profile-no-finish.patch"
  "profile: pom 1, no search|pom|min_layers=1 max_layers=1 shading=0 @patch=docs/results/exact-variants/pom-profile-no-search.patch"
  "profile: pom 1, no normal|pom|min_layers=1 max_layers=1 shading=0 @patch=docs/results/exact-variants/pom-profile-no-normal.patch"
  "profile: pom 1, no lighting|pom|min_layers=1 max_layers=1 shading=0 @patch=docs/results/exact-variants/pom-profile-no-shade.patch"
  "profile: pom 1, no bounds test|pom|min_layers=1 max_layers=1 shading=0 @patch=docs/results/exact-variants/pom-profile-no-bounds.patch"
  "profile: pom 1, no depth write|pom|min_layers=1 max_layers=1 shading=0 @patch=docs/results/exact-variants/pom-profile-no-depth.patch"
  "profile: pom 1, setup only|pom|min_layers=1 max_layers=1 shading=0 @patch=docs/results/exact-variants/pom-profile-setup-only.patch"
  "profile: pom 1, bare|pom|min_layers=1 max_layers=1 shading=0 @patch=docs/results/exact-variants/pom-profile-bare.patch"
  "profile: normal, bare|normal|@patch=docs/results/exact-variants/normal-profile-bare.patch"
)
if [[ -n ${EXACT_COST_ONLY:-} ]]; then
  # Keep only the configurations whose labels EXACT_COST_ONLY lists
  # (separated by ";"; normal, the baseline, always stays).
  kept=()
  for config in "${CONFIGS[@]}"; do
    label=${config%%|*}
    if [[ $label == normal || ";$EXACT_COST_ONLY;" == *";$label;"* ]]; then kept+=("$config"); fi
  done
  CONFIGS=("${kept[@]}")
fi
before_dir=""
if [[ -n ${EXACT_COST_BEFORE:-} ]]; then
  before_dir=$(mktemp -d /tmp/exact-cost-before.XXXXXX)
  git archive "$EXACT_COST_BEFORE" glsl | tar -x -C "$before_dir"
  CONFIGS+=(
    "before: maxmip, gradient|maxmip|shading=0 @before"
    "before: cone-step, gradient|cone-step|shading=0 @before"
    "before: pom 1, gradient|pom|min_layers=1 max_layers=1 shading=0 @before"
    "before: pom 16, gradient|pom|min_layers=16 max_layers=16 shading=0 @before"
  )
  # A "before:" row only beside its configuration (kept by EXACT_COST_ONLY).
  labels=";"
  for config in "${CONFIGS[@]}"; do labels+="${config%%|*};"; done
  kept=()
  for config in "${CONFIGS[@]}"; do
    label=${config%%|*}
    if [[ $label != "before: "* || $labels == *";${label#before: };"* ]]; then kept+=("$config"); fi
  done
  CONFIGS=("${kept[@]}")
fi
# A copy of glsl/ per "@patch=FILE", patched by FILE, made once (removed
# on exit).
declare -A patched_dirs=()
trap 'for d in "${patched_dirs[@]}"; do rm -rf "${d%/glsl}"; done' EXIT
for config in "${CONFIGS[@]}"; do
  for p in ${config##*|}; do
    if [[ $p == @patch=* && -z ${patched_dirs[${p#@patch=}]:-} ]]; then
      dir=$(mktemp -d /tmp/exact-cost-patch.XXXXXX)
      cp -r glsl "$dir/glsl"
      patch -s -p1 -d "$dir/glsl" <"${p#@patch=}"
      patched_dirs[${p#@patch=}]=$dir/glsl
    fi
  done
done
material_of() {
  case $1 in
    bricks-plane) echo bricks ;;
    spikes-grazing) echo spikes ;;
    *) grep -m1 -o '^\[materials\.[a-z0-9_-]*\]' "assets/scenes/$1.toml" | sed 's/\[materials\.\(.*\)\]/\1/' ;;
  esac
}
jsonl="$out.jsonl"
meta="$out.meta"
if [[ -z ${EXACT_COST_TABLE_ONLY:-} ]]; then
commit=$(git rev-parse --short HEAD)
dirty=$(git status --porcelain -- glsl src | grep -q . && echo " (with uncommitted changes)" || true)
: >"$jsonl"
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
start=$(date +%s)
for round in $(seq 1 "$rounds"); do
  for size in $sizes; do
    for view in $views; do
      scene=${view%%:*}
      elevation=${view##*:}
      material=$(material_of "$scene")
      for config in "${CONFIGS[@]}"; do
        IFS='|' read -r label technique params <<<"$config"
        sets=(--set "camera.elevation_deg=$elevation")
        glsl_env=()
        for p in $params; do
          if [[ $p == @before ]]; then
            glsl_env=(ASPERITY_GLSL_DIR="$before_dir/glsl")
          elif [[ $p == @patch=* ]]; then
            glsl_env=(ASPERITY_GLSL_DIR="${patched_dirs[${p#@patch=}]}")
          else
            sets+=(--set "materials.$material.params.$technique.$p")
          fi
        done
        json=$(env "${glsl_env[@]}" "$bin" accuracy "assets/scenes/$scene.toml" \
          --size "${size}x${size}" --technique "$technique" "${sets[@]}" \
          --timed "$frames" --json)
        python3 -c 'import json,sys; r=json.loads(sys.argv[1]); print(json.dumps({"round":int(sys.argv[2]),"size":int(sys.argv[3]),"scene":sys.argv[4],"elevation":int(sys.argv[5]),"label":sys.argv[6],"cpu_ms":r["cpu_ms_median"],"gpu_ms":r["gpu_ms_median"],"p99":r["uv_error_texels"]["p99"],"hit_miss":r["hit_miss_disagreement"],"cost_model":r.get("cost_model")}))' \
          "$json" "$round" "$size" "$scene" "$elevation" "$label" >>"$jsonl"
      done
    done
  done
done
elapsed=$(( $(date +%s) - start ))
load_after=$(cut -d' ' -f1-3 /proc/loadavg)
device=$("$bin" info 2>/dev/null | grep -m1 -i 'device:' | sed 's/^ *device: *//' || true)
before_commit=${EXACT_COST_BEFORE:-}
only=${EXACT_COST_ONLY:-}
declare -p commit dirty load_before load_after elapsed device sizes views rounds frames before_commit only >"$meta"
else
  # EXACT_COST_TABLE_ONLY=1: the table again from OUT.jsonl and OUT.meta.
  source "$meta"
fi
python3 - "$jsonl" "$out" <<EOF
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
views = []
for r in rows:
    v = (r["size"], r["scene"], r["elevation"])
    if v not in views:
        views.append(v)
labels = []
for r in rows:
    if r["label"] not in labels:
        labels.append(r["label"])
by = {}
for r in rows:
    by.setdefault((r["size"], r["scene"], r["elevation"], r["label"]), {})[r["round"]] = r
lines = [
    "# The exact searches' cost: process CPU time per frame against normal",
    "",
    "Recorded by \`scripts/exact-cost.sh\` (the figures below are this run's); do not edit by hand.",
    "",
    "- **command:** \`${before_commit:+EXACT_COST_BEFORE=$before_commit }EXACT_COST_SIZES='$sizes' ${only:+EXACT_COST_ONLY='$only' }scripts/exact-cost.sh $out $rounds $frames\` (views: $views)",
    "- **commit:** $commit$dirty",
    "- **device:** lavapipe ($device), \`LP_NUM_THREADS=$LP_NUM_THREADS\`, validation off",
    "- **load:** load average $load_before before, $load_after after ($elapsed s, shared machine)",
    "",
    "Each cell: median process CPU ms per frame over the rounds, then the",
    "median and range over rounds of the ratio to normal in the same round",
    "(and, for a configuration measured with the before commit's shaders",
    "too, to that one in the same round; for maxmip's skip walk, to its",
    "descent with the same shading; for a patched variant of the skip walk",
    "(\`@patch\`, docs/results/exact-variants/), to the skip walk with the",
    "gradient normal); p99 uv error in texels and the hit/miss",
    "disagreement against the exact truth; the cost model's figures of",
    "the analysis render (\`cost_model\` in \`accuracy --json\`): search steps",
    "per covered pixel, the mean over 4x2 pixel blocks of the block's",
    "largest step count (what llvmpipe's 8-wide blocks pay), and texture",
    "instructions (fetches, gathers, filtered samples) per pixel. A step is",
    "a technique's own unit (a height sample, a node test, a cone step, a",
    "skip walk's cell and node), so compare steps within a technique and",
    "texture instructions across them. \`pom 1, gradient\` (one layer) is",
    "the march's fixed cost: the setup, two height samples and the",
    "finish, with no search.",
    "",
]
for (size, scene, elev) in views:
    lines += [f"## {scene}, {size}x{size}, {elev} deg", "",
              "| configuration | p99 uv (texels) | hit/miss | steps mean | steps max 4x2 | texture instr./px | CPU ms | x normal | x before or descent |",
              "|---|---|---|---|---|---|---|---|---|"]
    base = by.get((size, scene, elev, "normal"), {})
    for label in labels:
        cell = by.get((size, scene, elev, label))
        if not cell:
            continue
        cpu = [r["cpu_ms"] for r in cell.values() if r["cpu_ms"] is not None]
        ratios = [cell[k]["cpu_ms"] / base[k]["cpu_ms"] for k in cell if k in base and cell[k]["cpu_ms"] and base[k]["cpu_ms"]]
        first = next(iter(cell.values()))
        p99 = first["p99"]
        hm = first["hit_miss"]
        rng = f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})" if ratios else "n/a"
        before = by.get((size, scene, elev, "before: " + label), {})
        if not before and label.startswith("maxmip skip, ") and label != "maxmip skip, gradient":
            # A patched variant of the skip walk against the skip walk.
            before = by.get((size, scene, elev, "maxmip skip, gradient"), {})
        elif not before and label.startswith("maxmip skip"):
            # The skip walk against maxmip's descent in the same round.
            before = by.get((size, scene, elev, label.replace("maxmip skip", "maxmip")), {})
        vs = [cell[k]["cpu_ms"] / before[k]["cpu_ms"] for k in cell if k in before and cell[k]["cpu_ms"] and before[k]["cpu_ms"]]
        vs_before = f"{statistics.median(vs):.2f} ({min(vs):.2f}-{max(vs):.2f})" if vs else ""
        p99s = f"{p99:.4f}" if p99 is not None else "n/a"
        cm = first.get("cost_model") or {}
        def fig(key):
            v = cm.get(key)
            return f"{v:.2f}" if v is not None else ""
        lines.append(f"| {label} | {p99s} | {hm:.4f} | {fig('steps_mean')} | {fig('steps_max_block8')} | {fig('fetches_per_pixel')} | {statistics.median(cpu):.1f} | {rng} | {vs_before} |")
    lines.append("")
open(sys.argv[2], "w").write("\n".join(lines))
EOF
echo "exact-cost: $elapsed s; table in $out, raw rows in $jsonl"
