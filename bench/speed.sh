#!/usr/bin/env bash
# Whole-process speed and memory of `ipsf deblur` against peers, on the same
# pixel data, in one run.
#
#   [SIZES="2048 4096 24mp"] [BM3D_SIZES=2048] [FIELD_SIZE=1024] [RUNS=1] [PY_RUNS=3] \
#     bash bench/speed.sh [OUTDIR]      (default: target/bench-speed)
#
#   SIZES=256 BM3D_SIZES=256 bash bench/speed.sh      (a quick developer run)
#
# Uses the built binary target/release/ipsf (or $IPSF; nothing is built).
# Creates a Python venv under OUTDIR (numpy, scipy, scikit-image, tifffile)
# and writes seeded, deterministic 16-bit TIFF inputs there (bench/speed_peers.py
# gen: discs and rectangles of 0.05-0.9 blurred by `ipsf kernel --radius 8`,
# Poisson-Gaussian noise, full well 4000 e-, read noise 0.003). SIZES entries:
# N (N x N grey), 24mp (6000 x 4000 RGB with a dozen 170 x 120 windows at
# 2.5x full scale, about 1 % clipped; also big.dng from bench/make_dng.py)
# or WxH (RGB with about 1 % clipped, and a WxH DNG).
#
# Per case, each a whole process timed by /usr/bin/time -v (wall s, user+sys
# CPU s, peak RSS; best of RUNS by wall):
#   default   ipsf deblur IN --radius 8 --out OUT.tif        (hyper-Laplacian, noise fitted)
#   wiener    ipsf deblur IN --radius 8 --method wiener ...  (NSR from the fitted noise, reflect)
#   bm3d      ipsf deblur IN --radius 8 --method bm3d ...    (cases in BM3D_SIZES only)
#   dng       ipsf deblur big.dng --radius 8 ...             (24mp / WxH only)
# and the peers (best of PY_RUNS, in their own Python process; peak = that process):
#   skimage   restoration.wiener(plane, k, 1e-3, clip=False) per plane, in memory
#   floor     tifffile read + one numpy rfft2/irfft2 pair per plane + tifffile
#             16-bit write, timed whole
#   py-wiener / py-default   ipsf.deblur in memory (the CI venv's ipsf, or this
#             venv's; skipped if neither imports it: nothing is built)
# x_skimage = wall / skimage wall of the same case, x_floor = wall / floor wall.
# Kernel field (FIELD_SIZE x FIELD_SIZE grey; default 1024, or the smallest N
# of SIZES when below; 0 or empty skips): the default method with --camera (a
# thin lens swept 1 s at R = 8 px, mu about 1.15 at the corners: a kernel field)
# against the same image with one kernel (--radius 8), and their ratio.
# An empty BM3D_SIZES runs no bm3d. Inputs are kept and reused (regenerated
# when the generator or the kernel changes); the DNG is made once.
# Writes OUTDIR/results.csv. Needs /usr/bin/time and python3 with venv.
set -euo pipefail
export LC_NUMERIC=C
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="${1:-$ROOT/target/bench-speed}"
SIZES="${SIZES:-2048 4096 24mp}"
BM3D_SIZES="${BM3D_SIZES-2048}"
# The kernel field runs at 1024, or at the smallest N of SIZES when below.
FIELD_DEFAULT=1024
for s_ in $SIZES; do
  case "$s_" in *[!0-9]*|"") ;; *) if [ "$s_" -lt "$FIELD_DEFAULT" ]; then FIELD_DEFAULT=$s_; fi ;; esac
done
FIELD_SIZE="${FIELD_SIZE-$FIELD_DEFAULT}"
RUNS="${RUNS:-1}"
PY_RUNS="${PY_RUNS:-3}"
RADIUS=8
BALANCE=1e-3
IPSF="${IPSF:-${CARGO_TARGET_DIR:-$ROOT/target}/release/ipsf}"
HELPER="$ROOT/bench/speed_peers.py"

for s_ in $SIZES; do
  case "$s_" in
    24mp|[0-9]*x[0-9]*) ;;
    *[!0-9]*|"") echo "error: SIZES entry '$s_' is not N, WxH or 24mp" >&2; exit 1 ;;
  esac
done
if [ ! -x "$IPSF" ]; then
  echo "error: $IPSF is missing: build it with cargo build --release (or set IPSF=/path/to/ipsf)" >&2
  exit 1
