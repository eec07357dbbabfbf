"""Compresses one model and measures prefixes of the stream.

    python3 compress_model.py [MODEL] [--bpp 2] [--prefixes 0.1 0.25 0.5 1] [--out DIR]

MODEL is any file the library reads (PLY, OBJ, OFF, PTS); without one a generated blob is used.
Every prefix of a .sfw stream that holds its header decodes; the table shows what each costs and how
close it comes (a fraction f decodes the header and f of the coefficient stream after it).
With --out, the stream, each decoded prefix (PLY) and a render of it (PNG) are written there.
"""
import argparse
import pathlib

import surfelwave


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", help="input model (default: a generated blob)")
    parser.add_argument("--bpp", type=float, default=2.0, help="bits per input surfel of the whole stream")
    parser.add_argument("--prefixes", type=float, nargs="+", default=[0.1, 0.25, 0.5, 1.0],
                        help="fractions of the coefficient stream to decode")
    parser.add_argument("--count", type=int, default=5000, help="surfels of the generated model")
    parser.add_argument("--out", type=pathlib.Path, help="folder for the stream, decoded PLYs and renders")
    args = parser.parse_args()

    if args.model:
        surfels = surfelwave.load_surfels(args.model)
        name = pathlib.Path(args.model).stem
    else:
        surfels = surfelwave.generate("blob", count=args.count, resolution=96)
        name = "blob"
    stream, report = surfelwave.compress(surfels, bpp=args.bpp)
    print(f"{name}: {report['surfels_in']} surfels -> {len(stream)} bytes ({report['bits_per_surfel']:.3f} bpp), "
          f"grid level {report['level']}, {'local' if report['local_frames'] else 'xyz'} frames, "
          f"map folded on {100 * report['folded_fraction']:.2f} % of the surfels, {report['ms']:.0f} ms")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / f"{name}.sfw").write_bytes(stream)

    print(f"{'bytes':>7} {'bpp':>7} {'surfels':>8} {'E_RMS':>9} {'D1 PSNR':>8} {'D2 PSNR':>8} {'Y-PSNR':>7}")
    for fraction in args.prefixes:
        header = report["header_bytes"]
        size = header + round(fraction * (len(stream) - header))
        decoded, _ = surfelwave.decompress(stream, max_bytes=size)
        e = surfelwave.error(surfels, decoded)
        y_psnr = f"{e['y_psnr']:7.2f}" if e["y_psnr"] is not None else f"{'-':>7}"
        print(f"{size:7d} {8 * size / report['surfels_in']:7.3f} {len(decoded['positions']):8d} "
              f"{e['e_rms_dbb']:9.6f} {e['d1_psnr']:8.2f} {e['d2_psnr']:8.2f} {y_psnr}")
        if args.out:
            surfelwave.write(args.out / f"{name}-{size}.ply", decoded)
            surfelwave.render(decoded, args.out / f"{name}-{size}.png", size=(400, 400))


if __name__ == "__main__":
    main()
