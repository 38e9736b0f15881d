#!/usr/bin/python3
# VTK side by side (issue 18, item 4): the same frame through VTK's CPU ray caster
# (vtkFixedPointVolumeRayCastMapper, Debian's python3-vtk9) and through ercube's golden model,
# one thread each, and one JSON line with both renderers' seconds. The scene is read from the
# resolved scene.toml that `ercube render` writes, so camera, transfer function, light and image
# size are ercube's own; VTK renders offscreen into an Xvfb screen this script starts (Debian's
# VTK draws through X only), with Mesa's llvmpipe on one thread.
#
#   host/scripts/vtk_peer_bench.py                         mri-head.toml, best of 3, one JSON line
#   host/scripts/vtk_peer_bench.py --repeat 5              best (fastest) of 5 timed renders each
#   host/scripts/vtk_peer_bench.py --images out/vtk        also VTK's and ercube's images, side by side
#   host/scripts/vtk_peer_bench.py --ercube /tmp/ercube    another ercube binary
#   host/scripts/vtk_peer_bench.py --ercube-param render.space_leaping=true   -p for every ercube run
#
# Timed: VTK's renderWindow.Render() after one warm-up render at each sample distance (the warm-up
# builds VTK's gradient normals and min-max volume, which later frames reuse); ercube's `seconds`
# from report.json (the slice-order render into the baseplane, gradients included, without the
# volume load, the LUTs or the final 2D warp), best of --repeat runs. Needs: python3-vtk9, xvfb
# (`host/scripts/setup.sh --peers`), numpy; matplotlib or OpenImageIO's module for --images.
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

# One thread everywhere, before any library that reads these starts its pools.
os.environ["LP_NUM_THREADS"] = "0"         # llvmpipe rasterises on the calling thread
os.environ["VTK_SMP_MAX_THREADS"] = "1"
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["OPENBLAS_NUM_THREADS"] = "1"

REPO = Path(__file__).resolve().parents[2]
NAME = "vtk_peer_bench"

EX_USAGE, EX_DATAERR, EX_NOINPUT, EX_UNAVAILABLE, EX_SOFTWARE = 64, 65, 66, 69, 70


def fail(message, code=1):
    print(f"{NAME}: {message}", file=sys.stderr)
    sys.exit(code)


