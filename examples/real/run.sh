#!/bin/sh
# Worked example: target -> shot -> calibrate -> deblur, on a simulated
# "real" camera whose blur is not the model IPSF (edge-bright discs, a pupil
# tilt, 0.5 px Gaussian softening, decentred by 0.7 px; uneven light and
# stray light; Poisson-Gaussian noise; sRGB 8-bit files). Compares the
# calibrated kernel with the ideal model kernel (R = 5 px, F = 0.3) on a
# photograph taken by the same camera.
#
#   sh examples/real/run.sh [OUTDIR]      (default out/real)
#
# IPSF and REAL_CAMERA may name already-built binaries (the `ipsf` command
# and the ipsf-calib example `real_camera`); by default both are built in
# release mode first. TARGET_SIZE (default 150x112 cells) sets the target.
set -eu
out=${1:-out/real}
mkdir -p "$out"
if [ -z "${IPSF:-}" ] || [ -z "${REAL_CAMERA:-}" ]; then
    cargo build --release --quiet --bin ipsf
    cargo build --release --quiet -p ipsf-calib --example real_camera
fi
ipsf=${IPSF:-target/release/ipsf}
camera=${REAL_CAMERA:-target/release/examples/real_camera}

# 1. The target (print it; here the camera below photographs it).
$ipsf target --out "$out/target.png" --size "${TARGET_SIZE:-150x112}" --seed 11
# 2. The camera's shot of the target, and a photograph to deblur.
$camera "$out/target.png" "$out"
# 3. Calibrate.
$ipsf calibrate "$out/shot.png" --target "$out/target.png" --transfer srgb \
    --size 31 --out "$out/calibrated.npy" --png "$out/calibrated.png" --json > "$out/calibration.json"
cat "$out/calibration.json"; echo
# 4. The ideal model kernel of the same sweep.
$ipsf kernel --radius 5 --focus-offset 0.3 --size 31 --out "$out/ideal.npy"
# 5. Deblur the photograph with each kernel and compare with the sharp scene.
for k in calibrated ideal true_kernel; do
    $ipsf deblur "$out/photo.png" --kernel "$out/$k.npy" --transfer srgb --nsr 0.01 --out "$out/deblurred_$k.png"
    printf '%-12s ' "$k"
    $ipsf metrics "$out/sharp.png" "$out/deblurred_$k.png" --crop 20
done
