// Readers of real volume data (NIfTI-1, VolPack .den, headerless raw, TIFF stacks), the one
// quantisation rule they share, and loadVolume(), which picks a generator or a reader.
// Every reader validates sizes against the file before allocating and throws ercube::Error
// ("FILE: what was expected") rather than returning a partial volume.
#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include <fmt/format.h>
#include <nifti1_io.h>
#include <OpenImageIO/imageio.h>

#include "host/util/error.h"
#include "host/volume/volume.h"

namespace fs = std::filesystem;

namespace ercube {

uint16_t quantise(double v, double lo, double hi, int bits) {
  if (!(hi > lo) || std::isnan(v)) return 0;
  const double top = double((1u << bits) - 1);
  const double c = std::min(hi, std::max(lo, v));
  // Multiply before dividing so integer inputs give the exactly rounded round(v*M/N).
  return static_cast<uint16_t>(std::min(top, std::round((c - lo) * top / (hi - lo))));
}

namespace {

[[noreturn]] void fail(const fs::path& file, const std::string& what) { throw Error(file.string() + ": " + what); }

// One line: library messages may carry newlines.
std::string oneLine(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

void checkBits(const fs::path& file, int bits) {
  if (bits < 8 || bits > 16) fail(file, fmt::format("voxel bits must be in 8..16, got {}", bits));
}

uint64_t existingFileSize(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) fail(file, "no such file");
  if (!fs::is_regular_file(file, ec)) fail(file, "not a regular file");
  const uint64_t n = fs::file_size(file, ec);
  if (ec) fail(file, "cannot read file size (" + ec.message() + ")");
  return n;
}

std::vector<unsigned char> readBytes(const fs::path& file, uint64_t n) {
  std::vector<unsigned char> buf(static_cast<size_t>(n));
  std::ifstream in(file, std::ios::binary);
  if (!in || !in.read(reinterpret_cast<char*>(buf.data()), std::streamsize(n)))
    fail(file, fmt::format("cannot read {} bytes", n));
  return buf;
}

// A zero volume after checking the dimensions; nothing is allocated for absurd headers.
Volume allocate(const fs::path& file, int64_t nx, int64_t ny, int64_t nz, int bits) {
  if (nx < 1 || ny < 1 || nz < 1 || nx > 65535 || ny > 65535 || nz > 65535)
    fail(file, fmt::format("expected dimensions in 1..65535, got {}x{}x{}", nx, ny, nz));
  const uint64_t n = uint64_t(nx) * uint64_t(ny) * uint64_t(nz);
  if (n > kMaxVolumeVoxels)
    fail(file, fmt::format("{}x{}x{} exceeds the {} voxel limit", nx, ny, nz, kMaxVolumeVoxels));
  Volume v;
  v.size = glm::ivec3(int(nx), int(ny), int(nz));
  v.bits = bits;
  v.voxels.assign(static_cast<size_t>(n), 0);
  return v;
}

// Integer data of stored width B: round(v * (2^bits-1) / (2^B-1)), values above 2^B-1 clamped.
template <class Get>
void quantiseInteger(Volume& v, int storedBits, Get get) {
  const double hi = double((uint64_t{1} << storedBits) - 1);
  for (size_t i = 0; i < v.voxels.size(); ++i) v.voxels[i] = quantise(double(get(i)), 0.0, hi, v.bits);
}

// Float (or rescaled) data: the finite min..max of the data onto 0 .. 2^bits-1. Non-finite
// values do not set the range; NaN maps to 0, infinities clamp to the ends.
template <class Get>
void quantiseRange(Volume& v, Get get) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (size_t i = 0; i < v.voxels.size(); ++i) {
    const double x = get(i);
    if (std::isfinite(x)) lo = std::min(lo, x), hi = std::max(hi, x);
  }
  for (size_t i = 0; i < v.voxels.size(); ++i) v.voxels[i] = quantise(get(i), lo, hi, v.bits);
}

uint16_t le16(const unsigned char* p) { return uint16_t(p[0] | (p[1] << 8)); }
uint32_t le32(const unsigned char* p) {
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Headerless raw.

Volume readRaw(const fs::path& file, glm::ivec3 size, const std::string& type, int bits) {
  checkBits(file, bits);
  int bytes = 0;
  if (type == "u8")
    bytes = 1;
  else if (type == "u16" || type == "u12")
    bytes = 2;
  else if (type == "f32")
    bytes = 4;
  else
    fail(file, fmt::format("unknown raw sample type '{}' (expected u8, u16, u12 or f32)", type));
  const uint64_t actual = existingFileSize(file);
  if (size.x < 1 || size.y < 1 || size.z < 1)
    fail(file, fmt::format("raw dimensions must be positive, got {}x{}x{}", size.x, size.y, size.z));
  // Before the byte count: 2^21 x 2^21 x 2^22 would wrap it to 0 and match an empty file.
  if (size.x > 65535 || size.y > 65535 || size.z > 65535)
    fail(file, fmt::format("expected raw dimensions in 1..65535, got {}x{}x{}", size.x, size.y, size.z));
  const uint64_t expected = uint64_t(size.x) * uint64_t(size.y) * uint64_t(size.z) * uint64_t(bytes);
  if (actual != expected)
    fail(file, fmt::format("expected {} bytes for a {}x{}x{} {} raw volume, got {}", expected, size.x, size.y, size.z,
                           type, actual));
  Volume v = allocate(file, size.x, size.y, size.z, bits);
  const std::vector<unsigned char> buf = readBytes(file, actual);
  const unsigned char* p = buf.data();
  if (type == "u8")
    quantiseInteger(v, 8, [&](size_t i) { return p[i]; });
  else if (type == "u16")
    quantiseInteger(v, 16, [&](size_t i) { return le16(p + 2 * i); });
  else if (type == "u12")
    quantiseInteger(v, 12, [&](size_t i) { return le16(p + 2 * i); });
  else
    quantiseRange(v, [&](size_t i) { return double(std::bit_cast<float>(le32(p + 4 * i))); });
  return v;
}

// ---------------------------------------------------------------------------------------------
// VolPack .den: 29 shorts then an int (62 bytes), in the writer's byte order (detected from map_version),
// then map_length bytes of u8 densities, x fastest.

Volume readDen(const fs::path& file, int bits) {
  checkBits(file, bits);
  constexpr uint64_t kHeader = 29 * 2 + 4;  // map_version .. map_warps, map_length
  const uint64_t actual = existingFileSize(file);
  if (actual < 2) fail(file, "not a VolPack .den file (empty)");
  std::ifstream in(file, std::ios::binary);
  unsigned char hdr[kHeader] = {};
  if (!in.read(reinterpret_cast<char*>(hdr), std::streamsize(std::min(actual, kHeader))))
    fail(file, "cannot read the .den header");
  bool swap;  // true: big-endian file
  const uint16_t magic = le16(hdr);
  if (magic == 1)
    swap = false;
  else if (magic == 0x0100)
    swap = true;
  else
    fail(file, fmt::format("not a VolPack .den file (bad magic 0x{:04x}, expected 0x0001)", magic));
  if (actual < kHeader) fail(file, fmt::format("truncated .den header: expected {} bytes, got {}", kHeader, actual));
  auto s16 = [&](int k) {
    const unsigned char* p = hdr + 2 * k;
    return int16_t(swap ? (p[0] << 8) | p[1] : (p[1] << 8) | p[0]);
  };
  const int lenX = s16(25), lenY = s16(26), lenZ = s16(27);  // map_len[3]
  const unsigned char* q = hdr + 58;                         // map_length
  const uint32_t mapLength =
      swap ? (uint32_t(q[0]) << 24) | (uint32_t(q[1]) << 16) | (uint32_t(q[2]) << 8) | q[3] : le32(q);
  if (lenX < 1 || lenY < 1 || lenZ < 1) fail(file, fmt::format("bad .den header: map_len {}x{}x{}", lenX, lenY, lenZ));
  const uint64_t n = uint64_t(lenX) * uint64_t(lenY) * uint64_t(lenZ);
  if (mapLength != n)
    fail(file, fmt::format("inconsistent .den header: map_length {} but map_len {}x{}x{} = {}", mapLength, lenX, lenY,
                           lenZ, n));
  if (actual < kHeader + n)
    fail(file, fmt::format("truncated .den file: expected {} bytes, got {}", kHeader + n, actual));
  Volume v = allocate(file, lenX, lenY, lenZ, bits);
  std::vector<unsigned char> data(static_cast<size_t>(n));
  if (!in.read(reinterpret_cast<char*>(data.data()), std::streamsize(n)))
    fail(file, fmt::format("cannot read {} density bytes", n));
  quantiseInteger(v, 8, [&](size_t i) { return data[i]; });
  return v;
}

// ---------------------------------------------------------------------------------------------
// NIfTI-1 through libnifti (it handles .nii, .nii.gz, .hdr/.img, byte order and gzip).

namespace {
struct NiftiFree {
  void operator()(nifti_image* p) const { nifti_image_free(p); }
};

const char* niftiTypeName(int dt) {
  const char* s = nifti_datatype_string(dt);
  return s ? s : "?";
}
}  // namespace

Volume readNifti(const fs::path& file, int bits) {
  checkBits(file, bits);
  const uint64_t fileBytes = existingFileSize(file);
  const std::string name = file.string();
  nifti_set_debug_level(0);
  if (is_nifti_file(name.c_str()) < 0) fail(file, "not a NIfTI-1 file (bad header)");
  std::unique_ptr<nifti_image, NiftiFree> nim(nifti_image_read(name.c_str(), 0));
  if (!nim) fail(file, "not a readable NIfTI-1 file");
  const int64_t nx = nim->nx, ny = nim->ndim >= 2 ? nim->ny : 1, nz = nim->ndim >= 3 ? nim->nz : 1;
  int nbyper = 0, swapsize = 0;
  nifti_datatype_sizes(nim->datatype, &nbyper, &swapsize);
  switch (nim->datatype) {
    case DT_UINT8:
    case DT_INT8:
    case DT_INT16:
    case DT_UINT16:
    case DT_INT32:
    case DT_UINT32:
    case DT_INT64:
    case DT_UINT64:
    case DT_FLOAT32:
    case DT_FLOAT64:
      break;
    default:
      fail(file, fmt::format("unsupported NIfTI datatype {} ({}); expected a scalar integer or float type",
                             nim->datatype, niftiTypeName(nim->datatype)));
  }
  if (nx < 1 || ny < 1 || nz < 1 || nx > 65535 || ny > 65535 || nz > 65535)
    fail(file, fmt::format("expected NIfTI dimensions in 1..65535, got {}x{}x{}", nx, ny, nz));
  const uint64_t want = uint64_t(nx) * uint64_t(ny) * uint64_t(nz) * uint64_t(nbyper);
  const bool gz = lower(file.extension().string()) == ".gz";
  // Plausibility before libnifti allocates: an uncompressed file must hold the first volume;
  // gzip cannot expand more than ~1032:1.
  if (nim->nifti_type == NIFTI_FTYPE_NIFTI1_1 && !gz && fileBytes < uint64_t(nim->iname_offset) + want)
    fail(file, fmt::format("truncated NIfTI file: expected at least {} bytes, got {}",
                           uint64_t(nim->iname_offset) + want, fileBytes));
  if (gz && want > fileBytes * 1100)
    fail(file,
         fmt::format("NIfTI header claims {}x{}x{} voxels, impossible for a {} byte gzip file", nx, ny, nz, fileBytes));
  Volume v = allocate(file, nx, ny, nz, bits);

  // The first 3-D volume only: dims[i] = -1 keeps that axis, an index picks one slab.
  const int dims[8] = {0, -1, nim->ndim >= 2 ? -1 : 0, nim->ndim >= 3 ? -1 : 0, 0, 0, 0, 0};
  void* raw = nullptr;
  const int64_t got = nifti_read_collapsed_image(nim.get(), dims, &raw);
  std::unique_ptr<void, decltype(&std::free)> hold(raw, &std::free);
  if (got < 0 || raw == nullptr || uint64_t(got) < want)
    fail(file,
         fmt::format("cannot read the NIfTI voxel data (expected {} bytes of {})", want, niftiTypeName(nim->datatype)));

  const double slope = nim->scl_slope, inter = nim->scl_inter;
  const bool scaled = slope != 0 && std::isfinite(slope) && std::isfinite(inter) && !(slope == 1 && inter == 0);
  auto run = [&](auto tag) {
    using T = decltype(tag);
    const T* p = static_cast<const T*>(raw);
    if constexpr (std::is_same_v<T, uint8_t>) {
      if (!scaled) return quantiseInteger(v, 8, [&](size_t i) { return p[i]; });
    }
    if (scaled)
      quantiseRange(v, [&](size_t i) { return double(p[i]) * slope + inter; });
    else
      quantiseRange(v, [&](size_t i) { return double(p[i]); });
  };
  switch (nim->datatype) {
    case DT_UINT8:
      run(uint8_t{});
      break;
    case DT_INT8:
      run(int8_t{});
      break;
    case DT_INT16:
      run(int16_t{});
      break;
    case DT_UINT16:
      run(uint16_t{});
      break;
    case DT_INT32:
      run(int32_t{});
      break;
    case DT_UINT32:
      run(uint32_t{});
      break;
    case DT_INT64:
      run(int64_t{});
      break;
    case DT_UINT64:
      run(uint64_t{});
      break;
    case DT_FLOAT32:
      run(float{});
      break;
    case DT_FLOAT64:
      run(double{});
      break;
  }
  return v;
}

// ---------------------------------------------------------------------------------------------
// TIFF stacks through OpenImageIO: a multi-page TIFF (subimage = z slice) or a folder of
// .tif/.tiff files sorted by name (first subimage of each = z slice). Channel 0 is used.

namespace {
struct Slice {
  fs::path file;
  int subimage;
  OIIO::ImageSpec spec;
};

// OIIO's TIFF reader only: ImageInput::open(file) falls back to every other format plugin when
// the TIFF reader refuses a file, so a ".tif" holding PNG, EXR, ... bytes would be decoded (and
// each refusal costs a trial of every plugin).
std::unique_ptr<OIIO::ImageInput> openImage(const fs::path& file) {
  auto in = OIIO::ImageInput::create("tiff");
  if (!in) fail(file, "OpenImageIO has no TIFF reader (" + oneLine(OIIO::geterror()) + ")");
  OIIO::ImageSpec spec;
  if (!in->open(file.string(), spec)) {
    const std::string why = oneLine(in->geterror());
    (void)OIIO::geterror();
    fail(file, "not a readable TIFF image" + (why.empty() ? std::string() : " (" + why + ")"));
  }
  return in;
}

// Largest decoded-to-file size ratio a compressed TIFF may claim (see readTiffStack).
constexpr double kMaxTiffExpansion = 2048;

bool isTiffName(const fs::path& p) {
  const std::string e = lower(p.extension().string());
  return e == ".tif" || e == ".tiff";
}

// A folder's .tif/.tiff files sorted by name, the first subimage of each a slice.
std::vector<Slice> folderSlices(const fs::path& folder) {
  std::error_code ec;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(folder, ec))
    if (e.is_regular_file() && isTiffName(e.path())) files.push_back(e.path());
  if (ec) fail(folder, "cannot list folder (" + ec.message() + ")");
  if (files.empty()) fail(folder, "folder holds no .tif or .tiff files");
  std::sort(files.begin(), files.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename().string() < b.filename().string(); });
  std::vector<Slice> slices;
  for (const auto& f : files) {
    auto in = openImage(f);
    slices.push_back({f, 0, in->spec()});
    in->close();
  }
  return slices;
}

// A multi-page TIFF's pages, each a slice.
std::vector<Slice> pageSlices(const fs::path& file) {
  std::vector<Slice> slices;
  auto in = openImage(file);
  for (int s = 0; in->seek_subimage(s, 0); ++s) {
    slices.push_back({file, s, in->spec()});
    if (slices.size() > 65535) fail(file, "more than 65535 pages");
  }
  (void)in->geterror();
  if (slices.empty()) fail(file, "TIFF holds no images");
  return slices;
}

// Plausibility before anything is allocated: the decoded samples a file's pages claim (all
// channels, at the stored bits per sample) must fit in the file when uncompressed, and be at most
// kMaxTiffExpansion times the file size when compressed (deflate stops near 1032:1, LZW near
// 1400:1), so a few-byte header cannot make the reader allocate gigabytes.
void checkClaimedSizes(const std::vector<Slice>& slices) {
  for (size_t i = 0; i < slices.size();) {
    const fs::path& f = slices[i].file;
    std::error_code sizeEc;
    const uint64_t fileBytes = fs::file_size(f, sizeEc);
    double claimed = 0;  // bytes; double: width * height * channels * pages may exceed 2^64
    bool compressed = false;
    for (; i < slices.size() && slices[i].file == f; ++i) {
      const OIIO::ImageSpec& sp = slices[i].spec;
      const int bitsPerSample = sp.get_int_attribute("oiio:BitsPerSample", int(sp.format.size() * 8));
      claimed += double(sp.width) * double(sp.height) * double(std::max(1, sp.depth)) *
                 double(std::max(1, sp.nchannels)) * double(std::max(1, bitsPerSample)) / 8;
      const std::string c = lower(sp.get_string_attribute("compression", "none"));
      compressed = compressed || (c != "none" && !c.empty());
    }
    if (sizeEc) fail(f, "cannot read file size (" + sizeEc.message() + ")");
    if (!compressed && claimed > double(fileBytes))
      fail(f, fmt::format("truncated TIFF: its uncompressed pages need {:.0f} bytes, the file has {}", claimed,
                          fileBytes));
    if (compressed && claimed > double(fileBytes) * kMaxTiffExpansion)
      fail(f, fmt::format("TIFF pages claim {:.0f} bytes of samples, impossible for a {} byte file "
                          "(at most {}:1 compression)",
                          claimed, fileBytes, kMaxTiffExpansion));
  }
}

// Every slice a 2-D image with channels, the size of the first. Returns whether every slice is
// u8 or u16, to be read as u16 and quantised by the integer rule.
bool checkSlicesAgree(const std::vector<Slice>& slices) {
  const OIIO::ImageSpec& first = slices.front().spec;
  bool integer16 = true;
  for (const Slice& s : slices) {
    const std::string where = s.subimage ? fmt::format("page {}: ", s.subimage) : std::string();
    if (s.spec.depth != 1) fail(s.file, where + fmt::format("expected a 2-D slice, got depth {}", s.spec.depth));
    if (s.spec.width != first.width || s.spec.height != first.height)
      fail(s.file, where + fmt::format("slice is {}x{}, expected {}x{} like the first slice", s.spec.width,
                                       s.spec.height, first.width, first.height));
    if (s.spec.nchannels < 1) fail(s.file, where + "slice has no channels");
    if (s.spec.format != OIIO::TypeDesc::UINT8 && s.spec.format != OIIO::TypeDesc::UINT16) integer16 = false;
  }
  return integer16;
}

// Pass 2: channel 0 of each slice into v. Like every other reader this keeps file order: image
// row r (OIIO's rows run top first) is y = r, pixel column c is x = c.
void readSlices(const std::vector<Slice>& slices, bool integer16, Volume& v) {
  const OIIO::ImageSpec& first = slices.front().spec;
  const size_t plane = size_t(first.width) * size_t(first.height);
  std::vector<uint16_t> ints(integer16 ? v.count() : 0);
  std::vector<float> floats(integer16 ? 0 : v.count());
  std::unique_ptr<OIIO::ImageInput> in;
  fs::path open;
  for (size_t z = 0; z < slices.size(); ++z) {
    const Slice& s = slices[z];
    if (!in || open != s.file) {
      in = openImage(s.file);
      open = s.file;
    }
    void* dst = integer16 ? static_cast<void*>(ints.data() + z * plane) : floats.data() + z * plane;
    const bool ok =
        in->read_image(s.subimage, 0, 0, 1, integer16 ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::FLOAT, dst);
    if (!ok) {
      const std::string why = oneLine(in->geterror());
      fail(s.file, fmt::format("cannot read slice {}{}", z, why.empty() ? "" : " (" + why + ")"));
    }
  }
  if (integer16)
    quantiseInteger(v, 16, [&](size_t i) { return ints[i]; });
  else
    quantiseRange(v, [&](size_t i) { return double(floats[i]); });
}
}  // namespace

