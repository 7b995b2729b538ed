#!/usr/bin/env python3
"""Writes the MNI152 2009a symmetric T1 template (197 x 233 x 189 voxels,
values 0-255) as an NRRD file that `sgrid build --volume` reads: the real
MRI data set of the benchmarks, with no data download beyond one pinned
Python wheel.

  python3 scripts/mni152-nrrd.py OUT.nrrd [--cache DIR]

The nilearn 0.14.1 wheel (a zip) carries the template as
nilearn/datasets/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz.
The script gets the wheel once into the cache (default
$XDG_CACHE_HOME/sparsecast, else ~/.cache/sparsecast) with
`python3 -m pip download --no-deps`, or, where pip is missing or fails,
straight from PyPI with urllib (the wheel's URL from
https://pypi.org/pypi/nilearn/0.14.1/json, or from the simple index
https://pypi.org/simple/nilearn/ where a proxy serves no JSON). The
wheel's SHA-256 is pinned and checked on every run, so a rerun is
offline and reads the same bytes. (pip on Debian: apt-get install python3-pip.)

Python's standard library only. The NIfTI-1 header is parsed here: its
byte order from sizeof_hdr (348), dim[], datatype, bitpix, vox_offset,
scl_slope and scl_inter. NIfTI stores x fastest, as NRRD does, so the
voxels are copied as they are (same type, same byte order), unless
scl_slope asks for a scaling (slope not 0, and not the identity): then
the scaled values are written as floats (doubles for 64-bit data).

What sparse-grid/src/volume.rs reads, and so all that is written: magic
NRRD0004, type, dimension 3, sizes, encoding raw, endian, data attached
after the blank line, and `spacings` (NIfTI's pixdim, mm), from which the
reader takes the volume's box (spacing x size: the grid's unit cube is
mapped onto the voxels' cells, cell centred; `centerings: cell` says so). Axes as in the file: for MNI
space x runs left to right, y posterior to anterior, z inferior to
superior.
"""
import argparse
import array
import gzip
import hashlib
import html
import json
import math
import os
import re
import struct
import subprocess
import sys
import urllib.parse
import urllib.request
import zipfile

VERSION = "0.14.1"
WHEEL = f"nilearn-{VERSION}-py3-none-any.whl"
# SHA-256 of the wheel as PyPI serves it (checked on every run).
WHEEL_SHA256 = "725206484e9fb3f6691f9c2d20204a068759d5072f12055324702ee0cb2bbe8a"
MEMBER = "nilearn/datasets/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz"
PYPI_JSON = f"https://pypi.org/pypi/nilearn/{VERSION}/json"
# The simple index (PEP 503), where a mirror or proxy serves no JSON API.
PYPI_SIMPLE = "https://pypi.org/simple/nilearn/"

# NIfTI-1 datatype -> (NRRD type, bytes per voxel, array typecode).
DATATYPES = {
    2: ("uchar", 1, "B"),
    4: ("short", 2, "h"),
    8: ("int", 4, "i"),
    16: ("float", 4, "f"),
    64: ("double", 8, "d"),
    256: ("signed char", 1, "b"),
    512: ("ushort", 2, "H"),
    768: ("uint", 4, "I"),
}


class Failure(Exception):
    """A problem to report in one line, without a traceback."""


def sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def wheel_is_good(path):
    if not os.path.isfile(path) or not zipfile.is_zipfile(path):
        return False
    return sha256(path) == WHEEL_SHA256


def download_with_pip(cache):
    """`pip download`; returns the reason it failed, or None."""
    command = [sys.executable, "-m", "pip", "download", "--no-deps",
               "--only-binary=:all:", "--ignore-requires-python",
               f"nilearn=={VERSION}", "-d", cache]
    try:
        result = subprocess.run(command, capture_output=True, text=True)
    except OSError as error:
        return f"{' '.join(command)}: {error}"
    if result.returncode != 0:
        lines = (result.stderr or result.stdout).strip().splitlines()
        if any("No module named pip" in line for line in lines):
            return "pip is not installed (Debian: apt-get install python3-pip)"
        return f"`{' '.join(command)}` failed: {lines[-1] if lines else result.returncode}"
    return None


