#!/usr/bin/env python3
"""Codec speed and memory (issue 6): compress at 1 bpp and decompress, per stage, on the bunny
(its 34,834 referenced vertices) and on the armadillo surfelized to 134k and 1.28M surfels.

  bench/speed_bench.py [--build build] [--out build/speed] [--sizes 134000,1280000] [--timeout 600]

Times are wall-clock milliseconds from the CLI's own --json report (reading and writing files
included in "ms"); peak_rss_mb is the process's peak resident set. The level search holds the trial
files' resampling, transform and coding; when its best trial is the file (geometry only), those
stages are not listed again (0).
"""
import argparse, json, os, subprocess, sys

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, '..', '..', 'shared', 'data'))


def run(args, timeout):
    done = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed ({done.returncode}): {done.stderr.strip()}")
    return done.stdout


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--build', default=os.path.join(HERE, '..', 'build'))
    ap.add_argument('--out', default=None)
    ap.add_argument('--sizes', default='134000,1280000')
    ap.add_argument('--timeout', type=float, default=900)
    a = ap.parse_args()
    sw = os.path.join(a.build, 'surfelwave')
    out = a.out or os.path.join(a.build, 'speed')
    os.makedirs(out, exist_ok=True)
    inputs = []
    bunny = os.path.join(out, 'bunny.ply')
    run([sw, 'convert', os.path.join(DATA, 'bunny', 'stanford-bunny.obj'), bunny], a.timeout)
    inputs.append(('bunny', bunny))
    for size in (int(s) for s in a.sizes.split(',') if s):
        path = os.path.join(out, f'armadillo-{size}.ply')
        if not os.path.exists(path):
            run([sw, 'surfelize', os.path.join(DATA, 'armadillo', 'armadillo-libigl.obj'), path, '--count', str(size),
                 '--seed', '1'], a.timeout)
        inputs.append((f'armadillo {size // 1000}k', path))
    print('| input | surfels | compress ms | (map / area warp / level search / resample / transform / code) | peak MB | decompress ms '
          '| peak MB |')
    print('|---|---|---|---|---|---|---|')
    for name, path in inputs:
        sfw, dec = os.path.join(out, 'x.sfw'), os.path.join(out, 'x-dec.ply')
        try:
            c = json.loads(run([sw, 'compress', path, sfw, '--bpp', '1', '--json'], a.timeout))
            d = json.loads(run([sw, 'decompress', sfw, dec, '--json'], a.timeout))
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            print(f'| {name} | | failed: {str(e)[:120]} | | | | |')
            continue
        st = c['stages']
        stages = ' / '.join(f'{st.get(k, 0):.0f}' for k in ('map', 'area warp', 'level search', 'resample', 'transform', 'code'))
        print(f"| {name} | {c['surfels_in']} | {c['ms']:.0f} | {stages} | {c['peak_rss_mb']:.0f} | {d['ms']:.0f} | "
              f"{d['peak_rss_mb']:.0f} |", flush=True)


if __name__ == '__main__':
    main()
