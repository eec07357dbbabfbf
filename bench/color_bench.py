#!/usr/bin/env python3
"""Geometry/colour bit split of surfelwave on textured surfaces, against Draco with colour (issue 7).

Inputs: Spot surfelized with its texture (60k surfels; more with --counts) and the chameleon (a real
coloured surfel set, whose map folds: its runs get --allow-folds). Each input is mapped once
(`surfelwave map --refs 100`) and the map reused (`compress --sphere`). Every mode of MODES (the
compress flags that choose joint or split colour coding) runs at every rate; each decode is measured
by `surfelwave error` (E_RMS in d_bb units, D2 PSNR, Y and YUV PSNR) and by a combined measure
  D = 3 10^(-D2/10) + lambda 10^(-Y/10)   (D2 MSE / peak^2 + lambda Y MSE / 255^2),
  combined_psnr = 10 log10(1 / D),        lambda = --color-importance.
Draco (`draco_encoder -point_cloud`, x y z nx ny nz + uchar red green blue, -cl 10) runs at qp 6..12.
Each auto file's geometry is also checked against the geometry coded alone (--no-color), D2 PSNR
side by side, at two sizes: the file's bytes less its colour stream and the split header's colour
fields, so that all its masks count as geometry (mode geometry-only), and the geometry-only header,
the hole mask and the geometry stream alone (mode geometry-stream: the snap and outlier masks,
which serve the refinement to the colour grid, not counted).
Writes color.csv, color-y_psnr.png, color-combined_psnr.png and <input>-renders.png (original and
the auto decodes at 0.5, 1, 4 bpp) into OUT_DIR; a markdown table and the issue's targets go to
stdout, progress to stderr. A failure of one run is recorded (column `error`) and the bench goes on.

  bench/color_bench.py [--build build] [--out build/color] [--counts 60000,100000] [--modes ...]
                       [--rates ...] [--color-importance 0.01] [--no-draco] [--quick]
"""
import argparse, csv, json, math, os, sys, time

import numpy as np

from rd_bench import header_bytes, read_ply_vertices, run

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, '..', '..', 'shared', 'data'))
SPOT_MESH, SPOT_TEXTURE = 'spot/spot_triangulated.obj', 'spot/spot_texture.png'
CHAMELEON = 'chameleon/chameleon4k.pts'
MODES = {  # mode name -> flags of `surfelwave compress`
    'joint': ['--joint-color'],  # the paper's joint KLT of x, y, z, r, g, b
    'split-0.1': ['--color-share', '0.1'],  # separate streams, that fraction of the bits for colour
    'split-0.25': ['--color-share', '0.25'],
    'split-0.5': ['--color-share', '0.5'],
    'auto': [],  # the default: automatic split
    'auto-fine': ['--color-level-offset', '1'],  # automatic split, colour on a grid one level finer
}
SPLITS = ('split-0.1', 'split-0.25', 'split-0.5')
RATES = [0.5, 1, 2, 4, 8]
DRACO_QP = range(6, 13)
RENDER_MODE, RENDER_RATES = 'auto', [0.5, 1, 4]
VIEWS = {'spot': '135,20', 'chameleon': '90,20'}  # AZIMUTH,ELEVATION showing the face and the texture
TARGETS = [(2, 31.9), (4, 32.6), (8, 43.0)]  # Spot 60k auto: Y-PSNR at <= bpp must reach dB
LOSSLESS_DB = 999  # `error` caps an exact match's PSNR at 999.99


def log(*args):
    print(*args, file=sys.stderr, flush=True)


def reason(err):
    """A failed run's exit code and stderr on one line (without the command)."""
    text = str(err).split(' failed ', 1)[-1].replace('Run with --help for more information.', '')
    return ' '.join(text.split())


