#!/usr/bin/env python3
"""Rate-distortion of surfelwave against Draco on the shared genus-0 models (issue 6).

For each model (mesh vertices as surfels, normals from the mesh): surfelwave at the listed rates,
Draco (`draco_encoder -point_cloud`, positions only, -cl 10) at qp 4..12, both measured by our
`surfelwave error` (E_RMS in d_bb units, D2 PSNR with peak = d_bb of the input). Writes rd.csv
and one PNG per metric (E_RMS and D2 PSNR against bits per surfel) into OUT_DIR.

  bench/rd_bench.py [--build build] [--out build/rd] [--models bunny,max-planck,...] [--rates ...]
                    [--no-draco] [--compress-args "--area-warp 0"]

The map is computed once per model (`surfelwave map`) and reused (`compress --sphere`); its time is
reported in the CSV as map_ms. Progress goes to stderr.

The embedding check (issue 6: a K-byte prefix of a larger stream against a file compressed at K
bytes): each model's file at the highest rate is cut at every lower rate's file size and decoded
(`decompress --max-bytes K`); its rows have codec `surfelwave-prefix`, and a second table gives the
differences with the grid level each file chose (`--no-prefix` skips it). With it, the same file
is put out on the two grid levels below its own (`decompress --level`, the coded surface at the
coarser grid's vertices): codec `surfelwave-coarser`, setting = the output level.
"""
import argparse, csv, json, os, shlex, subprocess, sys, time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, '..', '..', 'shared', 'data'))
MODELS = {
    'bunny': 'bunny/stanford-bunny.obj',
    'max-planck': 'max-planck/maxplanck.ply',
    'armadillo': 'armadillo/armadillo.obj',
    'lion': 'lion/lion.off',
    'spot': 'spot/spot_triangulated.obj',
}
RATES = [0.06, 0.1, 0.17, 0.25, 0.5, 1, 2, 4]
DRACO_QP = range(4, 13)


def header_bytes(surfels):
    """A geometry-only .sfw header (docs/FORMAT.md, version 2.0): 44 bytes and the LEB128 surfel count."""
    count = 1
    while surfels >= 1 << (7 * count):
        count += 1
    return 44 + count


def run(args, **kw):
    done = subprocess.run(args, capture_output=True, text=True, **kw)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed ({done.returncode}): {done.stderr.strip()}")
    return done.stdout


PLY_TYPES = {'float': 'f4', 'float32': 'f4', 'double': 'f8', 'float64': 'f8', 'uchar': 'u1', 'uint8': 'u1',
             'char': 'i1', 'int8': 'i1', 'short': 'i2', 'int16': 'i2', 'ushort': 'u2', 'uint16': 'u2',
             'int': 'i4', 'int32': 'i4', 'uint': 'u4', 'uint32': 'u4'}


def read_ply_vertices(path):
    """The vertex element of a binary or ASCII PLY (what our tools write) as a numpy structured array."""
    with open(path, 'rb') as f:
        props, count, fmt, in_vertex = [], 0, None, False
        while True:
            line = f.readline().decode('ascii', 'replace').split()
            if not line:
                continue
            if line[0] == 'format':
                fmt = line[1]
            elif line[0] == 'element':
                in_vertex = line[1] == 'vertex'
                count = int(line[2]) if in_vertex else count
            elif line[0] == 'property' and in_vertex:
                props.append((line[-1], PLY_TYPES[line[1]]))
            elif line[0] == 'end_header':
                break
        if fmt == 'ascii':
            rows = np.loadtxt(f, max_rows=count, usecols=range(len(props)), ndmin=2)
            v = np.empty(count, dtype=[(n, t) for n, t in props])
            for k, (n, _) in enumerate(props):
                v[n] = rows[:, k]
            return v
        endian = '<' if fmt == 'binary_little_endian' else '>'
        dtype = np.dtype([(n, endian + t) for n, t in props])
        return np.frombuffer(f.read(dtype.itemsize * count), dtype=dtype, count=count)


def read_ply_positions(path):
    """x, y, z of a PLY's vertices, float64 (N, 3)."""
    v = read_ply_vertices(path)
    return np.stack([v['x'], v['y'], v['z']], axis=1).astype(np.float64)


def write_ply_positions(path, p):
    with open(path, 'wb') as f:
        f.write(f"ply\nformat binary_little_endian 1.0\nelement vertex {len(p)}\n"
                "property float x\nproperty float y\nproperty float z\nend_header\n".encode())
        f.write(p.astype('<f4').tobytes())


