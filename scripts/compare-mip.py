#!/usr/bin/env python3
"""PSNR of a peer's MIP image against sparsecast's exact MIP.

  python scripts/compare-mip.py SPARSECAST.exr PEER.npy --range LOW HIGH

SPARSECAST.exr is `render-node render -o X.exr` of a MIP scene (its R
channel holds each ray's exact maximum, the reference); PEER.npy is
scripts/vtk-peer.py's `--out` (grey level in [0, 1] over the volume's value
range, quantised to 8 bits by VTK's frame buffer). Both rows from the top.
Compared where sparsecast's ray met the box (a ray that misses holds no
maximum); values below LOW count as LOW, as the peer's ramp clamps them.
PSNR = 20 log10((HIGH - LOW) / RMS). Needs numpy and OpenEXR (3.3+).
"""
import argparse
import math

import numpy as np
import OpenEXR


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("reference", help="sparsecast's EXR")
    p.add_argument("peer", help="the peer's .npy")
    p.add_argument("--range", nargs=2, type=float, required=True, metavar=("LOW", "HIGH"))
    args = p.parse_args()
    low, high = args.range
    with OpenEXR.File(args.reference) as exr:
        channels = exr.channels()
        exact = np.asarray(channels["R"].pixels if "R" in channels else channels["RGBA"].pixels[..., 0], dtype=np.float64)
    peer = low + np.load(args.peer).astype(np.float64) * (high - low)
    if exact.shape != peer.shape:
        raise SystemExit(f"compare-mip: sizes differ: {exact.shape} and {peer.shape}")
    hit = np.isfinite(exact) & (exact > -1e300)
    difference = np.clip(exact[hit], low, high) - peer[hit]
    rms = math.sqrt(float(np.mean(difference**2)))
    psnr = math.inf if rms == 0 else 20 * math.log10((high - low) / rms)
    print(f"psnr {psnr:.2f} dB over {hit.sum()} pixels (of {exact.size}), rms {rms:.4g}, max {np.abs(difference).max():.4g}")


if __name__ == "__main__":
    main()
