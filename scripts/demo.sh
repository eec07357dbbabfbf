#!/usr/bin/env bash
# The demo job of `make demo`: a generated coloured genus-0 surface, compressed at three rates,
# decoded, measured against the original, and rendered (original, each decoded rate, and the
# per-surfel error at the lowest rate). Usage: scripts/demo.sh BUILD_DIR OUT_DIR
set -euo pipefail
build=${1:-build}
out=${2:-$build/demo}
sw="$build/surfelwave"
mkdir -p "$out"
"$sw" generate blob "$out/blob.ply" --count 20000 --seed 7
printf '\n%-8s %8s %10s %12s %10s %10s %10s\n' bpp bytes "E_RMS/d_bb" "D2 PSNR dB" "Y PSNR dB" "enc ms" "dec ms"
for bpp in 0.25 1 4; do
  enc=$("$sw" compress "$out/blob.ply" "$out/blob-$bpp.sfw" --bpp "$bpp" --json 2>/dev/null)
  dec=$("$sw" decompress "$out/blob-$bpp.sfw" "$out/blob-$bpp.ply" --json)
  err=$("$sw" error "$out/blob.ply" "$out/blob-$bpp.ply" --json)
  python3 - "$bpp" "$enc" "$dec" "$err" <<'PY'
import json, sys
bpp, enc, dec, err = sys.argv[1], *(json.loads(a) for a in sys.argv[2:])
y = err["y_psnr"]
print(f'{bpp:<8} {enc["bytes"]:>8} {err["e_rms_dbb"]:>10.3e} {err["d2_psnr"]:>12.2f} '
      f'{"-" if y is None else format(y, ".2f"):>10} {enc["ms"]:>10.0f} {dec["ms"]:>10.0f}')
PY
done
view=(--view 30,20 --size 480x480)
"$sw" render "$out/blob.ply" "$out/blob.png" "${view[@]}" >/dev/null
for bpp in 0.25 1 4; do "$sw" render "$out/blob-$bpp.ply" "$out/blob-$bpp.png" "${view[@]}" >/dev/null; done
"$sw" render "$out/blob-0.25.ply" "$out/blob-0.25-error.png" --color error --ref "$out/blob.ply" "${view[@]}" >/dev/null
echo
echo "Decoded surfels: $out/blob-*.ply (open in MeshLab or CloudCompare); streams: $out/blob-*.sfw"
echo "Renders: $out/blob.png (original), $out/blob-{0.25,1,4}.png (decoded), $out/blob-0.25-error.png (error)"
