"""Compresses a model (argv[1], else a generated one) at 2 bits per surfel; decodes a prefix, then all of it."""
import sys

import surfelwave

if len(sys.argv) > 1:
    surfels = surfelwave.load_surfels(sys.argv[1])  # PLY, OBJ, OFF, PTS
else:
    surfels = surfelwave.generate("blob", count=3000, resolution=64)  # a dict of numpy arrays
stream, report = surfelwave.compress(surfels, bpp=2.0)  # bytes, and the report of `compress --json`
header = report["header_bytes"]  # a prefix that holds the header decodes
for size in (header + (len(stream) - header) // 4, len(stream)):
    decoded, _ = surfelwave.decompress(stream, max_bytes=size)
    e = surfelwave.error(surfels, decoded)
    n = len(decoded["positions"])
    print(f"{size:6d} bytes: {n:5d} surfels, E_RMS {e['e_rms_dbb']:.5f} d_bb, D2 PSNR {e['d2_psnr']:.2f} dB")
