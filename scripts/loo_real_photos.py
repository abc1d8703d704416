#!/usr/bin/env python3
"""Leave-one-out colouring on real photos (issue 11, part 8).

Usage:
    python3 scripts/loo_real_photos.py DATASET [--photofuse target/release/photofuse]
        [--work /tmp/loo_work] [--holdout 0 8 16 24] [--subdiv 3] [--crops DIR]

DATASET is the folder `fountain_small_rgbd` (Zhou & Koltun, SIGGRAPH 2014): `image/*.jpg`
(640x480), `scene/key.log` (camera-to-world 4x4 per frame, in sorted image-name order) and
`scene/mesh.ply` (a decimated fused mesh). Nothing of the dataset is copied: the mesh is welded
and midpoint-subdivided into WORK, the cameras are written there as a COLMAP text model, and
photofuse reads the photos from DATASET/image.

For each held-out frame k: colour the mesh from the other photos with `photofuse colorize`
(`--correction consensus` and `--correction off`), render each coloured mesh into frame k's camera
(z-buffered rasterisation, colours interpolated from the vertices), then
  * PSNR without alignment over the pixels the mesh covers (seen by at least one photo), and
  * PSNR after a global homography: ECC (MOTION_HOMOGRAPHY, coarse to fine) maps the rendering's
    pixels onto the held-out photo; the photo is resampled into the rendering's frame and scored
    over the covered pixels (eroded by 3 px, and inside the warped photo).
Each rendering gets its own homography (so blur gains nothing from pose error).
Needs numpy, opencv-python-headless, plyfile.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import time

import cv2
import numpy as np
from plyfile import PlyData, PlyElement

FX = FY = 525.0
CX, CY = 319.5, 239.5
W, H = 640, 480


def read_key_log(path):
    lines = [l.split() for l in open(path) if l.strip()]
    poses = []
    for i in range(0, len(lines), 5):
        m = np.array([[float(x) for x in lines[i + r]] for r in range(1, 5)])
        poses.append(m)
    return poses


def weld_and_subdivide(mesh_path, levels):
    ply = PlyData.read(mesh_path)
    v = ply['vertex']
    xyz = np.stack([v['x'], v['y'], v['z']], 1).astype(np.float64)
    faces = np.vstack(ply['face']['vertex_indices']).astype(np.int64)
    uniq, inv = np.unique(np.round(xyz, 6), axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    verts = uniq
    faces = inv[faces]
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    for _ in range(levels):
        e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        e.sort(1)
        key = e[:, 0] * (len(verts) + 1) + e[:, 1]
        ukey, einv = np.unique(key, return_inverse=True)
        einv = einv.reshape(-1)
        ue = np.stack([ukey // (len(verts) + 1), ukey % (len(verts) + 1)], 1)
        mids = 0.5 * (verts[ue[:, 0]] + verts[ue[:, 1]])
        base = len(verts)
        verts = np.vstack([verts, mids])
        nf = len(faces)
        m01 = base + einv[:nf]
        m12 = base + einv[nf:2 * nf]
        m20 = base + einv[2 * nf:]
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        faces = np.concatenate([
            np.stack([a, m01, m20], 1),
            np.stack([m01, b, m12], 1),
            np.stack([m20, m12, c], 1),
            np.stack([m01, m12, m20], 1),
        ])
    return verts, faces


def write_mesh_ply(path, verts, faces):
    vert = np.empty(len(verts), dtype=[('x', 'f4'), ('y', 'f4'), ('z', 'f4')])
    vert['x'], vert['y'], vert['z'] = verts[:, 0], verts[:, 1], verts[:, 2]
    face = np.empty(len(faces), dtype=[('vertex_indices', 'i4', (3,))])
    face['vertex_indices'] = faces
    PlyData([PlyElement.describe(vert, 'vertex'), PlyElement.describe(face, 'face')]).write(path)


def rot_to_quat(R):
    # world-to-camera rotation -> qw qx qy qz (Hamilton, as COLMAP)
    t = np.trace(R)
    if t > 0:
        s = 0.5 / np.sqrt(t + 1.0)
        q = [0.25 / s, (R[2, 1] - R[1, 2]) * s, (R[0, 2] - R[2, 0]) * s, (R[1, 0] - R[0, 1]) * s]
    else:
        i = int(np.argmax(np.diag(R)))
        if i == 0:
            s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
            q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
        elif i == 1:
            s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
            q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
            q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def world_to_cam(c2w):
    R = c2w[:3, :3]
    # nearest rotation (key.log prints 6 digits)
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    Rw = R.T
    t = -Rw @ c2w[:3, 3]
    return Rw, t


def write_colmap(folder, names, poses, frames):
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, 'cameras.txt'), 'w') as f:
        f.write('# Camera list with one line of data per camera:\n')
        f.write(f'1 PINHOLE {W} {H} {FX} {FY} {CX} {CY}\n')
    with open(os.path.join(folder, 'images.txt'), 'w') as f:
        f.write('# IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n')
        for n, k in enumerate(frames, start=1):
            R, t = world_to_cam(poses[k])
            q = rot_to_quat(R)
            f.write(f'{n} {q[0]:.12f} {q[1]:.12f} {q[2]:.12f} {q[3]:.12f} {t[0]:.12f} {t[1]:.12f} {t[2]:.12f} 1 {names[k]}\n\n')
    with open(os.path.join(folder, 'points3D.txt'), 'w') as f:
        f.write('# 3D point list (empty)\n')


def render(verts, faces, colors, valid, c2w):
    """Z-buffered rasterisation of the mesh into the camera; colours interpolated (barycentric).
    Returns (image float32 HxWx3, mask of covered pixels whose three vertices are coloured)."""
    R, t = world_to_cam(c2w)
    pc = verts @ R.T + t
    z = pc[:, 2]
    with np.errstate(divide='ignore', invalid='ignore'):
        u = FX * pc[:, 0] / z + CX
        v = FY * pc[:, 1] / z + CY
    f = faces[(z[faces] > 0.05).all(1)]
    U, V, Z = u[f], v[f], z[f]
    x0 = np.floor(U.min(1) - 0.5).astype(np.int64) + 1  # first pixel centre >= min
    x1 = np.floor(U.max(1) - 0.5).astype(np.int64)
    y0 = np.floor(V.min(1) - 0.5).astype(np.int64) + 1
    y1 = np.floor(V.max(1) - 0.5).astype(np.int64)
    keep = (x1 >= 0) & (y1 >= 0) & (x0 < W) & (y0 < H) & (x1 >= x0) & (y1 >= y0)
    f, U, V, Z, x0, x1, y0, y1 = f[keep], U[keep], V[keep], Z[keep], x0[keep], x1[keep], y0[keep], y1[keep]
    span = np.maximum(x1 - x0, y1 - y0) + 1
    zbuf = np.full(H * W, np.inf)
    fid = np.full(H * W, -1, dtype=np.int64)
    bary = np.zeros((H * W, 3))
    pix_all, z_all, f_all, b_all = [], [], [], []
    s = 1
    while True:
        sel = np.nonzero((span <= s) & (span > s // 2 if s > 1 else span <= 1))[0]
        if len(sel):
            for chunk in np.array_split(sel, max(1, len(sel) * s * s // 4_000_000 + 1)):
                oy, ox = np.mgrid[0:s, 0:s]
                px = x0[chunk, None] + ox.reshape(1, -1)
                py = y0[chunk, None] + oy.reshape(1, -1)
                cx = px + 0.5
                cy = py + 0.5
                ua, ub, uc = U[chunk, 0:1], U[chunk, 1:2], U[chunk, 2:3]
                va, vb, vc = V[chunk, 0:1], V[chunk, 1:2], V[chunk, 2:3]
                den = (vb - vc) * (ua - uc) + (uc - ub) * (va - vc)
                den = np.where(np.abs(den) < 1e-12, 1e-12, den)
                l0 = ((vb - vc) * (cx - uc) + (uc - ub) * (cy - vc)) / den
                l1 = ((vc - va) * (cx - uc) + (ua - uc) * (cy - vc)) / den
                l2 = 1 - l0 - l1
                eps = -1e-9
                inside = (l0 >= eps) & (l1 >= eps) & (l2 >= eps) & (px <= x1[chunk, None]) & (py <= y1[chunk, None]) \
                    & (px >= 0) & (py >= 0) & (px < W) & (py < H)
                # perspective-correct depth: 1/z interpolates linearly
                iz = l0 / Z[chunk, 0:1] + l1 / Z[chunk, 1:2] + l2 / Z[chunk, 2:3]
                ii, jj = np.nonzero(inside)
                pix_all.append(py[ii, jj] * W + px[ii, jj])
                z_all.append(1.0 / iz[ii, jj])
                f_all.append(chunk[ii])
                b_all.append(np.stack([l0[ii, jj], l1[ii, jj], l2[ii, jj]], 1))
        if s >= span.max(initial=1):
            break
        s *= 2
    pix = np.concatenate(pix_all)
    zz = np.concatenate(z_all)
    ff = np.concatenate(f_all)
    bb = np.concatenate(b_all)
    order = np.lexsort((zz, pix))
    pix, zz, ff, bb = pix[order], zz[order], ff[order], bb[order]
    first = np.ones(len(pix), bool)
    first[1:] = pix[1:] != pix[:-1]
    pix, ff, bb = pix[first], ff[first], bb[first]
    tri = f[ff]
    img = np.zeros((H * W, 3), np.float32)
    img[pix] = (bb[:, :, None] * colors[tri].astype(np.float32)).sum(1)
    mask = np.zeros(H * W, bool)
    mask[pix] = valid[tri].all(1)
    return img.reshape(H, W, 3), mask.reshape(H, W)


def psnr(a, b, mask):
    d = (a.astype(np.float64) - b.astype(np.float64))[mask]
    mse = np.mean(d ** 2)
    return 10 * np.log10(255.0 ** 2 / mse)


def ecc_homography(render_bgr, mask, photo_bgr):
    """Homography Hm with photo(Hm x) ~ render(x), coarse to fine ECC over the covered pixels."""
    tg = cv2.cvtColor(np.clip(render_bgr, 0, 255).astype(np.uint8), cv2.COLOR_BGR2GRAY).astype(np.float32)
    ig = cv2.cvtColor(photo_bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)
    m8 = cv2.erode(mask.astype(np.uint8) * 255, np.ones((5, 5), np.uint8))
    Hm = np.eye(3, dtype=np.float32)
    cc = float('nan')
    for lev in (2, 1, 0):
        sc = 2 ** lev
        t = cv2.resize(tg, (W // sc, H // sc), interpolation=cv2.INTER_AREA)
        i = cv2.resize(ig, (W // sc, H // sc), interpolation=cv2.INTER_AREA)
        m = (cv2.resize(m8, (W // sc, H // sc), interpolation=cv2.INTER_NEAREST) > 0).astype(np.uint8) * 255
        S = np.diag([sc, sc, 1.0]).astype(np.float32)
        Hl = (np.linalg.inv(S) @ Hm @ S).astype(np.float32)
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-6)
        try:
            cc, Hl = cv2.findTransformECC(t, i, Hl, cv2.MOTION_HOMOGRAPHY, crit, m, 5)
        except cv2.error as e:
            print(f'    ECC did not converge at level {lev} (kept the previous estimate): {str(e).splitlines()[0][:80]}', file=sys.stderr)
            continue
        Hm = (S @ Hl @ np.linalg.inv(S)).astype(np.float32)
        Hm /= Hm[2, 2]
    return Hm, cc


def corner_shift(Hm):
    c = np.array([[0, 0, 1], [W, 0, 1], [0, H, 1], [W, H, 1]], np.float64).T
    w = Hm.astype(np.float64) @ c
    w = w[:2] / w[2]
    return float(np.max(np.linalg.norm(w - c[:2], axis=0)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('dataset')
    ap.add_argument('--photofuse', default='target/release/photofuse')
    ap.add_argument('--work', default='/tmp/loo_work')
    ap.add_argument('--holdout', type=int, nargs='+', default=[0, 8, 16, 24])
    ap.add_argument('--subdiv', type=int, default=3, help='midpoint subdivision levels (default 3)')
    ap.add_argument('--correction-args', default='', help='more colorize arguments for the corrected run ("--search 24")')
    ap.add_argument('--crops', default=None, help='folder for held-out | blended | corrected crops')
    ap.add_argument('--crop-size', type=int, default=200)
    args = ap.parse_args()

    names = sorted(n for n in os.listdir(os.path.join(args.dataset, 'image')) if n.lower().endswith(('.jpg', '.png')))
    poses = read_key_log(os.path.join(args.dataset, 'scene', 'key.log'))
    assert len(poses) == len(names), (len(poses), len(names))
    os.makedirs(args.work, exist_ok=True)
    mesh_path = os.path.join(args.work, f'mesh_sub{args.subdiv}.ply')
    verts, faces = weld_and_subdivide(os.path.join(args.dataset, 'scene', 'mesh.ply'), args.subdiv)
    write_mesh_ply(mesh_path, verts, faces)  # always rewritten: the renderer uses these same arrays
    print(f'mesh: {len(verts)} vertices, {len(faces)} faces after {args.subdiv} midpoint subdivisions')

    results = []
    for k in args.holdout:
        photo = cv2.imread(os.path.join(args.dataset, 'image', names[k]), cv2.IMREAD_COLOR)
        others = [i for i in range(len(names)) if i != k]
        cam_dir = os.path.join(args.work, f'hold{k:02d}', 'cameras')
        write_colmap(cam_dir, names, poses, others)
        row = {'holdout': k, 'name': names[k]}
        renders = {}
        for mode in ('off', 'consensus'):
            out = os.path.join(args.work, f'hold{k:02d}', f'{mode}.ply')
            cmd = [args.photofuse, 'colorize', '--scan', mesh_path, '--cameras', cam_dir,
                   '--images', os.path.join(args.dataset, 'image'), '--correction', mode, '--quiet', '--out', out]
            if mode != 'off':
                cmd += args.correction_args.split()
            t0 = time.time()
            p = subprocess.run(cmd, capture_output=True, text=True)
            dt = time.time() - t0
            if p.returncode != 0:
                print(p.stdout, p.stderr)
                raise SystemExit(f'photofuse failed for hold-out {k}, {mode}')
            summary = (p.stdout.strip() + ('\n' + p.stderr.strip() if p.stderr.strip() else '')).strip()
            print(f'[hold {k} {mode}] {dt:.1f} s: {summary}')
            ply = PlyData.read(out)
            v = ply['vertex']
            cols = np.stack([v['blue'], v['green'], v['red']], 1).astype(np.float32)
            if np.asarray(v['red']).dtype == np.uint16:
                cols /= 257.0
            nph = np.asarray(v['scalar_n_photos'])
            img, mask = render(verts, faces, cols, nph > 0, poses[k])
            renders[mode] = (img, mask)
            row[mode] = {'summary': summary, 'seconds': round(dt, 1)}
        # common scoring region: covered in both renderings
        mask = renders['off'][1] & renders['consensus'][1]
        mask_e = cv2.erode(mask.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
        row['covered_px'] = int(mask_e.sum())
        aligned = {}
        for mode in ('off', 'consensus'):
            img, _ = renders[mode]
            row[mode]['psnr_raw'] = round(psnr(img, photo, mask_e), 2)
            Hm, cc = ecc_homography(img, mask, photo)
            warped = cv2.warpPerspective(photo, Hm, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
            inb = cv2.warpPerspective(np.ones((H, W), np.uint8), Hm, (W, H),
                                      flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP).astype(bool)
            m = mask_e & cv2.erode(inb.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
            aligned[mode] = (warped, m, Hm)
            row[mode]['ecc_cc'] = round(float(cc), 4)
            row[mode]['homography_corner_shift_px'] = round(corner_shift(Hm), 1)
        # score both on the same pixels: covered, and inside both warped photos
        m_both = aligned['off'][1] & aligned['consensus'][1]
        for mode in ('off', 'consensus'):
            row[mode]['psnr_h'] = round(psnr(renders[mode][0], aligned[mode][0], m_both), 2)
        row['scored_px_h'] = int(m_both.sum())
        results.append(row)
        print(f'[hold {k}] PSNR raw: blended {row["off"]["psnr_raw"]} corrected {row["consensus"]["psnr_raw"]}; '
              f'homography: blended {row["off"]["psnr_h"]} corrected {row["consensus"]["psnr_h"]} '
              f'(ECC cc {row["off"]["ecc_cc"]}/{row["consensus"]["ecc_cc"]}, '
              f'corner shift {row["off"]["homography_corner_shift_px"]}/{row["consensus"]["homography_corner_shift_px"]} px)')
        if args.crops:
            os.makedirs(args.crops, exist_ok=True)
            cs = args.crop_size
            # crop where the two renderings differ most (box filter of |corrected - blended|), inside the mask
            diff = np.abs(renders['consensus'][0] - renders['off'][0]).sum(2) * m_both
            score = cv2.boxFilter(diff.astype(np.float32), -1, (cs, cs), normalize=False)
            cov = cv2.boxFilter(m_both.astype(np.float32), -1, (cs, cs), normalize=True)
            score[cov < 0.9] = 0
            h2 = cs // 2
            score[:h2] = 0; score[H - h2:] = 0; score[:, :h2] = 0; score[:, W - h2:] = 0
            yy, xx = np.unravel_index(np.argmax(score), score.shape)
            y0, x0 = yy - h2, xx - h2
            # held-out photo resampled into the corrected rendering's frame (its homography)
            tiles = [aligned['consensus'][0], renders['off'][0], renders['consensus'][0]]
            tiles = [np.clip(t[y0:y0 + cs, x0:x0 + cs], 0, 255).astype(np.uint8) for t in tiles]
            sep = np.full((cs, 4, 3), 255, np.uint8)
            strip = np.hstack([tiles[0], sep, tiles[1], sep, tiles[2]])
            path = os.path.join(args.crops, f'hold{k:02d}.jpg')
            cv2.imwrite(path, strip, [cv2.IMWRITE_JPEG_QUALITY, 90])
            row['crop'] = {'path': path, 'x0': int(x0), 'y0': int(y0), 'size': cs, 'bytes': os.path.getsize(path)}
    with open(os.path.join(args.work, 'results.json'), 'w') as f:
        json.dump(results, f, indent=1)
    print('\n| held out | covered px | raw blended | raw corrected | H blended | H corrected | correction summary |')
    print('|---|---|---|---|---|---|---|')
    for r in results:
        print(f"| {r['holdout']} ({r['name']}) | {r['scored_px_h']} | {r['off']['psnr_raw']} | {r['consensus']['psnr_raw']} | "
              f"{r['off']['psnr_h']} | {r['consensus']['psnr_h']} | {r['consensus']['summary'].splitlines()[0]} |")


if __name__ == '__main__':
    main()
