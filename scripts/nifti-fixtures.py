"""Makes the NIfTI fixtures of sparse-grid/tests/fixtures/nifti with nibabel
itself, the oracle for sparse_grid's NIfTI reader (`volume/nifti.rs`) and its
reorientation (`volume/orientation.rs`):

  python3 -m venv /work/nibenv && /work/nibenv/bin/pip install 'numpy<2' 'nibabel<5.4'
  /work/nibenv/bin/python scripts/nifti-fixtures.py

Each fixture is a small volume (a few KB) of distinct values; beside it,
expected.json holds what nibabel says the reader must give: the data in
RAS+ index order (nibabel's `as_closest_canonical`, x fastest), its
dimensions, its spacing (each index axis's step length), the world position
of the first voxel's centre (for an axis-aligned affine), the centre of the
volume (any affine), the file's axis codes (`aff2axcodes`) and the largest
obliquity in degrees (`nibabel.affines.obliquity`). Also written: files the
reader must refuse by name (a series of volumes, an int64 volume).

  /work/nibenv/bin/python scripts/nifti-fixtures.py --real OUT.json FILE...

instead writes nibabel's facts of real files (too large to list every
voxel): dimensions, spacing, first centre, axis codes, the sum of the RAS+
data and its first moment along each axis (a flip or a swap changes them),
and 64 voxels at fixed places; `cargo run --release -p sparse-grid
--example nifti_against_nibabel -- OUT.json` checks them.
"""
import json
import math
import os
import sys

import nibabel as nib
import numpy as np

HERE = os.path.join(os.path.dirname(__file__), "..", "sparse-grid", "tests", "fixtures", "nifti")


def ramp(shape, dtype):
    """Distinct values, so any misplaced voxel shows."""
    count = int(np.prod(shape))
    values = (np.arange(count) * 7 + 3) % 251 + np.arange(count) // 251
    return values.reshape(shape, order="F").astype(dtype)


def rotation_z(degrees):
    t = math.radians(degrees)
    return np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])


def affine(matrix, origin):
    a = np.eye(4)
    a[:3, :3] = matrix
    a[:3, 3] = origin
    return a


def write(name, image, cases, *, qform_only=False):
    path = os.path.join(HERE, name)
    if qform_only:
        intended = image.affine.copy()
        image.set_qform(intended, code=1)
        image.set_sform(intended, code=0)
    nib.save(image, path)
    loaded = nib.load(path)
    canonical = nib.as_closest_canonical(loaded)
    data = np.asarray(canonical.get_fdata(dtype=np.float64))
    a = loaded.affine
    c = canonical.affine
    dims = list(data.shape[:3])
    cases.append(
        {
            "file": name,
            "dims": dims,
            "values": data[..., 0].ravel(order="F").tolist() if data.ndim == 4 else data.ravel(order="F").tolist(),
            "spacing": np.sqrt((c[:3, :3] ** 2).sum(axis=0)).tolist(),
            "first_centre": c[:3, 3].tolist(),
            "centre": (c[:3, :3] @ ((np.array(dims) - 1) / 2) + c[:3, 3]).tolist(),
            "file_axes": "".join(nib.aff2axcodes(a)),
            "obliquity_degrees": float(np.degrees(nib.affines.obliquity(a)).max()),
        }
    )


def main():
    os.makedirs(HERE, exist_ok=True)
    cases = []
    # NIfTI-1, float32, RAS+ already, sform.
    write("ras-f32.nii", nib.Nifti1Image(ramp((5, 4, 3), np.float32) / 4, affine(np.diag([2.0, 3.0, 4.0]), [-10, 20, 5.5])), cases)
    # NIfTI-1 .nii.gz, int16 with scl_slope/scl_inter, LPS-ish (x and y flipped).
    image = nib.Nifti1Image(ramp((6, 5, 4), np.int16), affine(np.diag([-1.5, -2.0, 2.5]), [30, 40, -7]))
    image.header.set_slope_inter(0.5, -10.0)
    write("lps-i16-scaled.nii.gz", image, cases)
    # Axes permuted and flipped: i runs to S, j to L, k to A; uint8.
    permuted = np.array([[0, -1.25, 0], [0, 0, 2.0], [3.0, 0, 0]])
    write("permuted-u8.nii", nib.Nifti1Image(ramp((4, 3, 5), np.uint8), affine(permuted, [1, 2, 3])), cases)
    # NIfTI-2, float64, oblique sform (10 degrees about z), gzip.
    oblique = rotation_z(10) @ np.diag([1.0, 2.0, 1.5])
    write("oblique-f64.nii.gz", nib.Nifti2Image(ramp((5, 4, 3), np.float64) * 1.5, affine(oblique, [4, -3, 2])), cases)
    # NIfTI-2, uint16, qform only: 90 degrees about z and a flipped z (qfac -1).
    qform = rotation_z(90) @ np.diag([1.0, 1.5, -2.0])
    write("qform-u16.nii", nib.Nifti2Image(ramp((3, 4, 2), np.uint16) * 100, affine(qform, [5, 6, 7])), cases, qform_only=True)
    # Big-endian int32, flipped z.
    header = nib.Nifti1Header(endianness=">")
    write("big-endian-i32.nii", nib.Nifti1Image(ramp((3, 3, 4), np.int32) - 500, affine(np.diag([1.0, 1.0, -1.0]), [0, 0, 9]), header=header), cases)
    # 4-D with one volume (dim[4] = 1), uint16 gzip.
    write("four-d-one-u16.nii.gz", nib.Nifti1Image(ramp((4, 3, 2, 1), np.uint16), affine(np.diag([1.0, 1.0, 1.0]), [0, 0, 0])), cases)
    with open(os.path.join(HERE, "expected.json"), "w") as out:
        json.dump(cases, out, indent=1)
        out.write("\n")
    # Refused by name: a series of 3 volumes, and int64 voxels.
    nib.save(nib.Nifti1Image(ramp((3, 3, 2, 3), np.float32), np.eye(4)), os.path.join(HERE, "series-refused.nii.gz"))
    nib.save(nib.Nifti1Image(ramp((3, 3, 2), np.int64), np.eye(4), dtype=np.int64), os.path.join(HERE, "int64-refused.nii"))
    print(f"wrote {len(cases)} fixtures and 2 refused files to {os.path.normpath(HERE)}")


def real(out, files):
    facts = []
    for name in files:
        image = nib.load(name)
        canonical = nib.as_closest_canonical(image)
        data = np.asarray(canonical.get_fdata(dtype=np.float64))
        c = canonical.affine
        index = np.indices(data.shape, dtype=np.float64)
        picks = [[(7 * n * (a + 1) + 3) % data.shape[a] for a in range(3)] for n in range(64)]
        facts.append(
            {
                "file": os.path.abspath(name),
                "dims": list(data.shape),
                "spacing": np.sqrt((c[:3, :3] ** 2).sum(axis=0)).tolist(),
                "first_centre": c[:3, 3].tolist(),
                "file_axes": "".join(nib.aff2axcodes(image.affine)),
                "sum": float(data.sum()),
                "moments": [float((data * index[a]).sum()) for a in range(3)],
                "voxels": [[*p, float(data[tuple(p)])] for p in picks],
            }
        )
    with open(out, "w") as f:
        json.dump(facts, f, indent=1)
    print(f"wrote nibabel's facts of {len(files)} files to {out}")


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--real":
        real(sys.argv[2], sys.argv[3:])
    else:
        main()