fi
if [ ! -x /usr/bin/time ]; then
  echo "error: /usr/bin/time is missing (apt-get install time)" >&2
  exit 1
fi
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"

VENV="$OUT/venv"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
if ! "$PY" -c "import numpy, scipy, skimage, tifffile" 2>/dev/null; then
  echo "installing numpy scipy scikit-image tifffile into $VENV" >&2
  "$VENV/bin/pip" install -q numpy scipy scikit-image tifffile >&2
fi

# The interpreter for ipsf.deblur: $IPSF_PYTHON, the CI venv or this venv.
IPSF_PY=""
for cand in ${IPSF_PYTHON:-} "$ROOT/target/ci-venv/bin/python" "$PY"; do
  if [ -x "$cand" ] && "$cand" -c "import ipsf, numpy" 2>/dev/null; then
    IPSF_PY="$cand"
    break
  fi
done

# ---- header -----------------------------------------------------------------
COMMIT="$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)"
if ! git -C "$ROOT" diff-index --quiet HEAD -- 2>/dev/null; then
  COMMIT="$COMMIT (tracked files differ from it)"
fi
mtime() { date -u -r "$1" '+%Y-%m-%d %H:%M:%S UTC'; }
echo "machine: nproc $(nproc), $(awk -F': ' '/^model name/ {print $2; exit}' /proc/cpuinfo), $(awk '/MemTotal/ {printf "%.1f GB RAM", $2/1048576}' /proc/meminfo)"
echo "load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "ipsf commit: $COMMIT; binary: $IPSF (built $(mtime "$IPSF"))"
if [ -n "$IPSF_PY" ]; then
  MOD="$("$IPSF_PY" -c "import ipsf._native as m; print(m.__file__)")"
  echo "ipsf Python module: $IPSF_PY (native module built $(mtime "$MOD"))"
  if [ "$MOD" -ot "$IPSF" ]; then
    echo "  note: the Python module is older than the binary: the py rows may run older code"
  fi
else
  echo "ipsf Python module: not importable (needs a build), py-* rows skipped"
fi
echo "peers: $("$PY" -c "import sys, numpy, scipy, skimage, tifffile; print(f'Python {sys.version.split()[0]}, numpy {numpy.__version__}, scipy {scipy.__version__}, scikit-image {skimage.__version__}, tifffile {tifffile.__version__}')")"
echo "sizes: $SIZES; bm3d: $BM3D_SIZES; kernel field: ${FIELD_SIZE}; CLI best of $RUNS, peers best of $PY_RUNS"
echo

"$IPSF" kernel --radius $RADIUS --out "$OUT/k.npy" >/dev/null 2>&1

# Inputs are regenerated when missing or when the generator changed.
GEN_STAMP="$(sha256sum "$HELPER" "$OUT/k.npy" | sha256sum | cut -c1-16)"
gen_input() { # FILE W H C WINDOWS SEED
  local f=$1
  if [ -f "$f" ] && [ "$(cat "$f.stamp" 2>/dev/null)" = "$GEN_STAMP $*" ]; then return; fi
  echo "generating $f" >&2
  "$PY" "$HELPER" gen "$f" "$2" "$3" "$4" "$5" "$OUT/k.npy" "$6" >&2
  echo "$GEN_STAMP $*" > "$f.stamp"
}

# ---- timing -------------------------------------------------------------------
now() { if [ -n "${EPOCHREALTIME:-}" ]; then echo "$EPOCHREALTIME"; else date +%s.%N; fi; }
# time_cli LOG CMD...: sets T (wall s), C (user+sys s), M (peak MB) of the best of RUNS.
time_cli() {
  local log=$1; shift
  T=""; C=""; M=""
  local i t c m t0 t1
  for ((i = 0; i < RUNS; i++)); do
    t0=$(now)
    if ! /usr/bin/time -v -o "$log.time" "$@" >"$log.out" 2>"$log.err"; then
      echo "  failed: $* (see $log.err)" >&2
      T=""; return 0
    fi
    t1=$(now)
    # /usr/bin/time's own "Elapsed (wall clock)" has 0.01 s steps: the wall
    # time is taken around it at 1 ms (the same process, plus time's fork).
    t=$(awk -v a="$t0" -v b="$t1" 'BEGIN {printf "%.3f", b - a}')
    c=$(awk -F': ' '/User time/ {u=$2} /System time/ {s=$2} END {printf "%.2f", u+s}' "$log.time")
    m=$(awk -F': ' '/Maximum resident set size/ {printf "%.0f", $2/1024}' "$log.time")
    if [ -z "$T" ] || awk -v a="$t" -v b="$T" 'BEGIN {exit !(a < b)}'; then T=$t; C=$c; M=$m; fi
  done
}
# time_py CMD...: the helper prints "wall cpu peak".
time_py() {
  local r
  if r=$("$@" 2>"$OUT/py.err"); then read -r T C M <<< "$r"; else echo "  failed: $* (see $OUT/py.err)" >&2; T=""; fi
}