def error(sw, ref, test):
    return json.loads(run([sw, 'error', ref, test, '--json']))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--build', default=os.path.join(HERE, '..', 'build'))
    ap.add_argument('--out', default=None)
    ap.add_argument('--models', default=','.join(MODELS))
    ap.add_argument('--rates', default=','.join(str(r) for r in RATES))
    ap.add_argument('--no-draco', action='store_true')
    ap.add_argument('--no-prefix', action='store_true', help='skip the embedding check')
    ap.add_argument('--compress-args', default='', help='extra flags for every `surfelwave compress`, e.g. "--area-warp 0"')
    a = ap.parse_args()
    sw = os.path.join(a.build, 'surfelwave')
    out = a.out or os.path.join(a.build, 'rd')
    os.makedirs(out, exist_ok=True)
    rates = [float(r) for r in a.rates.split(',')]
    rows, prefixes = [], []
    for name in a.models.split(','):
        src = os.path.join(DATA, MODELS[name])
        ref = os.path.join(out, f'{name}.ply')
        run([sw, 'convert', src, ref])
        n = len(read_ply_positions(ref))
        start = time.time()
        mapped = os.path.join(out, f'{name}-map.ply')
        map_report = json.loads(run([sw, 'map', ref, '--out', mapped, '--json']))
        coded = {}  # rate: (file, compress report)
        print(f'{name}: {n} surfels, map {map_report["ms"]:.0f} ms, folded {map_report["folded_fraction"]}',
              file=sys.stderr)
        for rate in rates:
            sfw = os.path.join(out, f'{name}-{rate}.sfw')
            dec = os.path.join(out, f'{name}-{rate}-dec.ply')
            if rate * n / 8 < header_bytes(n) + 8:
                print(f'  surfelwave {rate:5} bpp: {rate * n / 8:.0f} bytes do not hold the header; skipped',
                      file=sys.stderr)
                continue
            try:
                c = json.loads(run([sw, 'compress', ref, sfw, '--bpp', str(rate), '--sphere', mapped, '--no-color',
                                    '--json'] + shlex.split(a.compress_args)))
            except RuntimeError as err:  # e.g. a budget that does not hold the header and the hole mask
                print(f'  surfelwave {rate:5} bpp: failed, skipped: {str(err).splitlines()[-1]}', file=sys.stderr)
                continue
            d = json.loads(run([sw, 'decompress', sfw, dec, '--json']))
            e = error(sw, ref, dec)
            rows.append(dict(model=name, codec='surfelwave', setting=rate, surfels=n, bytes=c['bytes'],
                             bpp=8 * c['bytes'] / n, e_rms_dbb=e['e_rms_dbb'], d1_psnr=e['d1_psnr'],
                             d2_psnr=e['d2_psnr'], hausdorff_dbb=e['hausdorff_dbb'],
                             encode_ms=c['ms'], decode_ms=d['ms'], map_ms=map_report['ms']))
            coded[rate] = (sfw, c)
            print(f'  surfelwave {rate:5} bpp: {c["bytes"]:6} B  E_RMS {e["e_rms_dbb"]:.3e}  D2 {e["d2_psnr"]:.2f} dB',
                  file=sys.stderr)
        if not a.no_prefix and len(coded) > 1:
            top = max(coded)
            top_sfw, top_c = coded[top]
            for rate, (_, c) in sorted(coded.items()):
                if rate == top:
                    continue
                dec = os.path.join(out, f'{name}-{top}-prefix-{c["bytes"]}-dec.ply')
                entry = dict(model=name, rate=rate, bytes=c['bytes'], level=c['level'],
                             outliers=c.get('outlier_vertices', 0), top=top, top_level=top_c['level'],
                             top_outliers=top_c.get('outlier_vertices', 0))
                try:
                    d = json.loads(run([sw, 'decompress', top_sfw, dec, '--max-bytes', str(c['bytes']), '--json']))
                    e = error(sw, ref, dec)
                except RuntimeError as err:  # a prefix without the header and the hole mask, or one point
                    reason = str(err).splitlines()[-1].split(': ')[-1]
                    prefixes.append(dict(entry, failed=reason))
                    print(f'  prefix of {top} bpp at {c["bytes"]:6} B: does not decode or measure: {reason}',
                          file=sys.stderr)
                    continue
                rows.append(dict(model=name, codec='surfelwave-prefix', setting=rate, surfels=n, bytes=c['bytes'],
                                 bpp=8 * c['bytes'] / n, e_rms_dbb=e['e_rms_dbb'], d1_psnr=e['d1_psnr'],
                                 d2_psnr=e['d2_psnr'], hausdorff_dbb=e['hausdorff_dbb'], encode_ms='',
                                 decode_ms=d['ms'], map_ms=''))
                prefixes.append(dict(entry, e_rms_dbb=e['e_rms_dbb'], d2_psnr=e['d2_psnr']))
                print(f'  prefix of {top} bpp at {c["bytes"]:6} B: E_RMS {e["e_rms_dbb"]:.3e}  D2 {e["d2_psnr"]:.2f} dB',
                      file=sys.stderr)
            for level in (top_c['level'] - 1, top_c['level'] - 2):
                if level < 1:
                    continue
                dec = os.path.join(out, f'{name}-{top}-level-{level}-dec.ply')
                d = json.loads(run([sw, 'decompress', top_sfw, dec, '--level', str(level), '--json']))
                e = error(sw, ref, dec)
                rows.append(dict(model=name, codec='surfelwave-coarser', setting=level, surfels=n,
                                 bytes=top_c['bytes'], bpp=8 * top_c['bytes'] / n, e_rms_dbb=e['e_rms_dbb'],
                                 d1_psnr=e['d1_psnr'], d2_psnr=e['d2_psnr'], hausdorff_dbb=e['hausdorff_dbb'],
                                 encode_ms='', decode_ms=d['ms'], map_ms=''))
                print(f'  {top} bpp file (level {top_c["level"]}) on level {level}: {d["surfels_out"]:6} surfels  '
                      f'E_RMS {e["e_rms_dbb"]:.3e}  D2 {e["d2_psnr"]:.2f} dB', file=sys.stderr)
        if a.no_draco:
            continue
        positions = os.path.join(out, f'{name}-xyz.ply')
        write_ply_positions(positions, read_ply_positions(ref))
        for qp in DRACO_QP:
            drc = os.path.join(out, f'{name}-qp{qp}.drc')
            dec = os.path.join(out, f'{name}-qp{qp}-dec.ply')
            t0 = time.time()
            run(['draco_encoder', '-point_cloud', '-i', positions, '-o', drc, '-qp', str(qp), '-cl', '10'])
            t1 = time.time()
            run(['draco_decoder', '-i', drc, '-o', dec])
            t2 = time.time()
            size = os.path.getsize(drc)
            e = error(sw, ref, dec)
            rows.append(dict(model=name, codec='draco', setting=qp, surfels=n, bytes=size, bpp=8 * size / n,
                             e_rms_dbb=e['e_rms_dbb'], d1_psnr=e['d1_psnr'], d2_psnr=e['d2_psnr'],
                             hausdorff_dbb=e['hausdorff_dbb'], encode_ms=1e3 * (t1 - t0),
                             decode_ms=1e3 * (t2 - t1), map_ms=''))
            print(f'  draco qp {qp:2}: {size:6} B  {8 * size / n:6.3f} bpp  E_RMS {e["e_rms_dbb"]:.3e}  '
                  f'D2 {e["d2_psnr"]:.2f} dB', file=sys.stderr)
    with open(os.path.join(out, 'rd.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    plot(rows, out)
    table(rows)
    if prefixes:
        prefix_table(rows, prefixes)


def plot(rows, out):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    models = list(dict.fromkeys(r['model'] for r in rows))
    for metric, label, log in (('e_rms_dbb', 'E_RMS (d_bb units)', True), ('d2_psnr', 'D2 PSNR (dB)', False)):
        fig, axes = plt.subplots(1, len(models), figsize=(4 * len(models), 3.6), squeeze=False)
        for ax, model in zip(axes[0], models):
            for codec, style in (('surfelwave', 'o-'), ('surfelwave-prefix', 'x:'), ('draco', 's--')):
                pts = sorted((r['bpp'], r[metric]) for r in rows if r['model'] == model and r['codec'] == codec)
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], style, label=codec, markersize=4)
            ax.set_xscale('log')
            if log:
                ax.set_yscale('log')
            ax.set_title(model)
            ax.set_xlabel('bits per surfel')
            ax.grid(True, which='both', alpha=0.3)
        axes[0][0].set_ylabel(label)
        axes[0][0].legend()
        fig.tight_layout()
        fig.savefig(os.path.join(out, f'rd-{metric}.png'), dpi=90)
        plt.close(fig)