def write_draco_ply(path, v):
    """x y z nx ny nz as float, red green blue as uchar: what Draco's PLY reader takes (no double)."""
    names = [n for n in ('x', 'y', 'z', 'nx', 'ny', 'nz', 'red', 'green', 'blue') if n in v.dtype.names]
    types = [('u1', 'uchar') if n in ('red', 'green', 'blue') else ('<f4', 'float') for n in names]
    out = np.empty(len(v), dtype=[(n, t[0]) for n, t in zip(names, types)])
    for n in names:
        out[n] = v[n]
    with open(path, 'wb') as f:
        f.write(f'ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n'.encode())
        f.write(''.join(f'property {t[1]} {n}\n' for n, t in zip(names, types)).encode() + b'end_header\n')
        f.write(out.tobytes())


def combined_psnr(d2_psnr, y_psnr, importance):
    if d2_psnr is None or y_psnr is None:
        return None
    return 10 * math.log10(1 / (3 * 10 ** (-d2_psnr / 10) + importance * 10 ** (-y_psnr / 10)))


def measure(sw, ref, dec, n, nbytes, importance):
    e = json.loads(run([sw, 'error', ref, dec, '--json']))
    return dict(bytes=nbytes, bits_per_surfel=8 * nbytes / n, e_rms_dbb=e['e_rms_dbb'], d2_psnr=e['d2_psnr'],
                y_psnr=e['y_psnr'], yuv_psnr=e['yuv_psnr'],
                combined_psnr=combined_psnr(e['d2_psnr'], e['y_psnr'], importance))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--build', default=os.path.join(HERE, '..', 'build'))
    ap.add_argument('--out', default=None)
    ap.add_argument('--counts', default='60000', help='surfel counts of Spot')
    ap.add_argument('--no-chameleon', action='store_true')
    ap.add_argument('--modes', default=','.join(MODES))
    ap.add_argument('--rates', default=','.join(str(r) for r in RATES))
    ap.add_argument('--color-importance', type=float, default=0.01, help='lambda of the combined measure')
    ap.add_argument('--draco-qp', default=','.join(str(q) for q in DRACO_QP))
    ap.add_argument('--draco-qn', type=int, default=8, help='Draco normal bits (negative: no normals)')
    ap.add_argument('--no-draco', action='store_true')
    ap.add_argument('--quick', action='store_true', help='smoke test: Spot 60k, rates 1,4, modes joint,auto')
    a = ap.parse_args()
    if a.quick:
        a.counts, a.no_chameleon, a.rates, a.modes = '60000', True, '1,4', 'joint,auto'
    sw = os.path.join(a.build, 'surfelwave')
    out = a.out or os.path.join(a.build, 'color')
    os.makedirs(out, exist_ok=True)
    rates, modes = [float(r) for r in a.rates.split(',')], a.modes.split(',')
    for m in modes:
        if m not in MODES:
            sys.exit(f'unknown mode {m}; known: {", ".join(MODES)}')
    inputs = []  # (name, kind, reference PLY, extra compress flags)
    for count in (int(c) for c in a.counts.split(',')):
        name = f'spot{count // 1000}k'
        ref = os.path.join(out, f'{name}.ply')
        run([sw, 'surfelize', os.path.join(DATA, SPOT_MESH), ref, '--count', str(count), '--seed', '1',
             '--texture', os.path.join(DATA, SPOT_TEXTURE)])
        inputs.append((name, 'spot', ref, []))
    if not a.no_chameleon:
        ref = os.path.join(out, 'chameleon.ply')
        run([sw, 'convert', os.path.join(DATA, CHAMELEON), ref])
        inputs.append(('chameleon', 'chameleon', ref, ['--allow-folds']))

    rows = []
    for name, kind, ref, extra in inputs:
        v = read_ply_vertices(ref)
        n = len(v)
        mapped = os.path.join(out, f'{name}-map.ply')
        try:
            m = json.loads(run([sw, 'map', ref, '--refs', '100', '--out', mapped, '--json']))
            log(f'{name}: {n} surfels, map {m["ms"]:.0f} ms, folded {m["folded_fraction"]}')
        except RuntimeError as err:
            log(f'{name}: map failed: {err}')
            rows.append(dict(input=name, surfels=n, mode='map', error=reason(err)))
            continue
        for mode in modes:
            for rate in rates:
                stem = os.path.join(out, f'{name}-{mode}-{rate}')
                row = dict(input=name, surfels=n, mode=mode, bpp_target=rate)
                try:
                    c = json.loads(run([sw, 'compress', ref, stem + '.sfw', '--bpp', str(rate), '--sphere', mapped,
                                        '--json'] + extra + MODES[mode]))
                    run([sw, 'decompress', stem + '.sfw', stem + '.ply'])
                    row.update(measure(sw, ref, stem + '.ply', n, c['bytes'], a.color_importance),
                               color_share=c.get('color_share', ''), compress_ms=c['ms'])
                    log(f'  {mode:10} {rate:4} bpp: {c["bytes"]:7} B  E_RMS {row["e_rms_dbb"]:.3e}  '
                        f'D2 {row["d2_psnr"]:.2f}  Y {fmt(row["y_psnr"])}  combined {fmt(row["combined_psnr"])}')
                except RuntimeError as err:
                    row['error'] = reason(err)
                    log(f'  {mode:10} {rate:4} bpp: FAILED {row["error"]}')
                rows.append(row)
                if mode == 'auto' and not row.get('error') and c.get('split_color'):
                    for alone, nbytes in (('geometry-only', c['bytes'] - c['color_stream_bytes'] - c['header_bytes']),
                                          ('geometry-stream', c['trim_mask_bytes'] + c['geometry_stream_bytes'])):
                        rows.append(geometry_only(sw, name, ref, mapped, extra, rate, alone,
                                                  nbytes + header_bytes(n), n, a.color_importance, out))
        if not a.no_draco:
            draco(sw, name, ref, v, out, a, rows)
        renders(sw, name, kind, ref, out, rows)

    fields = ['input', 'surfels', 'mode', 'bpp_target', 'draco_qp', 'bytes', 'bits_per_surfel', 'e_rms_dbb',
              'd2_psnr', 'y_psnr', 'yuv_psnr', 'color_share', 'compress_ms', 'combined_psnr', 'error']
    with open(os.path.join(out, 'color.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=fields, restval='')
        w.writeheader()
        w.writerows(rows)
    plot(rows, modes, out, a.color_importance)
    table(rows, modes, rates)




def geometry_only(sw, name, ref, mapped, extra, rate, kind, nbytes, n, importance, out):
    """The geometry coded alone in nbytes bytes (row mode `kind`)."""
    stem = os.path.join(out, f'{name}-{kind}-{rate}')
    row = dict(input=name, surfels=n, mode=kind, bpp_target=rate)
    try:
        g = json.loads(run([sw, 'compress', ref, stem + '.sfw', '--bytes', str(nbytes), '--no-color', '--sphere',
                            mapped, '--json'] + extra))
        run([sw, 'decompress', stem + '.sfw', stem + '.ply'])
        row.update(measure(sw, ref, stem + '.ply', n, g['bytes'], importance), compress_ms=g['ms'])
        log(f'  {kind:10} {rate:4} bpp: {g["bytes"]:7} B  D2 {row["d2_psnr"]:.2f} (the geometry alone)')
    except RuntimeError as err:
        row['error'] = reason(err)
        log(f'  {kind:10} {rate:4} bpp: FAILED {row["error"]}')
    return row


def draco(sw, name, ref, v, out, a, rows):
    src = os.path.join(out, f'{name}-draco-in.ply')
    write_draco_ply(src, v)
    for qp in (int(q) for q in a.draco_qp.split(',')):
        drc, dec = os.path.join(out, f'{name}-qp{qp}.drc'), os.path.join(out, f'{name}-qp{qp}-dec.ply')
        row = dict(input=name, surfels=len(v), mode='draco', draco_qp=qp)
        try:
            t0 = time.time()
            run(['draco_encoder', '-point_cloud', '-i', src, '-o', drc, '-qp', str(qp), '-qn', str(a.draco_qn),
                 '-cl', '10'])
            row['compress_ms'] = 1e3 * (time.time() - t0)
            run(['draco_decoder', '-i', drc, '-o', dec])
            row.update(measure(sw, ref, dec, len(v), os.path.getsize(drc), a.color_importance))
            if row['y_psnr'] is None:
                log(f'  draco qp {qp}: the decoded file has no colour')
            log(f'  draco qp {qp:2}: {row["bytes"]:7} B  {row["bits_per_surfel"]:6.2f} bpp  E_RMS '
                f'{row["e_rms_dbb"]:.3e}  D2 {row["d2_psnr"]:.2f}  Y {fmt(row["y_psnr"])}')
        except RuntimeError as err:
            row['error'] = reason(err)
            log(f'  draco qp {qp}: FAILED {row["error"]}')
        rows.append(row)


def renders(sw, name, kind, ref, out, rows):
    """The original and the RENDER_MODE decodes at RENDER_RATES side by side, with a caption row."""
    from PIL import Image, ImageDraw, ImageFont
    view = ['--size', '400x400', '--view', VIEWS[kind]]
    panels = [(ref, 'original')]
    for rate in RENDER_RATES:
        done = [r for r in rows if r['input'] == name and r['mode'] == RENDER_MODE and r.get('bpp_target') == rate
                and 'bytes' in r]
        for r in done:
            ply = os.path.join(out, f"{name}-{RENDER_MODE}-{r['bpp_target']}.ply")
            panels.append((ply, f"{rate:g} bpp ({r['bytes']} bytes)"))
    if len(panels) == 1:
        log(f'{name}: no {RENDER_MODE} decodes to render')
        return
    images = []
    for i, (ply, _) in enumerate(panels):
        png = os.path.join(out, f'{name}-render-{i}.png')
        run([sw, 'render', ply, png] + view)
        images.append(Image.open(png).convert('RGB'))
    w, h, caption = images[0].width, images[0].height, 30
    sheet = Image.new('RGB', (w * len(images), h + caption), 'white')
    from matplotlib import font_manager  # its DejaVu Sans: PIL's default font is tiny and fixed-size
    draw, font = ImageDraw.Draw(sheet), ImageFont.truetype(font_manager.findfont('DejaVu Sans'), 18)
    for i, (image, (_, text)) in enumerate(zip(images, panels)):
        sheet.paste(image, (i * w, caption))
        draw.text((i * w + w // 2, caption // 2), text, fill='black', font=font, anchor='mm')
    sheet.save(os.path.join(out, f'{name}-renders.png'))
    log(f'{name}: renders -> {name}-renders.png')


def fmt(x, spec='.2f'):
    if x is None or x == '':
        return '-'
    return 'lossless' if x >= LOSSLESS_DB else format(x, spec)


def plot(rows, modes, out, importance):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    inputs = list(dict.fromkeys(r['input'] for r in rows))
    for metric, label in (('y_psnr', 'Y PSNR (dB)'), ('combined_psnr', f'combined PSNR (dB), lambda {importance:g}')):
        fig, axes = plt.subplots(1, len(inputs), figsize=(4.5 * len(inputs), 3.8), squeeze=False)
        for ax, name in zip(axes[0], inputs):
            for mode in modes + ['draco']:
                ok = [r for r in rows if r['input'] == name and r['mode'] == mode and r.get(metric) is not None
                      and 'bytes' in r]
                pts = sorted((r['bits_per_surfel'], r[metric]) for r in ok if r[metric] < LOSSLESS_DB)
                if len(pts) < len(ok):
                    ax.text(0.02, 0.02, f'{mode}: {len(ok) - len(pts)} points with exact colours (not plotted)',
                            transform=ax.transAxes, fontsize=8)
                if pts:
                    ax.plot(*zip(*pts), 's--' if mode == 'draco' else 'o-', label=mode, markersize=4)
            ax.set_xscale('log')
            ax.set_title(name)
            ax.set_xlabel('bits per surfel')
            ax.grid(True, which='both', alpha=0.3)
        axes[0][0].set_ylabel(label)
        axes[0][0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out, f'color-{metric}.png'), dpi=90)
        plt.close(fig)


def table(rows, modes, rates):
    inputs = list(dict.fromkeys(r['input'] for r in rows))
    find = lambda name, mode, rate: next((r for r in rows if r['input'] == name and r['mode'] == mode
                                          and r.get('bpp_target') == rate), None)
    failures = [r for r in rows if r.get('error')]
    for name in inputs:
        print(f'\n### {name}: E_RMS (d_bb) / D2 PSNR / Y PSNR (dB)\n')
        print('| bpp | ' + ' | '.join(modes) + ' |')
        print('|---' * (len(modes) + 1) + '|')
        for rate in rates:
            cells = []
            for mode in modes:
                r = find(name, mode, rate)
                cells.append('-' if r is None else 'failed' if r.get('error') else
                             f"{r['e_rms_dbb']:.2e} / {r['d2_psnr']:.1f} / {fmt(r['y_psnr'], '.1f')}")
            print(f'| {rate:g} | ' + ' | '.join(cells) + ' |')
        draco_rows = [r for r in rows if r['input'] == name and r['mode'] == 'draco' and 'bytes' in r]
        if draco_rows:
            print('\nDraco: ' + ', '.join(f"qp {r['draco_qp']} {r['bits_per_surfel']:.2f} bpp "
                                          f"{r['e_rms_dbb']:.2e} / {r['d2_psnr']:.1f} / {fmt(r['y_psnr'], '.1f')}"
                                          for r in draco_rows))
    print('\n### Targets\n')
    for bound, need in TARGETS:
        tested = [r for r in rates if r <= bound]
        r = find('spot60k', 'auto', max(tested)) if tested else None
        if r is None or r.get('error') or r.get('y_psnr') is None:
            print(f'- Spot 60k auto Y-PSNR at <= {bound:g} bpp >= {need}: not measured')
            continue
        verdict = 'met' if r['y_psnr'] >= need else 'MISSED'
        print(f"- Spot 60k auto Y-PSNR at <= {bound:g} bpp >= {need}: {r['y_psnr']:.2f} dB at {r['bpp_target']:g} bpp "
              f"({r['bits_per_surfel']:.3f} actual{'' if max(tested) == bound else f', {bound:g} not tested'}): "
              f'{verdict}')
    print('\n### auto against the best fixed split (combined PSNR)\n')
    for name in inputs:
        for rate in rates:
            auto = find(name, 'auto', rate)
            splits = [(find(name, m, rate), m) for m in SPLITS]
            splits = [(r['combined_psnr'], m) for r, m in splits if r and r.get('combined_psnr') is not None]
            if auto is None or auto.get('combined_psnr') is None or not splits:
                continue
            best, mode = max(splits)
            diff = auto['combined_psnr'] - best
            flag = '  <-- auto worse by more than 0.3 dB' if diff < -0.3 else ''
            print(f"- {name} {rate:g} bpp: auto {auto['combined_psnr']:.2f} dB, best split {mode} {best:.2f} dB, "
                  f'difference {diff:+.2f} dB{flag}')
    for kind, title in (('geometry-only', 'all but the colour stream and the colour header fields'),
                        ('geometry-stream', 'the geometry stream and the hole mask, with a geometry header')):
        print(f'\n### auto against the geometry coded alone in {title} (D2 PSNR)\n')
        for name in inputs:
            for rate in rates:
                auto, alone = find(name, 'auto', rate), find(name, kind, rate)
                if not auto or not alone or auto.get('error') or alone.get('error'):
                    continue
                diff = auto['d2_psnr'] - alone['d2_psnr']
                verdict = 'no worse' if diff >= 0 else 'WORSE'
                print(f"- {name} {rate:g} bpp: auto D2 {auto['d2_psnr']:.2f} dB, geometry alone ({alone['bytes']} B) "
                      f"{alone['d2_psnr']:.2f} dB, difference {diff:+.2f} dB: {verdict}")
    if failures:
        print('\n### Failures\n')
        for r in failures:
            print(f"- {r['input']} {r['mode']} {r.get('bpp_target', r.get('draco_qp', ''))}: {r['error']}")


if __name__ == '__main__':
    main()