CSV="$OUT/results.csv"
echo "case,method,wall_s,cpu_s,peak_mb,x_skimage,x_floor" > "$CSV"
FMT="%-10s %-40s %9s %9s %9s %10s %8s\n"
printf "$FMT" case method wall_s cpu_s peak_MB x_skimage x_floor
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (a == "" || b == "" || b == 0) print "-"; else printf "%.2f", a / b }'; }
row() { # CASE METHOD [uses T C M SK FL]
  local xs xf
  if [ -z "$T" ]; then
    printf "$FMT" "$1" "$2" failed - - - -
    echo "$1,\"$2\",,,,," >> "$CSV"
    return
  fi
  xs=$(ratio "$T" "${SK:-}"); xf=$(ratio "$T" "${FL:-}")
  printf "$FMT" "$1" "$2" "$T" "$C" "$M" "$xs" "$xf"
  echo "$1,\"$2\",$T,$C,$M,${xs/-/},${xf/-/}" >> "$CSV"
}
skipped() { printf "$FMT" "$1" "$2" skipped - - - -; echo "$1,\"$2\",skipped,,,," >> "$CSV"; }

# ---- cases --------------------------------------------------------------------
for size in $SIZES; do
  DNG=""
  case "$size" in
    24mp) W=6000; H=4000; CH=3; WIN=12; DNG="$OUT/big.dng"; DNG_OUT="$OUT/big_dng_out.tif" ;;
    *x*) W=${size%x*}; H=${size#*x}; CH=3; WIN=$(( (W * H / 100 + 10200) / 20400 )); [ "$WIN" -ge 1 ] || WIN=1
         DNG="$OUT/in_$size.dng"; DNG_OUT="$OUT/out_${size}_dng.tif" ;;
    *[!0-9]*|"") echo "error: SIZES entry '$size' is not N, WxH or 24mp" >&2; exit 1 ;;
    *) W=$size; H=$size; CH=1; WIN=0 ;;
  esac
  IN="$OUT/in_$size.tif"
  gen_input "$IN" "$W" "$H" "$CH" "$WIN" 1
  if [ -n "$DNG" ] && [ ! -f "$DNG" ]; then
    echo "generating $DNG" >&2
    if [ "$size" = 24mp ]; then
      PATH="$VENV/bin:$PATH" python3 "$ROOT/bench/make_dng.py" "$DNG" >&2
    else
      PATH="$VENV/bin:$PATH" python3 "$ROOT/bench/make_dng.py" "$DNG" "$W" "$H" >&2
    fi
  fi
  L="$OUT/log_$size"
  SK=""; FL=""
  echo "[$size] skimage, floor" >&2
  time_py "$PY" "$HELPER" skimage "$IN" "$OUT/k.npy" $BALANCE "$PY_RUNS"
  SK=$T; SK_C=$C; SK_M=$M
  time_py "$PY" "$HELPER" floor "$IN" "$OUT/floor_$size.tif" "$PY_RUNS"
  FL=$T
  row "$size" "floor: tifffile + rfft2 pair + write"
  T=$SK; C=$SK_C; M=$SK_M
  row "$size" "skimage wiener (in memory)"
  echo "[$size] ipsf default" >&2
  time_cli "$L.default" "$IPSF" deblur "$IN" --radius $RADIUS --out "$OUT/out_${size}_default.tif"
  row "$size" "ipsf default (CLI)"
  echo "[$size] ipsf wiener" >&2
  time_cli "$L.wiener" "$IPSF" deblur "$IN" --radius $RADIUS --method wiener --out "$OUT/out_${size}_wiener.tif"
  row "$size" "ipsf wiener (CLI)"
  if [[ " $BM3D_SIZES " == *" $size "* ]]; then
    echo "[$size] ipsf bm3d" >&2
    time_cli "$L.bm3d" "$IPSF" deblur "$IN" --radius $RADIUS --method bm3d --out "$OUT/out_${size}_bm3d.tif"
    row "$size" "ipsf bm3d (CLI)"
  fi
  if [ -n "$DNG" ]; then
    echo "[$size] ipsf default on the DNG" >&2
    time_cli "$L.dng" "$IPSF" deblur "$DNG" --radius $RADIUS --out "$DNG_OUT"
    row "$size" "ipsf default on $(basename "$DNG") (CLI)"
  fi
  if [ -n "$IPSF_PY" ]; then
    echo "[$size] ipsf.deblur in memory" >&2
    time_py "$IPSF_PY" "$HELPER" ipsf "$IN" wiener $RADIUS "$PY_RUNS"
    row "$size" "ipsf.deblur wiener (in memory)"
    time_py "$IPSF_PY" "$HELPER" ipsf "$IN" default $RADIUS "$PY_RUNS"
    row "$size" "ipsf.deblur default (in memory)"
  else
    skipped "$size" "ipsf.deblur wiener (in memory)"
    skipped "$size" "ipsf.deblur default (in memory)"
  fi