def table(rows):
    print('| model | codec | setting | bytes | bpp | E_RMS (d_bb) | D2 PSNR (dB) | D1 PSNR (dB) |')
    print('|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['model']} | {r['codec']} | {r['setting']} | {r['bytes']} | {r['bpp']:.3f} | "
              f"{r['e_rms_dbb']:.3e} | {r['d2_psnr']:.2f} | {r['d1_psnr']:.2f} |")



def prefix_table(rows, prefixes):
    """The prefix of the highest rate's file against the file compressed at the prefix's size."""
    own = {(r['model'], r['setting']): r for r in rows if r['codec'] == 'surfelwave'}
    print()
    print('| model | bpp | bytes | level (own / top file) | outliers (own / top) | E_RMS own | E_RMS prefix | '
          'D2 own | D2 prefix | D2 prefix − own (dB) |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for p in prefixes:
        r = own[(p['model'], p['rate'])]
        if 'failed' in p:
            print(f"| {p['model']} | {p['rate']} | {p['bytes']} | {p['level']} / {p['top_level']} | "
                  f"{p['outliers']} / {p['top_outliers']} | {r['e_rms_dbb']:.3e} | — | {r['d2_psnr']:.2f} | — | "
                  f"does not decode: {p['failed']} |")
            continue
        print(f"| {p['model']} | {p['rate']} | {p['bytes']} | {p['level']} / {p['top_level']} | "
              f"{p['outliers']} / {p['top_outliers']} | {r['e_rms_dbb']:.3e} | {p['e_rms_dbb']:.3e} | "
              f"{r['d2_psnr']:.2f} | {p['d2_psnr']:.2f} | {p['d2_psnr'] - r['d2_psnr']:+.2f} |")


if __name__ == '__main__':
    main()
