#!/usr/bin/env python3
"""Writes the seed corpora of the libFuzzer targets into tests/fuzz/corpus/<target>/ (docs/fuzzing.md).

Small valid inputs of every format plus a few corrupt ones, all generated here (no external data)
so the corpus stays a few kilobytes. Each target's input framing is described in its fuzz_*.cpp:
fuzz_scene and fuzz_nifti take a leading mode byte, fuzz_raw an 8-byte spec.
Run from anywhere: python3 tests/fuzz/make_seeds.py
"""
import gzip
import pathlib
import struct

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
CORPUS = HERE / "corpus"


def put(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


# --- NIfTI-1 -------------------------------------------------------------------------------------
def nifti(dims, datatype, bitpix, data, slope=0.0, inter=0.0, vox_offset=352.0, magic=b"n+1\0"):
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    d = [len(dims)] + list(dims) + [1] * (7 - len(dims))
    struct.pack_into("<8h", h, 40, *d)
    struct.pack_into("<hh", h, 70, datatype, bitpix)
    struct.pack_into("<8f", h, 76, 1, 1, 1, 1, 1, 1, 1, 1)
    struct.pack_into("<fff", h, 108, vox_offset, slope, inter)
    h[344:348] = magic
    return bytes(h) + b"\0\0\0\0" + data


def seeds_nifti():
    u8 = nifti((4, 3, 2), 2, 8, bytes(range(24)))
    i16 = nifti((2, 2, 2), 4, 16, struct.pack("<8h", -5, 0, 5, 100, -100, 7, 8, 9), slope=0.5, inter=3)
    f32 = nifti((3, 2, 1), 16, 32, struct.pack("<6f", 0.0, 1.5, -2.0, float("nan"), float("inf"), 4.0))
    t4d = nifti((2, 2, 1, 2), 512, 16, struct.pack("<8H", 1, 2, 3, 4, 5, 6, 7, 8))  # u16, 2 volumes
    # mode byte: 0 = .nii, 1 = gzip-compressed into .nii.gz, 2 = the bytes as a .nii.gz
    put("fuzz_nifti", "u8_4x3x2.nii", b"\x00" + u8)
    put("fuzz_nifti", "i16_scaled.nii", b"\x03" + i16)
    put("fuzz_nifti", "f32_nan_inf.nii", b"\x00" + f32)
    put("fuzz_nifti", "u16_4d.nii", b"\x00" + t4d)
    put("fuzz_nifti", "u8_gz.nii", b"\x01" + u8)
    put("fuzz_nifti", "u8.nii.gz", b"\x02" + gzip.compress(u8, mtime=0))
    put("fuzz_nifti", "truncated.nii", b"\x00" + u8[:360])
    put("fuzz_nifti", "huge_dims.nii", b"\x00" + nifti((30000, 30000, 30000), 2, 8, b"\0" * 16))
    put("fuzz_nifti", "bad_magic.nii", b"\x00" + nifti((2, 2, 2), 2, 8, b"\0" * 8, magic=b"xyz\0"))


# --- VolPack .den --------------------------------------------------------------------------------
def den(lens, data, big=False, map_length=None):
    e = ">" if big else "<"
    shorts = [1] + [0] * 3 + [l - 1 for l in lens] + list(lens) + [0] * 3 + [l - 1 for l in lens] + list(lens) \
        + [0] * 3 + [l - 1 for l in lens] + list(lens) + [0]
    n = lens[0] * lens[1] * lens[2] if map_length is None else map_length
    return struct.pack(e + "29h", *shorts) + struct.pack(e + "i", n) + data


def seeds_den():
    put("fuzz_den", "le_4x3x2.den", den((4, 3, 2), bytes(range(0, 240, 10))))
    put("fuzz_den", "be_2x2x2.den", den((2, 2, 2), bytes(range(8)), big=True))
    put("fuzz_den", "truncated.den", den((4, 4, 4), bytes(10)))
    put("fuzz_den", "inconsistent.den", den((2, 2, 2), bytes(8), map_length=9))
    put("fuzz_den", "header_only.den", den((2, 2, 2), b"")[:40])


# --- raw: int16 x, y, z, type index (0 u8, 1 u16, 2 u12, 3 f32, 4 unknown), bits - 6 ------------
def raw(size, t, bits, data):
    return struct.pack("<3hBB", *size, t, bits - 6) + data


def seeds_raw():
    put("fuzz_raw", "u8_4x3x2", raw((4, 3, 2), 0, 8, bytes(range(24))))
    put("fuzz_raw", "u16_2x2x2", raw((2, 2, 2), 1, 12, struct.pack("<8H", 0, 1, 255, 256, 4095, 4096, 65534, 65535)))
    put("fuzz_raw", "u12_2x2x1", raw((2, 2, 1), 2, 16, struct.pack("<4H", 0, 2048, 4095, 9000)))
    put("fuzz_raw", "f32_2x1x2", raw((2, 1, 2), 3, 8, struct.pack("<4f", -1.0, 0.5, float("nan"), float("-inf"))))
    put("fuzz_raw", "wrong_size", raw((4, 4, 4), 0, 8, bytes(10)))
    put("fuzz_raw", "negative", raw((-4, 4, 4), 1, 8, bytes(8)))


# --- TIFF (little-endian, uncompressed strips, one strip per page) ------------------------------
def tiff(pages, width, height, bits=8, fmt=1):
    """pages: list of bytes, each width*height*bits/8; fmt 1 = uint, 3 = float (SampleFormat)."""
    out = bytearray(b"II*\0" + struct.pack("<I", 0))
    ifd_link = 4
    for data in pages:
        data_off = len(out)
        out += data
        if len(out) % 2:
            out += b"\0"
        entries = [
            (256, 3, 1, width), (257, 3, 1, height), (258, 3, 1, bits), (259, 3, 1, 1),
            (262, 3, 1, 1), (273, 4, 1, data_off), (277, 3, 1, 1), (278, 3, 1, height),
            (279, 4, 1, len(data)), (284, 3, 1, 1), (339, 3, 1, fmt),
        ]
        ifd_off = len(out)
        struct.pack_into("<I", out, ifd_link, ifd_off)
        out += struct.pack("<H", len(entries))
        for tag, typ, cnt, val in entries:
            out += struct.pack("<HHI", tag, typ, cnt) + (struct.pack("<HH", val, 0) if typ == 3 else struct.pack("<I", val))
        ifd_link = len(out)
        out += struct.pack("<I", 0)
    return bytes(out)


def seeds_tiff():
    one = tiff([bytes(range(12))], 4, 3)
    two = tiff([bytes(range(12)), bytes(range(12, 24))], 4, 3)
    u16 = tiff([struct.pack("<6H", 0, 1, 2, 300, 60000, 65535)], 3, 2, bits=16)
    f32 = tiff([struct.pack("<4f", 0.0, 1.0, -1.0, 2.5)], 2, 2, bits=32, fmt=3)
    truncated = one[:-20]
    # mode byte: even = a single (multi-page) .tif, odd = a folder of two copies
    put("fuzz_tiff", "u8_4x3.tif", b"\x00" + one)
    put("fuzz_tiff", "u8_2pages.tif", b"\x00" + two)
    put("fuzz_tiff", "u16_3x2.tif", b"\x00" + u16)
    put("fuzz_tiff", "f32_2x2.tif", b"\x00" + f32)
    put("fuzz_tiff", "folder_u8.tif", b"\x01" + one)
    put("fuzz_tiff", "truncated.tif", b"\x00" + truncated)
    put("fuzz_tiff", "huge_dims.tif", b"\x00" + tiff([bytes(16)], 60000, 60000))


# --- scenes: mode byte 0 = file, 1 = one -p override, 2 = overrides one per line -----------------
def seeds_scene():
    scenes = ROOT / "traces" / "scenes"
    for name in ["fig6-left.toml", "neuron.toml", "brainsmall.toml", "sweep64.toml", "mri-head.toml"]:
        p = scenes / name
        if p.exists():
            put("fuzz_scene", name, b"\x00" + p.read_bytes())
    regress = sorted((scenes / "regress").glob("*.toml"))[:2]
    for p in regress:
        put("fuzz_scene", "regress-" + p.name, b"\x00" + p.read_bytes())
    put("fuzz_scene", "arch.toml", b"\x00[arch]\npes = 4\n[arch.memory]\nlatency = 3\n[camera]\nfov_deg = 60.0\n")
    put("fuzz_scene", "bad_key.toml", b"\x00[camera]\nfov = 60\n")
    put("fuzz_scene", "bad_syntax.toml", b"\x00[camera\neye = [1, 2,\n")
    put("fuzz_scene", "raw_volume.toml", b"\x00[volume]\nfile = \"head.raw\"\nsize = [64, 64, 32]\ntype = \"u16\"\n")
    put("fuzz_scene", "override_eye", b"\x01camera.eye=[128,128,-128]")
    put("fuzz_scene", "override_word", b"\x01render.method=er-f2b")
    put("fuzz_scene", "override_table", b"\x01transfer={points=[[0,0,0,0,0],[1,1,1,1,1]]}")
    put("fuzz_scene", "overrides_lines", b"\x02camera.fov_deg=90\nvolume.generator=sphere\nvolume.size=[8,8,8]\narch.pes=8")
    put("fuzz_scene", "override_empty_key", b"\x01a..b=1")


if __name__ == "__main__":
    seeds_nifti()
    seeds_den()
    seeds_raw()
    seeds_tiff()
    seeds_scene()