done

# ---- kernel field -------------------------------------------------------------
# A thin lens (50 mm, aperture N/32 mm, focused at 300 mm, 5 um pixels) whose
# camera moves 240/a mm toward the scene in 1 s: R = 8 px at any N, the sweep's
# radial image motion giving mu 0.8 at the edge centres and about 1.15 at the
# corners (`ipsf design`), so --camera deblurs with a kernel field.
if [ -n "$FIELD_SIZE" ] && [ "$FIELD_SIZE" != 0 ]; then
  N=$FIELD_SIZE
  FC="field$N"
  IN="$OUT/in_field_$N.tif"
  gen_input "$IN" "$N" "$N" 1 0 1
  CAM="$OUT/field_camera_$N.toml"
  awk -v n="$N" 'BEGIN {
    a = n / 32.0
    printf "# bench/speed.sh kernel field case: thin lens, camera sweep, R = 8 px\n"
    printf "[lens]\nkind = \"thin\"\nfocal_length_mm = 50.0\naperture_mm = %.6f\n\n", a
    printf "[sensor]\npixel_pitch_mm = 0.005\nwidth_px = %d\nheight_px = %d\n\n", n, n
    printf "[capture]\nmode = \"focus-sweep\"\nexposure_s = 1.0\nsweep = \"camera\"\n"
    printf "sweep_distance_mm = %.6f\nfocus_mm = 300.0\n", 240.0 / a
  }' > "$CAM"
  DESIGN="$("$IPSF" design "$CAM" --json)"
  FR="$("$PY" -c 'import json, sys; print("%g" % json.loads(sys.argv[1])["radius_px"])' "$DESIGN")"
  FMU="$("$PY" -c 'import json, sys; print(round(json.loads(sys.argv[1])["mu_max"], 3))' "$DESIGN")"
  echo "[$FC] kernel field (R $FR px, mu_max $FMU) and one kernel" >&2
  SK=""; FL=""
  time_cli "$OUT/log_$FC.camera" "$IPSF" deblur "$IN" --camera "$CAM" --json --out "$OUT/out_${FC}_camera.tif"
  row "$FC" "ipsf default kernel field (--camera)"
  TF=$T
  time_cli "$OUT/log_$FC.one" "$IPSF" deblur "$IN" --radius "$FR" --out "$OUT/out_${FC}_one.tif"
  row "$FC" "ipsf default one kernel (--radius $FR)"
  echo
  echo "kernel field / one kernel ($FC, wall): $(ratio "$TF" "$T"); $(grep -h -m1 'kernel field' "$OUT/log_$FC.camera.err" || echo 'no kernel field reported')"
fi

echo
echo "x_skimage = wall / skimage wiener wall of the same case (the DNG row: of the same-size TIFF); x_floor = wall / floor wall"
echo "CLI rows: whole process (/usr/bin/time -v); in-memory rows: the computation alone, peak = that Python process"
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "wrote $CSV"