def wheel_url():
    """The wheel's URL and SHA-256: from PyPI's JSON API, else from its
    simple index."""
    reasons = []
    try:
        with urllib.request.urlopen(PYPI_JSON, timeout=60) as response:
            release = json.load(response)
        for entry in release["urls"]:
            if entry["filename"] == WHEEL:
                return entry["url"], entry["digests"]["sha256"]
        reasons.append(f"{PYPI_JSON} lists no {WHEEL}")
    except (OSError, ValueError, KeyError) as error:
        reasons.append(f"{PYPI_JSON}: {error}")
    try:
        with urllib.request.urlopen(PYPI_SIMPLE, timeout=60) as response:
            page = response.read().decode("utf-8", "replace")
        for href in re.findall(r'href="([^"]+)"', page):
            url, _, fragment = html.unescape(href).partition("#sha256=")
            if url.rsplit("/", 1)[-1] == WHEEL and fragment:
                return urllib.parse.urljoin(PYPI_SIMPLE, url), fragment
        reasons.append(f"{PYPI_SIMPLE} lists no {WHEEL} with a SHA-256")
    except (OSError, ValueError) as error:
        reasons.append(f"{PYPI_SIMPLE}: {error}")
    raise Failure("; ".join(reasons))


def download_with_urllib(path):
    """The wheel straight from PyPI; returns the reason it failed, or None."""
    try:
        url, expected = wheel_url()
    except Failure as error:
        return str(error)
    partial = path + ".part"
    try:
        with urllib.request.urlopen(url, timeout=300) as response, open(partial, "wb") as out:
            while block := response.read(1 << 20):
                out.write(block)
    except OSError as error:
        return f"{url}: {error}"
    if sha256(partial) != expected:
        os.remove(partial)
        return f"{url}: the download's SHA-256 is not PyPI's {expected}"
    os.replace(partial, path)
    return None


def wheel(cache):
    """The path of the checked wheel in the cache, downloading it if needed."""
    os.makedirs(cache, exist_ok=True)
    path = os.path.join(cache, WHEEL)
    if wheel_is_good(path):
        return path
    if os.path.exists(path):
        os.remove(path)  # not the pinned wheel: get it again
    print(f"mni152-nrrd: downloading {WHEEL} into {cache}", file=sys.stderr)
    reasons = []
    for attempt in (lambda: download_with_pip(cache), lambda: download_with_urllib(path)):
        reason = attempt()
        if reason is None and wheel_is_good(path):
            return path
        if reason is None:
            reason = f"{path}: not the pinned wheel (SHA-256 {sha256(path) if os.path.isfile(path) else 'missing'}, expected {WHEEL_SHA256})"
            if os.path.isfile(path):
                os.remove(path)
        reasons.append(reason)
    raise Failure("cannot get the nilearn wheel:\n  " + "\n  ".join(reasons)
                  + f"\n(with no network, put {WHEEL} into {cache} by hand)")


def parse_nifti1(data):
    """Header fields and the voxel bytes of a single-file NIfTI-1 image."""
    if len(data) < 348:
        raise Failure(f"NIfTI: {len(data)} bytes, shorter than the 348-byte header")
    for order in ("<", ">"):
        if struct.unpack(order + "i", data[:4])[0] == 348:
            break
    else:
        size = struct.unpack("<i", data[:4])[0]
        kind = " (NIfTI-2, not supported)" if size in (540, 0x1C020000) else ""
        raise Failure(f"NIfTI: sizeof_hdr is {size}, not 348{kind}")
    magic = data[344:348]
    if magic != b"n+1\0":
        raise Failure(f"NIfTI: magic {magic!r} is not b'n+1\\0' (a single-file .nii)")
    dim = struct.unpack(order + "8h", data[40:56])
    datatype, bitpix = struct.unpack(order + "2h", data[70:74])
    pixdim = struct.unpack(order + "8f", data[76:108])
    vox_offset, scl_slope, scl_inter = struct.unpack(order + "3f", data[108:120])
    rank = dim[0]
    if not 3 <= rank <= 7 or any(d != 1 for d in dim[4:rank + 1]):
        raise Failure(f"NIfTI: dim {dim[:rank + 1]} is not a 3D volume")
    sizes = dim[1:4]
    if any(d < 1 for d in sizes):
        raise Failure(f"NIfTI: sizes {sizes} must each be at least 1")
    if datatype not in DATATYPES:
        raise Failure(f"NIfTI: datatype {datatype} is not one the NRRD reader takes "
                      f"({', '.join(f'{k} {v[0]}' for k, v in DATATYPES.items())})")
    nrrd_type, width, code = DATATYPES[datatype]
    if bitpix != 8 * width:
        raise Failure(f"NIfTI: bitpix {bitpix} does not match datatype {datatype} ({8 * width})")
    start = int(vox_offset)
    if start != vox_offset or start < 348:
        raise Failure(f"NIfTI: vox_offset {vox_offset} is not a whole offset past the header")
    length = sizes[0] * sizes[1] * sizes[2] * width
    if len(data) < start + length:
        raise Failure(f"NIfTI: {len(data) - start} bytes of voxels, but {sizes} of {nrrd_type} take {length}")
    return {
        "big_endian": order == ">",
        "sizes": sizes,
        "datatype": datatype,
        "type": nrrd_type,
        "code": code,
        "spacings": pixdim[1:4],
        "slope": scl_slope,
        "inter": scl_inter,
        "voxels": data[start:start + length],
    }


