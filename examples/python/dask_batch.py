"""Compresses several models side by side on a Dask cluster and prints a table.

    python3 dask_batch.py [MODEL ...] [--bpp 2] [--workers 2] [--count 5000] [--out DIR]

MODELs are files the library reads (PLY, OBJ, OFF, PTS), or generated:SHAPE for a generated one
(SHAPE one of surfelwave.SHAPES); without any, three generated shapes. Each task loads its model,
compresses it, decodes the stream and measures it. The cluster is a distributed.LocalCluster of
worker threads in this process: the module releases the GIL while it works, so the workers run in
parallel without pickling any arrays, and nothing listens on a network port. The streams are the
ones surfelwave.compress gives in a single process, whatever the number of workers or threads.
With --out, each stream is written there as NAME.sfw.
"""
import argparse
import logging
import os
import pathlib

import surfelwave

GENERATED = ["generated:sphere", "generated:ellipsoid", "generated:blob"]


def load_model(spec, count):
    """The surfels of `spec`: a file, or generated:SHAPE with `count` surfels."""
    if spec.startswith("generated:"):
        return surfelwave.generate(spec.split(":", 1)[1], count=count, resolution=96)
    return surfelwave.load_surfels(spec)


def model_name(spec):
    return spec.split(":", 1)[1] if spec.startswith("generated:") else pathlib.Path(spec).stem


def compress_and_measure(spec, count, bpp, threads):
    """One task: the stream of `spec` at `bpp` bits per surfel, and the error of its decoded surface."""
    surfels = load_model(spec, count)
    stream, report = surfelwave.compress(surfels, bpp=bpp, threads=threads)
    decoded, _ = surfelwave.decompress(stream, threads=threads)
    error = surfelwave.error(surfels, decoded, threads=threads)
    return {"name": model_name(spec), "stream": stream, "surfels": report["surfels_in"], "bytes": len(stream),
            "bpp": report["bits_per_surfel"], "e_rms_dbb": error["e_rms_dbb"], "d2_psnr": error["d2_psnr"],
            "ms": report["ms"]}


def run_batch(specs, *, bpp=2.0, workers=2, count=5000):
    """The results of compress_and_measure for every spec, in order, computed on `workers` Dask workers."""
    from distributed import Client, LocalCluster

    threads = max(1, (os.cpu_count() or 1) // workers)  # OpenMP threads per task: the cores shared out
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=False, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        futures = [client.submit(compress_and_measure, spec, count, bpp, threads, pure=False) for spec in specs]
        return client.gather(futures)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", help="input files or generated:SHAPE (default: three generated shapes)")
    parser.add_argument("--bpp", type=float, default=2.0, help="bits per input surfel")
    parser.add_argument("--workers", type=int, default=2, help="Dask workers (one thread each)")
    parser.add_argument("--count", type=int, default=5000, help="surfels of each generated model")
    parser.add_argument("--out", type=pathlib.Path, help="folder for the .sfw streams")
    args = parser.parse_args()

    results = run_batch(args.models or GENERATED, bpp=args.bpp, workers=args.workers, count=args.count)
    print(f"{'model':<12} {'surfels':>8} {'bytes':>7} {'bpp':>6} {'E_RMS':>9} {'D2 PSNR':>8} {'ms':>7}")
    for r in results:
        print(f"{r['name']:<12} {r['surfels']:8d} {r['bytes']:7d} {r['bpp']:6.3f} {r['e_rms_dbb']:9.6f} "
              f"{r['d2_psnr']:8.2f} {r['ms']:7.0f}")
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / f"{r['name']}.sfw").write_bytes(r["stream"])


if __name__ == "__main__":
    main()