Volume readTiffStack(const fs::path& fileOrFolder, int bits) {
  checkBits(fileOrFolder, bits);
  std::error_code ec;
  if (!fs::exists(fileOrFolder, ec)) fail(fileOrFolder, "no such file");
  // Pass 1: every slice's spec, so sizes are checked before anything big is allocated.
  const std::vector<Slice> slices =
      fs::is_directory(fileOrFolder, ec) ? folderSlices(fileOrFolder) : pageSlices(fileOrFolder);
  checkClaimedSizes(slices);
  const bool integer16 = checkSlicesAgree(slices);
  const OIIO::ImageSpec& first = slices.front().spec;
  Volume v = allocate(fileOrFolder, first.width, first.height, int64_t(slices.size()), bits);
  readSlices(slices, integer16, v);
  return v;
}

// ---------------------------------------------------------------------------------------------

Volume loadVolume(const VolumeSpec& spec, int bits) {
  if (!spec.generator.empty()) {
    const std::string& g = spec.generator;
    if (g == "checker") return makeChecker(spec.size, spec.cube, bits);
    if (g == "neuron") return makeNeuron(spec.size, spec.seed, bits);
    if (g == "impulse") return makeImpulse(spec.size, bits);
    if (g == "sphere") return makeSphere(spec.size, bits);
    if (g == "ramp") return makeRamp(spec.size, bits);
    std::string names;
    for (const char* n : kVolumeGenerators) names += (names.empty() ? "" : ", ") + std::string(n);
    throw Error(fmt::format("unknown volume generator '{}' (expected one of: {})", g, names));
  }
  const fs::path& f = spec.file;
  if (f.empty()) throw Error("volume: expected a generator name or a file, got neither");
  std::error_code ec;
  if (!fs::exists(f, ec)) fail(f, "no such file");
  if (fs::is_directory(f, ec)) return readTiffStack(f, bits);
  const std::string name = lower(f.filename().string());
  auto ends = [&](const std::string& s) {
    return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
  };
  if (ends(".nii") || ends(".nii.gz")) return readNifti(f, bits);
  if (ends(".den")) return readDen(f, bits);
  if (ends(".raw")) return readRaw(f, spec.size, spec.type, bits);
  if (ends(".tif") || ends(".tiff")) return readTiffStack(f, bits);
  fail(f,
       "unsupported volume file type (expected .nii, .nii.gz, .den, .raw, .tif, .tiff, or a "
       "folder of TIFF slices)");
}

}  // namespace ercube
