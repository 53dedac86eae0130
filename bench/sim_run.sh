#!/usr/bin/env bash
# Capture-simulator speed against a NumPy/OpenCV peer, on the same scene, in
# one run; then the growth of `simulate` with size and R (bench_render).
#
#   bash bench/sim_run.sh [OUTDIR]      (default: target/bench-sim)
#
# Scene (the simulator issue's): 1024^2 frame, one whole-frame object at the
# depth in focus at mid-exposure, a real photograph as texture
# (scikit-image's `astronaut`, grey, resized to 1024^2 with a cubic filter),
# rotating about the frame centre at 0.6 s_b at the frame corner and
# translating at 0.2 s_b along +x; the paper's telecentric camera (R = 22.9
# px, s_b = 45.83 px/s). `ipsf simulate` and bench/sim_peer.py (per time
# sample one OpenCV cubic warp and one FFT product with the pill box, 128
# samples) are timed as whole processes with /usr/bin/time; the captures are
# compared (PSNR, data range 1). Needs /usr/bin/time.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="${1:-$ROOT/target/bench-sim}"
mkdir -p "$OUT"
cd "$ROOT"
cargo build --release -p ipsf --bin ipsf >&2
cargo build --release -p ipsf-sim --example bench_render >&2
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
IPSF="$TARGET/release/ipsf"
BR="$TARGET/release/examples/bench_render"
VENV="$OUT/venv"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q numpy scikit-image opencv-python-headless
fi
PY="$VENV/bin/python"

N=1024
SB=45.833333   # s_b of examples/cameras/paper_telecentric.toml, px/s
# 0.6 s_b at the corner, radius N/sqrt(2) px from the centre; 0.2 s_b along x.
ROT=$("$PY" -c "import math; print(math.degrees(0.6 * $SB / ($N / math.sqrt(2))))")
VX=$("$PY" -c "print(0.2 * $SB)")
"$PY" - "$OUT" "$N" <<'PYEOF'
import sys, cv2, numpy as np
from skimage import color, data
out, n = sys.argv[1], int(sys.argv[2])
grey = color.rgb2gray(data.astronaut()).astype(np.float32)
img = np.clip(cv2.resize(grey, (n, n), interpolation=cv2.INTER_CUBIC), 0, 1)
np.save(f"{out}/photo.npy", img)
PYEOF
cat > "$OUT/scene.toml" <<EOF
camera = "$ROOT/examples/cameras/paper_telecentric.toml"
width_px = $N
height_px = $N
seed = 1
[texture]
path = "photo.npy"
[depth]
depth_mm = 60.0
[[objects]]
name = "photo"
motion.rotation = { center_px = [0.0, 0.0], rate_deg_per_s = $ROT }
motion.translation = { direction_deg = 0.0, speed_px_per_s = $VX }
EOF

secs() { awk -F': ' '/Elapsed \(wall clock\)/ {n=split($2,a,":"); s=0; for(i=1;i<=n;i++) s=s*60+a[i]; print s}' "$1"; }
cpu() { awk '/User time/ {u=$4} /System time/ {s=$4} END {print u+s}' "$1"; }
peak_mb() { awk '/Maximum resident set size/ {printf "%.0f", $6/1024}' "$1"; }

/usr/bin/time -v "$IPSF" simulate "$OUT/scene.toml" --out "$OUT/ipsf" 2> "$OUT/time_ipsf.txt"
/usr/bin/time -v "$PY" bench/sim_peer.py "$OUT/photo.npy" "$OUT/peer.npy" "$SB" "$ROT" "$VX" 128 \
  > "$OUT/peer.txt" 2> "$OUT/time_peer.txt"
T_I=$(secs "$OUT/time_ipsf.txt"); T_P=$(secs "$OUT/time_peer.txt")
echo "scene: ${N}^2 photo, rotation $ROT deg/s, translation $VX px/s, R = 22.9 px"
printf "%-34s %8s %8s %8s\n" program wall_s cpu_s peak_MB
printf "%-34s %8s %8s %8s\n" "ipsf simulate (whole process)" "$T_I" "$(cpu "$OUT/time_ipsf.txt")" "$(peak_mb "$OUT/time_ipsf.txt")"
printf "%-34s %8s %8s %8s\n" "numpy/OpenCV peer (whole process)" "$T_P" "$(cpu "$OUT/time_peer.txt")" "$(peak_mb "$OUT/time_peer.txt")"
"$PY" -c "print('peer / ipsf wall: %.1fx' % ($T_P / $T_I))"
"$PY" - "$OUT" <<'PYEOF'
import sys, numpy as np
out = sys.argv[1]
a = np.load(f"{out}/ipsf/observed.npy").astype(np.float64)
b = np.load(f"{out}/peer.npy").astype(np.float64)
# ipsf's observed.npy has the scene's read noise (sigma 0 here) only.
mse = np.mean((a - b) ** 2)
print("ipsf vs peer capture: PSNR %.1f dB (data range 1)" % (10 * np.log10(1 / mse)))
PYEOF

echo "growth of simulate (bench_render: two objects, one rotating, tilted depth)"
for n in 256 512 1024 2048; do
  /usr/bin/time -v "$BR" $n 20 2> "$OUT/time_br_$n.txt" | tail -1
  echo "  size $n R 20: cpu_s $(cpu "$OUT/time_br_$n.txt") peak_MB $(peak_mb "$OUT/time_br_$n.txt")"
done
for r in 5 10 20 40; do
  /usr/bin/time -v "$BR" 512 $r 2> "$OUT/time_br_r$r.txt" | tail -1
  echo "  size 512 R $r: cpu_s $(cpu "$OUT/time_br_r$r.txt") peak_MB $(peak_mb "$OUT/time_br_r$r.txt")"
done
