#!/usr/bin/env python3
"""Renders a volume with VTK's CPU ray caster, the tool a user would pick
instead of sparsecast, under the camera, box, size and mode of a sparsecast
scene, and times it as BENCHMARKS.md compares it.

  xvfb-run -a python scripts/vtk-peer.py --scene S.toml --volume V.nrrd \
      [--width W] [--threads 2] [--mode xray|mip|volume] [--frames 5] \
      [--out IMAGE.npy]

Needs `pip install vtk==9.7.1 numpy` in a venv (see BENCHMARKS.md). The
mapper is vtkFixedPointVolumeRayCastMapper, what ParaView renders with
without a GPU, with `--threads` threads and a sample distance of half the
smallest voxel spacing (automatic adjustment off, so every frame is at
full quality). Modes: the scene's X-ray is VTK's additive blend (the line
integral, sampled), MIP its maximum-intensity blend, volume its composite
blend with the scene's transfer function (colour and density per world
unit: opacity 1 - exp(-density) at unit distance 1, which VTK rescales to
the sample distance as sparsecast's emission-absorption does).

The volume is placed where sparsecast puts it: the scene's world box (or,
without one, the box the NRRD records: spacing times size, from half a
spacing before the first centre) spans the voxels' cells, voxel i's centre at (i + 1/2) / n of the box, so VTK's
image origin is half a voxel inside the box's corner and its spacing the
box's extent over the voxel count.

Printed (one line each, `name seconds`): `start` (process start to the
first rendered frame: reading, setup, first frame), `first` (the first
frame alone), `rerender` (the median of `--frames` frames, each after a
0.5-degree azimuth change: what a user waits for per camera change).
`--out` writes the first frame's grey level in [0, 1] (the red channel of a
grey ramp; for MIP, the maximum over the voxel range) as a NumPy array,
rows from the top, to compare images with scripts/compare-mip.py.
"""
import argparse
import statistics
import time

STARTED = time.perf_counter()

import tomllib  # noqa: E402

import numpy as np  # noqa: E402
import vtk  # noqa: E402
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402


def parse():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", required=True)
    p.add_argument("--volume", required=True, help="NRRD file (vtkNrrdReader)")
    p.add_argument("--width", type=int, help="instead of the scene's; height follows its aspect")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--mode", choices=["xray", "mip", "volume"], help="instead of the scene's")
    p.add_argument("--frames", type=int, default=5)
    p.add_argument(
        "--mapper",
        choices=["fixed", "gpu"],
        default="fixed",
        help="fixed: vtkFixedPointVolumeRayCastMapper (CPU threads; no additive blend: its X-ray "
        "frames are empty); gpu: vtkGPUVolumeRayCastMapper (on llvmpipe here: set LP_NUM_THREADS)",
    )
    p.add_argument("--out")
    return p.parse_args()


def transfer_functions(shading, value_range):
    colour = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    points = shading.get("transfer", [])
    for point in points:
        colour.AddRGBPoint(point["value"], *point["color"])
        opacity.AddPoint(point["value"], 1.0 - np.exp(-point["density"]))
    if not points:
        raise SystemExit("vtk-peer: the volume mode needs the scene's [[shading.transfer]] points")
    return colour, opacity


def grey_ramp(value_range):
    """Colour = value over the range, opaque: the image is the blend's value."""
    low, high = value_range
    colour = vtk.vtkColorTransferFunction()
    colour.AddRGBPoint(low, 0.0, 0.0, 0.0)
    colour.AddRGBPoint(high, 1.0, 1.0, 1.0)
    opacity = vtk.vtkPiecewiseFunction()
    opacity.AddPoint(low, 1.0)
    opacity.AddPoint(high, 1.0)
    return colour, opacity


def main():
    args = parse()
    with open(args.scene, "rb") as f:
        scene = tomllib.load(f)
    shading = scene.get("shading", {})
    mode = args.mode or shading.get("mode", "xray")
    view = scene.get("view", {})
    width, height = view.get("width", 256), view.get("height", 256)
    if args.width:
        width, height = args.width, round(args.width * height / width)
    camera_spec = view["camera"]

    reader = vtk.vtkNrrdReader()
    reader.SetFileName(args.volume)
    reader.Update()
    image = reader.GetOutput()
    dims = image.GetDimensions()
    # Without a world box the scene's is the one the NRRD records: its
    # voxels' cells, from half a spacing before the first centre.
    recorded = [image.GetOrigin()[j] - 0.5 * image.GetSpacing()[j] for j in range(3)]
    box = scene.get(
        "world_box",
        {
            "min": recorded,
            "max": [recorded[j] + image.GetSpacing()[j] * dims[j] for j in range(3)],
        },
    )
    extent = [box["max"][j] - box["min"][j] for j in range(3)]
    spacing = [extent[j] / dims[j] for j in range(3)]
    image.SetSpacing(spacing)
    image.SetOrigin([box["min"][j] + 0.5 * spacing[j] for j in range(3)])
    value_range = image.GetScalarRange()

    if args.mapper == "fixed":
        mapper = vtk.vtkFixedPointVolumeRayCastMapper()
        mapper.SetNumberOfThreads(args.threads)
        mapper.SetInteractiveSampleDistance(0.5 * min(spacing))
        mapper.SetImageSampleDistance(1.0)
    else:
        mapper = vtk.vtkGPUVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.AutoAdjustSampleDistancesOff()
    mapper.SetSampleDistance(0.5 * min(spacing))
    prop = vtk.vtkVolumeProperty()
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    if mode == "volume":
        colour, opacity = transfer_functions(shading, value_range)
        mapper.SetBlendModeToComposite()
        prop.SetScalarOpacityUnitDistance(1.0)
    else:
        colour, opacity = grey_ramp(value_range)
        if mode == "mip":
            mapper.SetBlendModeToMaximumIntensity()
        else:
            mapper.SetBlendModeToAdditive()
    prop.SetColor(colour)
    prop.SetScalarOpacity(opacity)
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    renderer = vtk.vtkRenderer()
    renderer.AddVolume(volume)
    renderer.SetBackground(*shading.get("background", [0.0, 0.0, 0.0]))
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.AddRenderer(renderer)
    window.SetSize(width, height)
    camera = renderer.GetActiveCamera()
    camera.SetPosition(*camera_spec["eye"])
    camera.SetFocalPoint(*camera_spec["target"])
    camera.SetViewUp(*camera_spec["up"])
    camera.SetViewAngle(camera_spec.get("vertical_fov_deg", 30.0))
    renderer.ResetCameraClippingRange()

    begun = time.perf_counter()
    window.Render()
    first = time.perf_counter() - begun
    print(f"start {time.perf_counter() - STARTED:.3f}")
    print(f"first {first:.3f}")
    if args.out:
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(window)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        pixels = vtk_to_numpy(grab.GetOutput().GetPointData().GetScalars())
        # VTK's rows start at the bottom.
        grey = pixels[:, 0].reshape(height, width)[::-1] / 255.0
        np.save(args.out, grey)
    times = []
    for _ in range(args.frames):
        camera.Azimuth(0.5)
        renderer.ResetCameraClippingRange()
        begun = time.perf_counter()
        window.Render()
        times.append(time.perf_counter() - begun)
    print(f"rerender {statistics.median(times):.3f}")
    print(f"# {width}x{height} {mode} {args.mapper} {args.threads} threads, sample distance {0.5 * min(spacing):.5f}, range {value_range}")


if __name__ == "__main__":
    main()