def find(path):
    """A relative path as given (from the working folder), else from the repository root."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    return REPO / p if (REPO / p).exists() else p


# --- ercube -----------------------------------------------------------------------------------

def run_ercube(binary, scene, method, params, out):
    cmd = [str(binary), "render", str(scene), "--method", method, "-p", "render.threads=1"]
    for p in params:
        cmd += ["-p", p]
    cmd += ["--out", str(out)]
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["(no message)"])[-1]
        fail(f"{' '.join(cmd)} failed (exit {r.returncode}): {last}", EX_SOFTWARE)
    return json.loads((out / "report.json").read_text())


def bench_ercube(binary, scene, label, method, params, repeat, tmp):
    best = None
    for i in range(repeat):
        out = tmp / f"{label}-{i}"
        rep = run_ercube(binary, scene, method, params, out)
        if best is None or rep["seconds"] < best[0]["seconds"]:
            best = (rep, out)
    return best


# --- the volume, as ercube reads it (host/volume/readers.cpp) -----------------------------------

def read_nifti(path, bits):
    """NIfTI-1 voxels in file order (x fastest), quantised to `bits` the way ercube does: u8
    without scaling as round(v * (2^bits-1) / 255), anything else from its finite min..max."""
    import gzip
    import numpy as np
    raw = gzip.open(path, "rb").read() if str(path).endswith(".gz") else Path(path).read_bytes()
    if len(raw) < 348:
        fail(f"{path}: not a NIfTI-1 file (short header)", EX_DATAERR)
    endian = "<" if int.from_bytes(raw[0:4], "little") == 348 else ">"
    if int.from_bytes(raw[0:4], "little" if endian == "<" else "big") != 348:
        fail(f"{path}: not a NIfTI-1 file (sizeof_hdr is not 348)", EX_DATAERR)
    dim = np.frombuffer(raw, dtype=endian + "i2", count=8, offset=40)
    datatype = int(np.frombuffer(raw, dtype=endian + "i2", count=1, offset=70)[0])
    vox_offset = int(np.frombuffer(raw, dtype=endian + "f4", count=1, offset=108)[0])
    slope, inter = (float(x) for x in np.frombuffer(raw, dtype=endian + "f4", count=2, offset=112))
    types = {2: "u1", 4: "i2", 8: "i4", 16: "f4", 64: "f8", 256: "i1", 512: "u2", 768: "u4", 1024: "i8", 1280: "u8"}
    if datatype not in types:
        fail(f"{path}: unsupported NIfTI datatype {datatype}", EX_DATAERR)
    nx, ny, nz = (int(d) for d in dim[1:4])
    n = nx * ny * nz
    v = np.frombuffer(raw, dtype=endian + types[datatype], count=n, offset=vox_offset).astype(np.float64)
    top = float((1 << bits) - 1)
    scaled = slope != 0 and math.isfinite(slope) and math.isfinite(inter) and not (slope == 1 and inter == 0)
    if datatype == 2 and not scaled:
        q = np.round(v * top / 255.0)
    else:
        if scaled:
            v = v * slope + inter
        finite = v[np.isfinite(v)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
        q = np.zeros_like(v) if not hi > lo else np.round((np.clip(np.nan_to_num(v, nan=lo), lo, hi) - lo) * top / (hi - lo))
    q = np.minimum(q, top).astype(np.uint8 if bits <= 8 else np.uint16)
    return q, (nx, ny, nz)


# --- VTK ----------------------------------------------------------------------------------------

class Xvfb:
    """An Xvfb screen on a free display number, ended (by its own pid) when the bench ends."""

    def __init__(self):
        self.proc = None

    def start(self):
        exe = shutil.which("Xvfb")
        if exe is None:
            if os.environ.get("DISPLAY"):
                return  # no Xvfb, but an X display to draw into
            fail("Xvfb is not installed and there is no DISPLAY (run host/scripts/setup.sh --peers)", EX_UNAVAILABLE)
        r, w = os.pipe()
        self.proc = subprocess.Popen([exe, "-displayfd", str(w), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                                     pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(w)
        number = b""
        while not number.endswith(b"\n"):
            c = os.read(r, 1)
            if not c:
                break
            number += c
        os.close(r)
        if not number.strip().isdigit():
            self.stop()
            fail("Xvfb did not start (no display number)", EX_UNAVAILABLE)
        os.environ["DISPLAY"] = ":" + number.decode().strip()

    def stop(self):
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self.proc = None


def bench_vtk(vtk, voxels, size, scene, distances, repeat):
    import numpy as np
    from vtkmodules.util import numpy_support

    vtk.vtkMultiThreader.SetGlobalMaximumNumberOfThreads(1)
    vtk.vtkMultiThreader.SetGlobalDefaultNumberOfThreads(1)
    if hasattr(vtk, "vtkSMPTools"):
        vtk.vtkSMPTools.Initialize(1)

    # Voxel (i, j, k) at world (i, j, k), as ercube's "voxel centres on integer coordinates".
    image = vtk.vtkImageData()
    image.SetDimensions(*size)
    image.SetSpacing(1.0, 1.0, 1.0)
    image.SetOrigin(0.0, 0.0, 0.0)
    array = numpy_support.numpy_to_vtk(voxels, deep=True)
    array.SetName("density")
    image.GetPointData().SetScalars(array)

    # Density d in [0, 1] is voxel value d * (2^bits - 1): the transfer points at those values.
    vmax = float((1 << scene["datapath"]["voxel_bits"]) - 1)
    colour = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    for d, r, g, b, a in scene["transfer"]["points"]:
        colour.AddRGBPoint(d * vmax, min(r, 1.0), min(g, 1.0), min(b, 1.0))
        opacity.AddPoint(d * vmax, min(a, 1.0))
    light = scene["light"]
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(colour)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(1.0)  # opacities are per voxel, as ercube's per slice
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOn()
    prop.SetAmbient(light["ambient"])
    prop.SetDiffuse(light["diffuse"])
    prop.SetSpecular(light["specular"])
    prop.SetSpecularPower(light["shininess"])

    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.SetNumberOfThreads(1)
    mapper.SetBlendModeToComposite()
    mapper.AutoAdjustSampleDistancesOff()
    mapper.LockSampleDistanceToInputSpacingOff()
    mapper.SetImageSampleDistance(1.0)  # one ray per pixel
    mapper.SetMinimumImageSampleDistance(1.0)
    mapper.SetMaximumImageSampleDistance(1.0)
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    cam = scene["camera"]
    width, height = cam["image"]
    ren = vtk.vtkRenderer()
    ren.SetBackground(0.0, 0.0, 0.0)
    ren.AddVolume(volume)
    ren.AutomaticLightCreationOff()
    ren.TwoSidedLightingOn()
    camera = ren.GetActiveCamera()
    camera.SetPosition(*cam["eye"])
    camera.SetFocalPoint(*cam["look_at"])
    camera.SetViewUp(*cam["up"])
    camera.OrthogonalizeViewUp()
    camera.SetViewAngle(cam["fov_deg"])  # vertical, as ercube's
    ren.ResetCameraClippingRange()
    # light.direction points toward the light, in world coordinates: a directional scene light.
    direction = np.asarray(light["direction"], float)
    direction /= np.linalg.norm(direction)
    sun = vtk.vtkLight()
    sun.SetLightTypeToSceneLight()
    sun.PositionalOff()
    sun.SetFocalPoint(*cam["look_at"])
    sun.SetPosition(*(np.asarray(cam["look_at"], float) + 1000.0 * direction))
    sun.SetColor(1.0, 1.0, 1.0)
    sun.SetIntensity(1.0)
    ren.AddLight(sun)

    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetMultiSamples(0)
    window.SetSize(width, height)
    window.AddRenderer(ren)

    seconds, frames = {}, {}
    for sd in distances:
        mapper.SetSampleDistance(sd)
        window.Render()  # warm-up
        best = math.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            window.Render()
            best = min(best, time.perf_counter() - t0)
        seconds[sd] = best
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(window)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        out = grab.GetOutput()
        w, h, _ = out.GetDimensions()
        rgb = numpy_support.vtk_to_numpy(out.GetPointData().GetScalars()).reshape(h, w, 3)
        # VTK's row 0 is the bottom; its screen right is forward x up, ercube's up x forward
        # (left-handed): the same rays, mirrored left to right.
        frames[sd] = np.ascontiguousarray(rgb[::-1, ::-1])
    threads = mapper.GetNumberOfThreads()
    window.Finalize()
    return seconds, frames, threads


# --- images -------------------------------------------------------------------------------------

def read_png(path):
    import numpy as np
    try:
        import OpenImageIO as oiio
        buf = oiio.ImageBuf(str(path))
        px = buf.get_pixels(oiio.UINT8)
        return np.asarray(px)[..., :3]
    except ImportError:
        import matplotlib.image as mpimg
        px = mpimg.imread(str(path))
        if px.dtype != np.uint8:
            px = np.round(px * 255).astype(np.uint8)
        return px[..., :3]


def write_png(path, rgb):
    try:
        import OpenImageIO as oiio
        out = oiio.ImageOutput.create(str(path))
        out.open(str(path), oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 3, oiio.UINT8))
        out.write_image(rgb)
        out.close()
    except ImportError:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.image as mpimg
        mpimg.imsave(str(path), rgb)


def side_by_side(left, right, gap=4):
    import numpy as np
    h = max(left.shape[0], right.shape[0])
    canvas = np.full((h, left.shape[1] + gap + right.shape[1], 3), 255, np.uint8)
    canvas[:left.shape[0], :left.shape[1]] = left
    canvas[:right.shape[0], left.shape[1] + gap:] = right
    return canvas


# --- main ---------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description="VTK's CPU ray caster and ercube's golden model on one frame, one thread")
    ap.add_argument("--scene", default="traces/scenes/mri-head.toml", help="ercube scene (default: the MRI head ch2)")
    ap.add_argument("--ercube", default="build/host/ercube", help="the ercube binary (default build/host/ercube)")
    ap.add_argument("--repeat", type=int, default=3, help="timed renders per measurement, best reported (default 3)")
    ap.add_argument("--sample-distances", default="1.0,0.5", help="VTK sample distances in voxels (default 1.0,0.5)")
    ap.add_argument("--early-termination", type=float, default=0.95, help="er-f2b's render.early_termination (default 0.95)")
    ap.add_argument("--ercube-param", action="append", default=[], metavar="KEY=VALUE", help="-p for every ercube run")
    ap.add_argument("--images", metavar="DIR", help="write VTK's and ercube's images and both side by side here")
    args = ap.parse_args()
    if args.repeat < 1:
        fail("--repeat must be at least 1", EX_USAGE)
    try:
        distances = [float(x) for x in args.sample_distances.split(",")]
    except ValueError:
        fail(f"--sample-distances: expected numbers separated by commas, got {args.sample_distances}", EX_USAGE)
    if not all(d > 0 for d in distances):
        fail("--sample-distances must be positive", EX_USAGE)

    try:
        import vtk
    except ImportError:
        fail("VTK's python module is not installed (run host/scripts/setup.sh --peers)", EX_UNAVAILABLE)

    binary = find(args.ercube)
    if not binary.is_file() or not os.access(binary, os.X_OK):
        fail(f"{args.ercube}: no ercube binary there (build it, or give --ercube)", EX_NOINPUT)
    scene_path = find(args.scene)
    if not scene_path.is_file():
        fail(f"{args.scene}: no such scene file", EX_NOINPUT)
    given = tomllib.loads(scene_path.read_text())
    vol_file = given.get("volume", {}).get("file", "")
    if not vol_file:
        fail(f"{scene_path}: volume.file is not set (the peer bench renders a volume file)", EX_DATAERR)
    vol = Path(vol_file)
    if not vol.is_absolute() and not vol.exists():
        vol = scene_path.parent / vol  # as ercube: relative to the scene file
    if not vol.is_file():
        hint = " (Debian package mricron-data: run host/scripts/setup.sh)" if "mricron" in str(vol) else ""
        fail(f"{vol_file}: volume not found{hint}", EX_NOINPUT)
    if not (vol.name.endswith(".nii") or vol.name.endswith(".nii.gz")):
        fail(f"{vol}: the peer bench reads NIfTI-1 volumes only", EX_DATAERR)

    with tempfile.TemporaryDirectory(prefix="vtk_peer_bench.") as tmpdir:
        tmp = Path(tmpdir)
        # ercube first: its resolved scene.toml is what VTK is given.
        runs = {
            "er": ("er", []),
            f"er-f2b@{args.early_termination:g}": ("er-f2b", [f"render.early_termination={args.early_termination}"]),
        }
        ercube, outs = {}, {}
        for label, (method, extra) in runs.items():
            rep, out = bench_ercube(binary, scene_path, label, method, args.ercube_param + extra, args.repeat, tmp)
            ercube[label] = rep
            outs[label] = out
        scene = tomllib.loads((outs["er"] / "scene.toml").read_text())
        bits = scene["datapath"]["voxel_bits"]
        voxels, size = read_nifti(vol, bits)
        if list(size) != list(ercube["er"]["volume_size"]):
            fail(f"{vol}: read as {size}, ercube read {ercube['er']['volume_size']}", EX_SOFTWARE)

        x = Xvfb()
        x.start()
        try:
            vtk_seconds, frames, vtk_threads = bench_vtk(vtk, voxels, size, scene, distances, args.repeat)
        finally:
            x.stop()

        result = {
            "bench": "vtk_peer",
            "scene": str(args.scene),
            "volume": str(vol),
            "volume_size": list(size),
            "image": scene["camera"]["image"],
            "threads": 1,
            "repeat": args.repeat,
            "vtk_version": vtk.vtkVersion.GetVTKVersion(),
            "vtk_mapper": "vtkFixedPointVolumeRayCastMapper",
            "vtk_mapper_threads": vtk_threads,
            "vtk_seconds": {f"sample_distance_{d:g}": round(s, 4) for d, s in vtk_seconds.items()},
            "ercube_seconds": {k: round(r["seconds"], 4) for k, r in ercube.items()},
            "ercube_samples": {k: r["samples_total"] for k, r in ercube.items()},
        }
        ref = vtk_seconds.get(1.0)
        if ref:
            result["ercube_over_vtk_sample_distance_1"] = {k: round(r["seconds"] / ref, 2) for k, r in ercube.items()}

        if args.images:
            folder = Path(args.images)
            folder.mkdir(parents=True, exist_ok=True)
            for d, rgb in frames.items():
                write_png(folder / f"vtk-sd{d:g}.png", rgb)
            for label, out in outs.items():
                shutil.copyfile(out / "image.png", folder / f"ercube-{label}.png")
            left_sd = 1.0 if 1.0 in frames else distances[0]
            both = side_by_side(frames[left_sd], read_png(outs["er"] / "image.png"))
            write_png(folder / "vtk-vs-ercube.png", both)
            result["images"] = {"side_by_side": str(folder / "vtk-vs-ercube.png"),
                                "left": f"vtk sample distance {left_sd:g}", "right": "ercube er"}

    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