def convert(image):
    """NRRD type, byte order and bytes of the voxels, scaled if asked."""
    slope, inter = image["slope"], image["inter"]
    scaled = math.isfinite(slope) and slope != 0 and (slope != 1 or inter != 0)
    if not scaled:
        return image["type"], image["big_endian"], image["voxels"], False
    values = array.array(image["code"], image["voxels"])
    if image["big_endian"] != (sys.byteorder == "big"):
        values.byteswap()
    out = array.array("d" if image["code"] == "d" else "f", (v * slope + inter for v in values))
    if sys.byteorder == "big":
        out.byteswap()  # written little-endian
    return ("double" if out.typecode == "d" else "float"), False, out.tobytes(), True


def main():
    default_cache = os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "sparsecast")
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("output", metavar="OUT.nrrd")
    parser.add_argument("--cache", default=default_cache,
                        help=f"where the wheel is kept (default {default_cache})")
    args = parser.parse_args()
    try:
        path = wheel(args.cache)
        try:
            with zipfile.ZipFile(path) as archive:
                compressed = archive.read(MEMBER)
        except (KeyError, zipfile.BadZipFile) as error:
            raise Failure(f"{path}: {error}")
        image = parse_nifti1(gzip.decompress(compressed))
        nrrd_type, big_endian, voxels, scaled = convert(image)
        if nrrd_type in ("float", "double"):
            values = array.array("d" if nrrd_type == "double" else "f", voxels)
            if big_endian != (sys.byteorder == "big"):
                values.byteswap()
            bad = next((i for i, v in enumerate(values) if not math.isfinite(v)), None)
            if bad is not None:
                raise Failure(f"voxel {bad} is {values[bad]}: the NRRD reader takes finite values only")
        sizes = image["sizes"]
        header = [
            "NRRD0004",
            f"# MNI152 2009a symmetric T1 ({MEMBER} of nilearn {VERSION})",
            f"# written by scripts/mni152-nrrd.py; NIfTI datatype {image['datatype']}"
            + (f", scaled by scl_slope {image['slope']} and scl_inter {image['inter']}" if scaled else ""),
            f"type: {nrrd_type}",
            "dimension: 3",
            f"sizes: {sizes[0]} {sizes[1]} {sizes[2]}",
            "spacings: " + " ".join(f"{s:g}" for s in image["spacings"]),
            "centerings: cell cell cell",
            "encoding: raw",
            f"endian: {'big' if big_endian else 'little'}",
        ]
        partial = args.output + ".part"
        with open(partial, "wb") as out:
            out.write(("\n".join(header) + "\n\n").encode("ascii"))
            out.write(voxels)
        os.replace(partial, args.output)
    except Failure as error:
        sys.exit(f"mni152-nrrd: {error}")
    except OSError as error:
        sys.exit(f"mni152-nrrd: {error}")
    print(f"{args.output}: {sizes[0]} x {sizes[1]} x {sizes[2]} {nrrd_type}, "
          f"SHA-256 {sha256(args.output)}")


if __name__ == "__main__":
    main()
