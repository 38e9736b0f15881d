#include "host/golden/golden.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cassert>
#include <climits>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <type_traits>
#include <utility>
#include <vector>

#include <immintrin.h>
#include <sys/mman.h>

#include <glm/geometric.hpp>

#include "host/frame/leap.h"
#include "host/util/parallel.h"
#include "rtl_model/numerics.h"

namespace ercube {
namespace {

// The storage of the golden model's large buffers (the channel buffers, the slab): a zeroed array
// of a trivially copyable T, of 512 KiB or more straight from mmap (zero pages, not cleared
// again) and on transparent huge pages where the kernel grants them (madvise mode; else ordinary
// pages), smaller ones from calloc. A process renders one frame, so every page of a buffer is new
// and faults in: in this VM a 4 KiB fault took about 2.7 us, 5.6 ms for the 8 MiB of the head's
// deepest f2b level, against 1.1 ms on 2 MiB pages; and a vector zeroed its pages a second time.
template <class T>
class ZeroedArray {
  static_assert(std::is_trivially_copyable_v<T>);
  static constexpr size_t kHuge = size_t(2) << 20, kLarge = kHuge / 4;

 public:
  ZeroedArray() = default;
  explicit ZeroedArray(size_t n) : n_(n) {
    const size_t bytes = n * sizeof(T);
    if (bytes == 0) return;
    if (bytes < kLarge) {
      p_ = static_cast<T*>(std::calloc(n, sizeof(T)));
      if (!p_) throw std::bad_alloc();
      return;
    }
    // Whole 2 MiB pages from a 2 MiB boundary: map one page more, and unmap what lies outside.
    mapped_ = (bytes + kHuge - 1) / kHuge * kHuge;
    void* q = mmap(nullptr, mapped_ + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (q == MAP_FAILED) throw std::bad_alloc();
    char* base = static_cast<char*>(q);
    char* aligned = reinterpret_cast<char*>((reinterpret_cast<uintptr_t>(base) + kHuge - 1) / kHuge * kHuge);
    if (aligned > base) munmap(base, size_t(aligned - base));
    if (aligned + mapped_ < base + mapped_ + kHuge)
      munmap(aligned + mapped_, size_t(base + mapped_ + kHuge - (aligned + mapped_)));
#ifdef MADV_HUGEPAGE
    madvise(aligned, mapped_, MADV_HUGEPAGE);  // advice only: no huge page, no harm
#endif
    p_ = reinterpret_cast<T*>(aligned);
  }
  ~ZeroedArray() { release(); }
  ZeroedArray(ZeroedArray&& o) noexcept
      : p_(std::exchange(o.p_, nullptr)), n_(std::exchange(o.n_, 0)), mapped_(std::exchange(o.mapped_, 0)) {}
  ZeroedArray& operator=(ZeroedArray&& o) noexcept {
    if (this != &o) {
      release();
      p_ = std::exchange(o.p_, nullptr), n_ = std::exchange(o.n_, 0), mapped_ = std::exchange(o.mapped_, 0);
    }
    return *this;
  }
  T* data() { return p_; }
  const T* data() const { return p_; }
  size_t size() const { return n_; }
  T& operator[](size_t i) { return p_[i]; }
  const T& operator[](size_t i) const { return p_[i]; }

 private:
  void release() {
    if (!p_) return;
    if (mapped_ > 0)
      munmap(p_, mapped_);
    else
      std::free(p_);
    p_ = nullptr;
  }
  T* p_ = nullptr;
  size_t n_ = 0, mapped_ = 0;  // mapped_: bytes mapped, 0 for calloc
};

// What a row of samples did: taken (interpolated and classified, composited if not transparent)
// and leapt (skipped in a transparent block, render.space_leaping).
struct SampleCount {
  int64_t taken = 0, leapt = 0;
  SampleCount& operator+=(const SampleCount& o) {
    taken += o.taken;
    leapt += o.leapt;
    return *this;
  }
};

// One slice's voxels and central-difference gradients (on the voxel grid, in slice coordinates),
// padded by a ring of zeros so that bilinear interpolation at the last voxel needs no test. A
// voxel's density and gradient are one 16-byte cell, so that a sample's two neighbours along u
// are one 32-byte load (BatchedRows::interpolateAvx2 takes all 16 corner values in two).
struct Slab {
  int pitch = 0;
  ZeroedArray<std::array<int32_t, 4>> cell;  // density, gradient u, v, s
  bool avx2 = false;  // fill the inner rows with the AVX2 loop (the batched rows' AVX2 build only)

  explicit Slab(glm::ivec3 dims)
      : pitch(dims.x + 2), cell(size_t(pitch) * (dims.y + 2)), rows(dims.y), ready(size_t(dims.y)) {}
  int index(int u, int v) const { return (v + 1) * pitch + (u + 1); }
  int32_t density(int i) const { return cell[size_t(i)][0]; }
  int32_t gradient(int i, int k) const { return cell[size_t(i)][size_t(1 + k)]; }

  void fill(const SliceView& vol, int s, RowTeam& team) {
    parallelRows(team, 0, vol.dims.y - 1, int64_t(vol.dims.x) * vol.dims.y,
                 [&](int v, int64_t&) { fillRow(vol, s, v); });
  }

  // The batched rows fill the slab row by row as they need it (fillRows): with leaping and early
  // termination, about half the rows of the head's f2b frame hold no sample that is taken, and
  // the fill is bound by its reads of the volume (a quarter of that frame's time, by perf, when
  // it filled every row). `ready[v]`: 0 row v not filled for this slice, 1 being filled, 2 filled.
  // A row of samples is one thread's; two threads may want the same slab row (their blocks of
  // rows meet), and one fills it while the other waits. Either way the cells are fillRow's.
  int rows = 0;
  std::vector<std::atomic<uint8_t>> ready;
  const SliceView* lazyView = nullptr;
  int lazySlice = 0;
  void beginLazy(const SliceView& vol, int s) {
    lazyView = &vol;
    lazySlice = s;
    for (auto& r : ready) r.store(0, std::memory_order_relaxed);
  }
  // Slab rows iv and iv + 1 (a footprint starting at row iv; rows -1 and `rows` are the ring of
  // zeros, never written).
  [[gnu::noinline]] void fillRows(int iv) {
    for (int v = std::max(iv, 0); v <= std::min(iv + 1, rows - 1); ++v) {
      std::atomic<uint8_t>& r = ready[size_t(v)];
      if (r.load(std::memory_order_acquire) == 2) continue;
      uint8_t expected = 0;
      if (r.compare_exchange_strong(expected, 1, std::memory_order_acquire)) {
        fillRow(*lazyView, lazySlice, v);
        r.store(2, std::memory_order_release);
      } else {
        while (r.load(std::memory_order_acquire) != 2) std::this_thread::yield();
      }
    }
  }
  // Row v of slice s: each voxel's density and central differences, a neighbour outside the
  // volume counting as zero (SliceView::at). Away from the volume's faces every neighbour is
  // inside: those voxels are addressed by stride with no test (vol.at() tests each of the seven
  // reads; that was three quarters of a voxel's cost), and where u has unit stride the AVX2 build
  // takes eight at a time. A row on a face (v or s at the volume's edge), and the first and last
  // voxel of every row, test only the neighbours that can be outside. All give the same values.
  void fillRow(const SliceView& vol, int s, int v) {
    const glm::ivec3 d = vol.dims;
    const int64_t su = vol.stride_u, sv = vol.stride_v, ss = vol.stride_s;
    const uint16_t* p = vol.data + vol.offset + int64_t(v) * sv + int64_t(s) * ss;  // voxel (0, v, s)
    std::array<int32_t, 4>* out = &cell[size_t(index(0, v))];
    const bool vm = v >= 1, vp = v + 1 < d.y, sm = s >= 1, sp = s + 1 < d.z;
    auto face = [&](int u) {
      const uint16_t* c = p + int64_t(u) * su;
      out[u] = {c[0], int32_t(u + 1 < d.x ? c[su] : 0) - int32_t(u >= 1 ? c[-su] : 0),
                int32_t(vp ? c[sv] : 0) - int32_t(vm ? c[-sv] : 0), int32_t(sp ? c[ss] : 0) - int32_t(sm ? c[-ss] : 0)};
    };
    if (!(vm && vp && sm && sp) || d.x < 3) {
      for (int u = 0; u < d.x; ++u) face(u);
      return;
    }
    face(0);
    int u = 1;
    if (avx2 && su == 1) u = fillUnitStrideAvx2(p, sv, ss, out, d.x - 1);
    for (; u < d.x - 1; ++u) {
      const uint16_t* c = p + int64_t(u) * su;
      out[u] = {c[0], int32_t(c[su]) - c[-su], int32_t(c[sv]) - c[-sv], int32_t(c[ss]) - c[-ss]};
    }
    face(d.x - 1);
  }
  // Voxels u = 1, 9, 17, ... of an inner row with unit stride along u, eight at a time while all
  // eight and their neighbours along u are before `end`; returns the first voxel not filled.
  [[gnu::target("avx2")]] static int fillUnitStrideAvx2(const uint16_t* p, int64_t sv, int64_t ss,
                                                        std::array<int32_t, 4>* out, int end) {
    int u = 1;
    for (; u + 8 <= end; u += 8) {
      const uint16_t* c = p + u;
      const __m256i density = widen8(c);
      const __m256i gu = _mm256_sub_epi32(widen8(c + 1), widen8(c - 1));
      const __m256i gv = _mm256_sub_epi32(widen8(c + sv), widen8(c - sv));
      const __m256i gs = _mm256_sub_epi32(widen8(c + ss), widen8(c - ss));
      // 4 x 8 transpose into eight cells (density, gu, gv, gs).
      const __m256i du0 = _mm256_unpacklo_epi32(density, gu),
                    du1 = _mm256_unpackhi_epi32(density, gu);  // voxels 0 1 | 4 5, 2 3 | 6 7
      const __m256i vs0 = _mm256_unpacklo_epi32(gv, gs), vs1 = _mm256_unpackhi_epi32(gv, gs);
      const __m256i c0 = _mm256_unpacklo_epi64(du0, vs0), c1 = _mm256_unpackhi_epi64(du0, vs0);  // cells 0 | 4, 1 | 5
      const __m256i c2 = _mm256_unpacklo_epi64(du1, vs1), c3 = _mm256_unpackhi_epi64(du1, vs1);  // cells 2 | 6, 3 | 7
      __m256i* o = reinterpret_cast<__m256i*>(out + u);
      _mm256_storeu_si256(o, _mm256_permute2x128_si256(c0, c1, 0x20));
      _mm256_storeu_si256(o + 1, _mm256_permute2x128_si256(c2, c3, 0x20));
      _mm256_storeu_si256(o + 2, _mm256_permute2x128_si256(c0, c1, 0x31));
      _mm256_storeu_si256(o + 3, _mm256_permute2x128_si256(c2, c3, 0x31));
    }
    return u;
  }
  // Eight 16-bit voxels from q, as 32-bit lanes.
  [[gnu::target("avx2"), gnu::always_inline]] static __m256i widen8(const uint16_t* q) {
    return _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q)));
  }
};

// A level's compositing buffer: rays [m_lo, m_lo + width) x [n_lo, n_lo + height), each ray's
// channels together (array of structs). The scalar loops' buffer, and the merges' unrounded sums.
template <class R>
struct RayBuffer {
  using Ray = R;
  int m_lo = 0, n_lo = 0, width = 0, height = 0;
  std::vector<Ray> rays;
  Ray zero{};

  RayBuffer(const Level& l, Ray z)
      : m_lo(l.m_lo), n_lo(l.n_lo), width(std::max(0, l.width())), height(std::max(0, l.height())),
        rays(size_t(width) * height, z), zero(z) {}
  Ray& at(int m, int n) { return rays[size_t(n - n_lo) * width + (m - m_lo)]; }
  const Ray& get(int m, int n) const {  // rays outside the buffer are empty
    const int x = m - m_lo, y = n - n_lo;
    if (x < 0 || y < 0 || x >= width || y >= height) return zero;
    return rays[size_t(y) * width + x];
  }
  void set(int m, int n, const Ray& r) { at(m, n) = r; }
};

// The fixed-point model's buffer for the batched rows: the same rays stored by channel (struct of
// arrays), each channel a plane of 32-bit words, so that a batch of neighbouring rays loads and
// stores a channel as one vector. 32 bits hold every value: colour and opacity are unorm codes
// of buffer_bits <= 24 (scene.cpp), as in the array's ray words (rtl_model/messages.h). The last
// index (channel 4) is 0 in every ray the batched rows see (post-classification only:
// BatchedRows::eligible), so it has no plane: get() gives 0 for it and set() takes only 0 (its
// plane was a fifth of the buffers' memory, each page of it faulted in and zeroed for nothing).
// Reads and writes give and take whole rays (64-bit channels), so the merges and splits below
// take either buffer; tests/host/golden/test_golden_batch.cpp compares the frames of both.
struct ChannelBuffer {
  using Ray = std::array<int64_t, num::kRayChannels>;
  static constexpr int kPlanes = num::kDensityChannel;  // R, G, B, A
  int m_lo = 0, n_lo = 0, width = 0, height = 0;
  size_t planeSize = 0;          // width x height
  ZeroedArray<int32_t> storage;  // the planes one after another
  Ray zero{};

  ChannelBuffer(const Level& l, const Ray& z)
      : m_lo(l.m_lo), n_lo(l.n_lo), width(std::max(0, l.width())), height(std::max(0, l.height())),
        planeSize(size_t(width) * size_t(height)), storage(kPlanes * planeSize), zero(z) {
    assert(z[num::kDensityChannel] == 0);
    for (int k = 0; k < kPlanes; ++k)  // `storage` starts zeroed
      if (z[size_t(k)] != 0) std::fill_n(plane(k), planeSize, narrow(z[size_t(k)]));
  }
  int32_t* plane(int k) { return storage.data() + size_t(k) * planeSize; }
  const int32_t* plane(int k) const { return storage.data() + size_t(k) * planeSize; }
  size_t index(int m, int n) const { return size_t(n - n_lo) * width + size_t(m - m_lo); }
  int32_t* row(int k, int m, int n) { return plane(k) + index(m, n); }  // channel k from ray (m, n) on
  Ray get(int m, int n) const {                                         // rays outside the buffer are empty
    const int x = m - m_lo, y = n - n_lo;
    if (x < 0 || y < 0 || x >= width || y >= height) return zero;
    Ray r{};
    for (int k = 0; k < kPlanes; ++k) r[size_t(k)] = plane(k)[index(m, n)];
    return r;
  }
  void set(int m, int n, const Ray& r) {
    assert(r[num::kDensityChannel] == 0);
    for (int k = 0; k < kPlanes; ++k) plane(k)[index(m, n)] = narrow(r[size_t(k)]);
  }
  static int32_t narrow(int64_t x) {
    assert(x >= INT32_MIN && x <= INT32_MAX);
    return int32_t(x);
  }
};

// Parent ray (m, n) as the weighted sum of children (2m + a, 2n + b), a, b in [lo, hi], rounded
// once by finishMerge (weights total 16).
template <class Buffer, class Arith, class Weight>
Buffer weightedMerge(const Buffer& child, const Level& parent, const Arith& A, int lo, int hi, Weight weight) {
  using Ray = typename Buffer::Ray;
  Buffer out(parent, child.zero);
  for (int n = parent.n_lo; n <= parent.n_hi; ++n)
    for (int m = parent.m_lo; m <= parent.m_hi; ++m) {
      Ray sum = child.zero;
      for (int b = lo; b <= hi; ++b)
        for (int a = lo; a <= hi; ++a) A.addWeighted(sum, child.get(2 * m + a, 2 * n + b), weight(a, b));
      out.set(m, n, A.finishMerge(sum));
    }
  return out;
}

// The same merge on the batched rows' channel buffer, plane by plane and tap by tap: each tap
// (a, b) adds w(a, b) child(2m + a, 2n + b) into a row of sums over the parents m whose child it
// reaches (a child outside the buffer is the zero ray, which adds nothing), in loops with no test
// that gcc vectorises. The same sums, added in another order, and the same rounding: the fixed-point
// model's finishMerge is roundShift(sum, kBartlettShift) on every channel. A sum is below
// 16 x 2^24 (buffer_bits <= 24): 32 bits hold it. (Through get(), ray by ray, the bounds test of
// each child was most of a merge's time.) The box merge takes it; the 3x3 Bartlett merge has its
// own, separable form below.
template <class Arith, class Weight>
ChannelBuffer weightedMerge(const ChannelBuffer& child, const Level& parent, const Arith&, int lo, int hi,
                            Weight weight) {
  ChannelBuffer out(parent, child.zero);
  assert(child.zero == ChannelBuffer::Ray{});
  if (out.width == 0 || child.width == 0) return out;
  const int childMHi = child.m_lo + child.width - 1, childNHi = child.n_lo + child.height - 1;
  std::vector<int32_t> sums(size_t(out.width));
  for (int k = 0; k < ChannelBuffer::kPlanes; ++k) {
    const int32_t* src = child.plane(k);
    int32_t* dst = out.plane(k);
    for (int n = parent.n_lo; n <= parent.n_hi; ++n) {
      std::fill(sums.begin(), sums.end(), 0);
      for (int b = lo; b <= hi; ++b) {
        const int y = 2 * n + b;
        if (y < child.n_lo || y > childNHi) continue;
        const int32_t* row = src + child.index(child.m_lo, y);
        for (int a = lo; a <= hi; ++a) {
          const int32_t w = weight(a, b);
          // Parents m whose child 2m + a is in the buffer.
          const int from = std::max(parent.m_lo, int(num::ceilDiv(child.m_lo - a, 2)));
          const int to = std::min(parent.m_hi, int(num::floorDiv(childMHi - a, 2)));
          const int first = 2 * from + a - child.m_lo;  // the child of parent `from`, in the row
          int32_t* sum = sums.data() + (from - parent.m_lo);
          for (int i = 0; i <= to - from; ++i) sum[i] += w * row[first + 2 * i];
        }
      }
      int32_t* parents = dst + out.index(parent.m_lo, n);
      for (int i = 0; i < out.width; ++i) parents[i] = int32_t(num::roundShift(sums[size_t(i)], num::kBartlettShift));
    }
  }
  return out;
}

// §3.1's comparator: one Bartlett filter of width W = 2^k, decimated by W: parent (m, n) = sum of
// w(a) w(b) child(W m + a, W n + b), w(a) = W - |a| for |a| < W (total 16^k), rounded once. k
// cascaded merges give the same weights (Eq. 7) but round after each merge. Separable: rows
// first, into unrounded sums (64-bit, whichever buffer), then columns.
template <class Buffer, class Arith>
Buffer wideBartlettBuffer(const Buffer& child, const Level& parent, const Arith& A, int k) {
  using Ray = typename Buffer::Ray;
  const int W = 1 << k;
  Level rows = parent;  // parent columns, child rows
  rows.n_lo = child.n_lo;
  rows.n_hi = child.n_lo + child.height - 1;
  RayBuffer<Ray> partial(rows, child.zero);
  for (int n = rows.n_lo; n <= rows.n_hi; ++n)
    for (int m = parent.m_lo; m <= parent.m_hi; ++m) {
      Ray sum = child.zero;
      for (int a = 1 - W; a < W; ++a) A.addWeighted(sum, child.get(W * m + a, n), W - std::abs(a));
      partial.at(m, n) = sum;
    }
  Buffer out(parent, child.zero);
  for (int n = parent.n_lo; n <= parent.n_hi; ++n)
    for (int m = parent.m_lo; m <= parent.m_hi; ++m) {
      Ray sum = child.zero;
      for (int b = 1 - W; b < W; ++b) A.addWeighted(sum, partial.get(m, W * n + b), W - std::abs(b));
      out.set(m, n, A.finishWide(sum, 4 * k));
    }
  return out;
}

// §2.3: parent ray (m, n) is the 3x3 Bartlett-weighted sum of children (2m + a, 2n + b), a, b in
// {-1, 0, 1}, with weights (1, 2, 1) x (1, 2, 1) / 16. The centre child is the parent's own
// continuation, so every merge keeps the ray lattice exact.
template <class Buffer, class Arith>
Buffer bartlettMergeBuffer(const Buffer& child, const Level& parent, const Arith& A) {
  return weightedMerge(child, parent, A, -1, 1,
                       [](int a, int b) { return num::kBartlettTap[a + 1] * num::kBartlettTap[b + 1]; });
}

// The same 3x3 merge on the batched rows' channel buffer, separably: for parent row n, the child
// rows 2n - 1, 2n, 2n + 1 summed down each column with weights 1, 2, 1 (a child outside the buffer
// is the zero ray), then along the row, parent m = col(2m - 1) + 2 col(2m) + col(2m + 1), four
// parents at a time in SSE2 (the even and odd columns apart by two shuffles), and rounded once,
// roundShift(sum, kBartlettShift), as finishMerge. The same sum of the same nine products as
// weightedMerge's, in another order: below 16 x 2^24, in 32 bits. (weightedMerge's tap-by-tap
// form, whose stride-2 rows gcc left scalar, was 43 instructions a parent and channel.) Channel 4
// (the last index) is 0 in this buffer and has no plane.
template <class Arith>
ChannelBuffer bartlettMergeBuffer(const ChannelBuffer& child, const Level& parent, const Arith&) {
  ChannelBuffer out(parent, child.zero);
  assert(child.zero == ChannelBuffer::Ray{});
  if (out.width == 0 || out.height == 0) return out;
  const int childMHi = child.m_lo + child.width - 1, childNHi = child.n_lo + child.height - 1;
  // Columns x0 .. x0 + 2 width: the children of parents m_lo .. m_hi, and three more for the last
  // vector's loads (four parents read nine columns); those inside the child buffer are in0 .. in1.
  const int x0 = 2 * parent.m_lo - 1, columns = 2 * out.width + 1 + 8;
  const int in0 = std::max(x0, child.m_lo), in1 = std::min(x0 + 2 * out.width, childMHi);
  std::vector<int32_t> col(size_t(columns), 0);
  const std::vector<int32_t> none(size_t(std::max(0, child.width)), 0);  // a child row outside the buffer
  for (int k = 0; k < ChannelBuffer::kPlanes; ++k) {
    const int32_t* src = child.plane(k);
    int32_t* dst = out.plane(k);
    for (int n = parent.n_lo; n <= parent.n_hi; ++n) {
      if (in0 <= in1) {
        const int32_t* r[3];
        for (int b = 0; b < 3; ++b) {
          const int y = 2 * n + b - 1;
          r[b] =
              (y >= child.n_lo && y <= childNHi ? src + child.index(child.m_lo, y) : none.data()) + (in0 - child.m_lo);
        }
        int32_t* c = col.data() + (in0 - x0);
        for (int j = 0; j <= in1 - in0; ++j) c[j] = r[0][j] + 2 * r[1][j] + r[2][j];
      }
      int32_t* parents = dst + out.index(parent.m_lo, n);
      const __m128i two = _mm_set1_epi32(1 << (num::kBartlettShift - 1));
      int i = 0;
      for (; i + 4 <= out.width; i += 4) {
        const int32_t* c = col.data() + 2 * i;  // parent m_lo + i's columns are c[0], c[1], c[2]
        const __m128 a = _mm_castsi128_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c)));
        const __m128 b = _mm_castsi128_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + 4)));
        const __m128 d = _mm_castsi128_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + 8)));
        const __m128i left = _mm_castps_si128(_mm_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0)));  // c[0], c[2], c[4], c[6]
        const __m128i centre =
            _mm_castps_si128(_mm_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1)));  // c[1], c[3], c[5], c[7]
        // c[2], c[4], c[6], c[8]: left moved on by one lane, with c[8] from d.
        const __m128i right = _mm_or_si128(_mm_srli_si128(left, 4), _mm_slli_si128(_mm_castps_si128(d), 12));
        const __m128i sum = _mm_add_epi32(_mm_add_epi32(left, right), _mm_add_epi32(centre, centre));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(parents + i),
                         _mm_srai_epi32(_mm_add_epi32(sum, two), num::kBartlettShift));
      }
      for (; i < out.width; ++i) {
        const int32_t* c = col.data() + 2 * i;
        parents[i] = int32_t(num::roundShift(c[0] + 2 * c[1] + c[2], num::kBartlettShift));
      }
    }
  }
  return out;
}

// The er-box ablation: parent ray (m, n) is the plain average of children (2m + a, 2n + b), a, b in
// {0, 1}. The weights are 4 of 16 each, so finishMerge's single rounding shift applies unchanged
// (roundShift(4 x, 4) == roundShift(x, 2)). The parents keep the ER lattice (no re-centring): the
// merged value belongs half a child spacing off its parent's line (docs/paper-reproduction.md).
template <class Buffer, class Arith>
Buffer boxMergeBuffer(const Buffer& child, const Level& parent, const Arith& A) {
  return weightedMerge(child, parent, A, 0, 1, [](int, int) { return 4; });
}

// §2.3, front to back: child rays between parents are their bilinear interpolation.
template <class Buffer, class Arith>
Buffer bilinearSplit(const Buffer& parent, const Level& child, const Arith& A) {
  Buffer out(child, parent.zero);
  for (int n = child.n_lo; n <= child.n_hi; ++n)
    for (int m = child.m_lo; m <= child.m_hi; ++m) {
      const int pm = int(num::floorDiv(m, 2)), pn = int(num::floorDiv(n, 2));
      const bool oddM = m - 2 * pm, oddN = n - 2 * pn;
      const auto p00 = parent.get(pm, pn);
      if (!oddM && !oddN)
        out.set(m, n, p00);
      else if (oddM && !oddN)
        out.set(m, n, A.mid2(p00, parent.get(pm + 1, pn)));
      else if (!oddM && oddN)
        out.set(m, n, A.mid2(p00, parent.get(pm, pn + 1)));
      else
        out.set(m, n, A.mid4(p00, parent.get(pm + 1, pn), parent.get(pm, pn + 1), parent.get(pm + 1, pn + 1)));
    }
  return out;
}

// The same split on the batched rows' channel buffer, plane by plane and row by row (through
// get() and set(), ray by ray with each parent's bounds tested, it was a tenth of the f2b frame
// with leaping). For child row n (parent row pn = floor(n / 2)) a row of parents is summed down
// the column first, p(pm, pn) alone for an even n, p(pm, pn) + p(pm, pn + 1) for an odd one, over
// every pm the row's children reach, zero where the parent is outside the buffer (get()'s empty
// ray); then child 2 pm is that sum and child 2 pm + 1 the sum of pm's and pm + 1's, each
// rounded by one shift: 0, 1 (mid2) or 2 (mid4) for 1, 2 or 4 parents. The same integers as
// FixedArith's mid2 and mid4, roundShift(a + b, 1) and roundShift(a + b + c + d, 2), in another
// order. Sums of four 24-bit codes fit 32 bits. Channel 4 (the last index) is 0 in every ray of
// this buffer and has no plane.
template <class Arith>
ChannelBuffer bilinearSplit(const ChannelBuffer& parent, const Level& child, const Arith&) {
  ChannelBuffer out(child, parent.zero);
  assert(parent.zero == ChannelBuffer::Ray{});
  if (out.width == 0 || out.height == 0) return out;
  const int childMHi = child.m_lo + out.width - 1;
  // Parents pm0 .. pm1 are the ones the row's children read: floor(m / 2) and, for an odd m, the next.
  const int pm0 = int(num::floorDiv(child.m_lo, 2)), pm1 = int(num::floorDiv(childMHi, 2)) + 1;
  const int parentMHi = parent.m_lo + parent.width - 1, parentNHi = parent.n_lo + parent.height - 1;
  // Of pm0 .. pm1, those inside the parent buffer (the others stay 0 in `sums`).
  const int in0 = std::max(pm0, parent.m_lo), in1 = std::min(pm1, parentMHi);
  std::vector<int32_t> sums(size_t(pm1 - pm0 + 1), 0);  // sums[pm - pm0]
  const int lo = in0 - pm0, hi = in1 - pm0;
  const int o0 = child.m_lo - 2 * pm0;  // child m is sums' entry (m - 2 pm0) / 2 (and the next for an odd m)
  for (int k = 0; k < ChannelBuffer::kPlanes; ++k) {
    const int32_t* src = parent.plane(k);
    int32_t* dst = out.plane(k);
    for (int n = child.n_lo; n < child.n_lo + out.height; ++n) {
      const int pn = int(num::floorDiv(n, 2));
      const bool oddN = n - 2 * pn;
      const bool row0 = pn >= parent.n_lo && pn <= parentNHi,
                 row1 = oddN && pn + 1 >= parent.n_lo && pn + 1 <= parentNHi;
      const int32_t* s = sums.data();
      if (lo <= hi) {
        int32_t* in = sums.data() + lo;                                    // parents in0 .. in1
        const int32_t* r0 = row0 ? src + parent.index(in0, pn) : nullptr;  // the same parents in row pn
        const int32_t* r1 = row1 ? src + parent.index(in0, pn + 1) : nullptr;
        if (r0 && r1) {
          for (int j = 0; j <= hi - lo; ++j) in[j] = r0[j] + r1[j];
        } else if (r0 || r1) {
          const int32_t* r = r0 ? r0 : r1;
          for (int j = 0; j <= hi - lo; ++j) in[j] = r[j];
        } else {
          for (int j = 0; j <= hi - lo; ++j) in[j] = 0;
        }
      }
      const int shift = oddN ? 1 : 0;  // 1 or 2 parents down the column
      const int32_t half = oddN ? 1 : 0, halfPair = oddN ? 2 : 1;
      int32_t* row = dst + out.index(child.m_lo, n);
      auto even = [&](int j) { return (s[j] + half) >> shift; };                      // child 2 (pm0 + j)
      auto odd = [&](int j) { return (s[j] + s[j + 1] + halfPair) >> (shift + 1); };  // child 2 (pm0 + j) + 1
      int i = 0, j = 0;
      if (o0 == 1) row[i++] = odd(j++);  // the row starts at an odd child
      // Eight children (four pairs) at a time, SSE2 (the baseline has it): interleaving the even
      // and odd children is what kept gcc from vectorising the loop below.
      const __m128i vhalf = _mm_set1_epi32(half), vhalfPair = _mm_set1_epi32(halfPair);
      const __m128i vshift = _mm_cvtsi32_si128(shift), vshiftPair = _mm_cvtsi32_si128(shift + 1);
      for (; i + 8 <= out.width; i += 8, j += 4) {
        const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + j));
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + j + 1));
        const __m128i e = _mm_sra_epi32(_mm_add_epi32(a, vhalf), vshift);
        const __m128i o = _mm_sra_epi32(_mm_add_epi32(_mm_add_epi32(a, b), vhalfPair), vshiftPair);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(row + i), _mm_unpacklo_epi32(e, o));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(row + i + 4), _mm_unpackhi_epi32(e, o));
      }
      for (; i < out.width; ++i) row[i] = (o0 + i) & 1 ? odd(j++) : even(j);
    }
  }
  return out;
}

// Fixed-point datapath arithmetic (docs/numerics.md).
struct FixedArith {
  using Ray = std::array<int64_t, num::kRayChannels>;
  // c: lit and premultiplied; lit: lit, not premultiplied, at colour precision (what the ray's
  // remaining transparency takes if this sample terminates it: complete()).
  struct Sample {
    num::Rgba<int64_t> c;
    int64_t alpha;
    int64_t index = 0;
    std::array<int64_t, 3> lit{};
  };

  const Frame& f;
  int wbits, wshift, nbits, vbits, pbits;
  bool frontToBack;
  int64_t mb, mc, ma, opaqueCode;
  // The per-sample divisions by the format maxima, as multiply-and-shift (num::Divisor: the same
  // integers; the 64-bit divisions were half the time of a shaded sample, docs/performance.md).
  num::Divisor byC, byCA, byA, byB;

  explicit FixedArith(const Frame& frame)
      : f(frame), wbits(frame.datapath.weight_bits), wshift(num::kPositionFracBits - wbits),
        nbits(frame.datapath.normal_bits), vbits(frame.datapath.voxel_bits), pbits(frame.datapath.preint_bits),
        frontToBack(isFrontToBack(frame.plan.method)), mb(num::unormMax(frame.datapath.buffer_bits)),
        mc(num::unormMax(frame.datapath.color_bits)), ma(num::unormMax(frame.datapath.alpha_bits)),
        opaqueCode(frame.early_termination > 0 ? std::llround(frame.early_termination * mb) : 0), byC(mc),
        byCA(mc * ma), byA(ma), byB(mb) {}

  Ray zero() const { return Ray{}; }

  // Bilinear interpolation in the slice (§2.4): along u in rows v and v+1, then along v.
  template <class Get>
  int64_t bilinear(Get get, int i00, int pitch, int64_t fu, int64_t fv) const {
    const int64_t r0 = num::lerpRound(get(i00), get(i00 + 1), fu, wbits);
    const int64_t r1 = num::lerpRound(get(i00 + pitch), get(i00 + pitch + 1), fu, wbits);
    return num::lerpRound(r0, r1, fv, wbits);
  }

  // Returns false when the sample is transparent: compositing it would change nothing but the
  // ray's last index (carry). `ray` is the ray before the sample: pre-integration reads the index
  // of its last sample.
  bool sample(const Slab& slab, const Level&, const SliceSetup& ss, int m, int n, const Ray& ray, Sample& out) const {
    const num::Position u = num::Position::ofRay(ss.origin_u, ss.step, m),
                        v = num::Position::ofRay(ss.origin_v, ss.step, n);
    const int i00 = slab.index(u.voxel(), v.voxel());
    const int64_t fu = u.weight(wbits), fv = v.weight(wbits);
    const int64_t density = bilinear([&](int i) { return slab.density(i); }, i00, slab.pitch, fu, fv);
    if (pbits > 0) return preintegratedSample(slab, i00, fu, fv, density, ray, out);
    const auto& rgba = f.classification.rgba[density];
    const int64_t a = rgba[num::kAlpha];
    if (a == 0) return false;
    light(rgba, shadeOf(slab, i00, fu, fv), out);
    return true;
  }
  // Lit, premultiplied at buffer precision (docs/numerics.md, section 6).
  void light(const std::array<uint16_t, 4>& rgba, const std::array<uint16_t, 2>& shade, Sample& out) const {
    const int64_t a = rgba[num::kAlpha];
    for (int k = 0; k < 3; ++k) {
      const int64_t lit = num::clampTo(num::scaleRound(rgba[k], shade[0], byC) + shade[1], 0, mc);
      out.c[k] = num::scaleRound(lit, a * mb, byCA);
      out.lit[k] = lit;
    }
    out.c[num::kAlpha] = num::scaleRound(a, mb, byA);
    out.alpha = a;
  }
  // The shading LUT entry (diffuse, specular) of the interpolated gradient.
  const std::array<uint16_t, 2>& shadeOf(const Slab& slab, int i00, int64_t fu, int64_t fv) const {
    int64_t g[3];
    for (int k = 0; k < 3; ++k) g[k] = bilinear([&](int i) { return slab.gradient(i, k); }, i00, slab.pitch, fu, fv);
    return f.shading.entries[num::shadingIndex(g[0], g[1], g[2], nbits)];
  }
  // The segment between the ray's last sample and this one (front nearer the eye): its entry is
  // lit and premultiplied as a sample's (docs/numerics.md, section 5.1).
  bool preintegratedSample(const Slab& slab, int i00, int64_t fu, int64_t fv, int64_t density, const Ray& ray,
                           Sample& out) const {
    out.index = num::preintIndex(density, vbits, pbits);
    const int64_t last = ray[num::kDensityChannel];
    const int64_t front = frontToBack ? last : out.index, back = frontToBack ? out.index : last;
    const auto& e = f.preintegrated.rgba[size_t(front) * size_t(f.preintegrated.size) + size_t(back)];
    if (e[num::kAlpha] == 0) return false;
    light(e, shadeOf(slab, i00, fu, fv), out);
    return true;
  }
  // A transparent sample still moves the ray's last index on.
  void carry(Ray& r, const Sample& s) const { r[num::kDensityChannel] = s.index; }
  // Back to front: ray = sample + (1 - alpha) ray.
  void over(Ray& r, const Sample& s) const {
    for (int k = 0; k < 4; ++k) r[k] = std::min(mb, s.c[k] + num::scaleRound(r[k], ma - s.alpha, byA));
    carry(r, s);
  }
  // Front to back: ray = ray + (1 - ray alpha) sample; the sample that makes the ray opaque
  // completes it (early ray termination).
  void under(Ray& r, const Sample& s) const {
    const int64_t transparency = mb - r[num::kAlpha];
    for (int k = 0; k < 4; ++k) r[k] = std::min(mb, r[k] + num::scaleRound(s.c[k], transparency, byB));
    if (opaque(r)) complete(r.data(), s.lit.data());
    carry(r, s);
  }
  // Early ray termination's completion (docs/numerics.md, section 7, "Early ray termination"): the light
  // the ray's later samples would have added through its remaining transparency is taken to be
  // the colour of the sample that made it opaque, and the ray becomes fully opaque. Dropping that
  // light instead darkened every terminated ray by up to (1 - threshold).
  template <class Channel>
  void complete(Channel* r, const int64_t* lit) const {
    const int64_t transparency = mb - int64_t(r[num::kAlpha]);
    for (int k = 0; k < 3; ++k)
      r[k] = Channel(std::min(mb, int64_t(r[k]) + num::scaleRound(lit[k], transparency, byC)));
    r[num::kAlpha] = Channel(mb);
  }
  bool opaque(const Ray& r) const { return opaqueAlpha(r[num::kAlpha]); }
  bool opaqueAlpha(int64_t alpha) const { return opaqueCode > 0 && alpha >= opaqueCode; }
  // Merges and splits treat the last index as one more channel (docs/numerics.md).
  void addWeighted(Ray& acc, const Ray& x, int w) const {
    for (int k = 0; k < num::kRayChannels; ++k) acc[k] += w * x[k];
  }
  Ray finishMerge(const Ray& sum) const { return finishWide(sum, num::kBartlettShift); }
  Ray finishWide(const Ray& sum, int shift) const {
    Ray r;
    for (int k = 0; k < num::kRayChannels; ++k) r[k] = num::roundShift(sum[k], shift);
    return r;
  }
  Ray mid2(const Ray& a, const Ray& b) const {
    Ray r;
    for (int k = 0; k < num::kRayChannels; ++k) r[k] = num::midpoint2(a[k], b[k]);
    return r;
  }
  Ray mid4(const Ray& a, const Ray& b, const Ray& c, const Ray& d) const {
    Ray r;
    for (int k = 0; k < num::kRayChannels; ++k) r[k] = num::midpoint4(a[k], b[k], c[k], d[k]);
    return r;
  }
};

// Bit l set where x[l] < code, for the 16 words from x (BatchedRows::kLanes) (SSE2: the baseline has it).
[[gnu::always_inline]] inline uint32_t belowMask(const int32_t* x, int32_t code) {
  const __m128i c = _mm_set1_epi32(code);
  uint32_t mask = 0;
  for (int q = 0; q < 4; ++q) {
    const __m128i below = _mm_cmplt_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(x + 4 * q)), c);
    mask |= uint32_t(_mm_movemask_ps(_mm_castsi128_ps(below))) << (4 * q);
  }
  return mask;
}

// Several rays at a time (issue 18, item 3): one row's samples in batches of kLanes, each step of
// FixedArith::sample and over / under as a loop over the batch's lanes that the compiler turns
// into vector instructions (gathers for the LUTs; the AVX2 build loads the slab's corners by
// transposes, interpolateAvx2), on rays kept by channel (ChannelBuffer). The same integers as the
// scalar path, which stays the readable definition; tests/host/golden/test_golden_batch.cpp holds them
// equal. (docs/performance.md, "The golden model several rays at a time", says what each step
// gave and what was tried and dropped.)
// Two changes of representation, each exact where eligible() allows it:
// * interpolation in 32-bit lanes: |(b - a) f| < 2^(voxel_bits + 1 + weight_bits) <= 2^30;
// * every scaleRound, floor((x num + floor(den / 2)) / den), in double precision: the dividend
//   N < 2^51 and N + 1/2 are exact doubles, and (N + 1/2) times the reciprocal of den, truncated,
//   is floor(N / den) (quotient()). The cube-map index's two divisions
//   (dividends below 2^27) share one reciprocal the same way.
// And two in single precision, where narrower widths make them exact too (floatQuotient(), for
// dividends below 2^22): the lighting's first division (floatLightExact: colour codes of at most
// 11 bits, the AVX2 build) and the cube-map index's two (floatIndexExact: voxel_bits + 1 +
// normal_bits <= 22).
struct BatchedRows {
  static constexpr int kLanes = 16;
  const FixedArith& A;
  double mb, mc, ma, mcma;
  double biasC, biasCA, biasA, biasB;  // floor(den / 2) + 1/2: scaleRound's rounding term and quotient()'s half
  double invB, invC, invA, invCA;      // 1 / mb, ... (quotient)
  bool avx2 = false;                   // take the rows through the AVX2 build (renderGolden decides)
  // Front to back with early termination: light() keeps each lane's lit colour, and composite()
  // completes the rays its samples made opaque (FixedArith::complete).
  bool completes = false;
  // The lighting's first division (by mc) in single precision, eight lanes a register, where
  // floatQuotient() is exact for it (floatLightExact): colour codes of at most 11 bits.
  bool floatLight = false;
  bool floatIndex = false;  // the cube-map index's divisions in single precision (floatIndexExact)
  float mcF, biasCF, invCF;
  // The LUTs as words of 16-bit entries: what a vector gather loads (there is no 16-bit gather).
  // A density's four entries are one 64-bit word, loaded once for the opacity (interpolate) and
  // kept for the lighting; a cube-map index's two one 32-bit word.
  std::vector<uint64_t> rgba;   // by density: red | green << 16 | blue << 32 | alpha << 48
  std::vector<uint32_t> shade;  // by cube-map index: diffuse | specular << 16
  // With space leaping: in each row of the leap table's blocks (along u; row r starts at block
  // r blocks.x, LeapTable::rowBase), the number of transparent blocks before each block, so that
  // a run of blocks is tested by two loads (batchedRowBody). Row r, block bu: r (blocks.x + 1) + bu.
  std::vector<int32_t> clearBefore;
  void setLeap(const LeapTable& t) {
    const int bx = t.blocks.x;
    const int64_t rows = bx > 0 ? t.blockCount() / bx : 0;
    clearBefore.assign(size_t(rows * (bx + 1)), 0);
    for (int64_t r = 0; r < rows; ++r)
      for (int bu = 0; bu < bx; ++bu)
        clearBefore[size_t(r * (bx + 1) + bu + 1)] =
            clearBefore[size_t(r * (bx + 1) + bu)] + (t.transparent[size_t(r * bx + bu)] != 0);
  }

  explicit BatchedRows(const FixedArith& arith)
      : A(arith), mb(double(arith.mb)), mc(double(arith.mc)), ma(double(arith.ma)), mcma(double(arith.mc * arith.ma)),
        biasC(double(arith.mc / 2) + 0.5), biasCA(double(arith.mc * arith.ma / 2) + 0.5),
        biasA(double(arith.ma / 2) + 0.5), biasB(double(arith.mb / 2) + 0.5), invB(1 / mb), invC(1 / mc), invA(1 / ma),
        invCA(1 / mcma), completes(arith.frontToBack && arith.opaqueCode > 0),
        floatLight(floatLightExact(arith.f.datapath)), floatIndex(floatIndexExact(arith.f.datapath)),
        mcF(float(arith.mc)), biasCF(float(arith.mc / 2) + 0.5f), invCF(1 / float(arith.mc)) {
    for (const auto& e : arith.f.classification.rgba) {
      rgba.push_back(uint64_t(pack(e[0], e[1])) | uint64_t(pack(e[2], e[3])) << 32);
    }
    for (const auto& e : arith.f.shading.entries) shade.push_back(pack(e[0], e[1]));
  }

  static uint32_t pack(uint16_t low, uint16_t high) { return uint32_t(low) | uint32_t(high) << 16; }
  static int32_t low(uint32_t x) { return int32_t(x & 0xffff); }
  static int32_t high(uint32_t x) { return int32_t(x >> 16); }

  // The widths for which both representations above are exact (post-classification only).
  static bool eligible(const num::Datapath& dp) {
    return dp.preint_bits == 0 && dp.voxel_bits + 1 + dp.weight_bits <= 30 &&
           dp.color_bits + dp.alpha_bits + dp.buffer_bits <= 51 && 2 * dp.buffer_bits <= 51;
  }

  [[gnu::always_inline]] static int32_t lerp(int32_t a, int32_t b, int32_t f, int w) {
    return a + (((b - a) * f + ((int32_t{1} << w) >> 1)) >> w);
  }
  // floor(N / den) for an integer 0 <= N < 2^51, given x = N + 1/2 (exact) and inv = 1 / den
  // rounded; every quotient here is below 2^25. N / den is q + j / den with 0 <= j < den, so
  // x / den lies at least 1 / (2 den) from every integer, and the two roundings (of 1 / den and of
  // the product) move it by at most (x / den) 2^-52 (1 + 2^-54) < 1 / (2 den), as x <= 2^51 - 1/2. So the
  // product truncates to q: one multiply and a conversion (an earlier form corrected the product
  // by the exact remainder, two compares and three adds more a quotient).
  [[gnu::always_inline]] static double quotient(double x, double inv) { return double(int32_t(x * inv)); }
  // The same in single precision (24-bit significand, unit roundoff 2^-24): floor(N / den) for an
  // integer 0 <= N < 2^22, given x = N + 1/2 (exact: below 2^22, a float's ulp is at most 1/4) and
  // inv = 1 / den rounded to float. As above, x / den lies at least 1 / (2 den) from every
  // integer, and the two roundings move it by at most (x / den) 2^-23 (1 + 2^-25), which is below
  // 1 / (2 den) when x (1 + 2^-25) < 2^22, true for x <= 2^22 - 1/2. So the product truncates to
  // q. docs/performance.md (2026-12-21, tenth session) gives the argument;
  // GoldenBatch.FloatQuotientIsTheIntegerQuotientBelow2To22 checks it and that it fails above.
  [[gnu::always_inline]] static float floatQuotient(float x, float inv) { return float(int32_t(x * inv)); }
  // The lighting's first division, scaleRound(c, diffuse, mc) = floor((c diffuse + floor(mc / 2)) / mc)
  // with c, diffuse <= mc (colour codes and the shading LUT's factors): the dividend is at most
  // mc^2 + mc / 2, below 2^22 for mc <= 2047, colour codes of at most 11 bits. The operands
  // (codes below 2^11), their product and sum (below 2^22, plus a half) are exact floats, and
  // the specular term added after (below 2^12) too.
  static bool floatLightExact(const num::Datapath& dp) { return dp.color_bits <= 11; }
  // The cube-map index's divisions, floor(((g + m) (2^n - 1) + m) / (2 m)) with |g| <= m (the
  // largest magnitude of the interpolated gradient, m <= 2^v - 1: a difference of two voxels,
  // and bilinear interpolation stays within its corners): the dividend is below
  // 2^(v + 1) (2^n - 1) + 2^v <= 2^(v + 1 + n), so below 2^22 when v + 1 + n <= 22; the operands,
  // the product and the sum (plus a half) are exact floats, and 1 / (2 m) is the float reciprocal.
  static bool floatIndexExact(const num::Datapath& dp) { return dp.voxel_bits + 1 + dp.normal_bits <= 22; }

  // The samples of one batch, lane by lane (struct of arrays).
  struct Batch {
    // Not zeroed (two batches a row, 1.6 % of the dense frame): every stage writes all kLanes
    // lanes of what it produces, from lanes its input wrote or padded.
    int count = 0;
    int32_t m[kLanes], i00[kLanes], fu[kLanes];
    int32_t density[kLanes], alpha[kLanes];
    int32_t g0[kLanes], g1[kLanes], g2[kLanes];
    int32_t blue[kLanes], shade[kLanes];
    uint32_t redGreen[kLanes];  // the density's red | green << 16 (BatchedRows::rgba)
    double c[4][kLanes];
    int32_t lit[3][kLanes];  // with completes: the lit colour, not premultiplied (FixedArith::Sample::lit)
    // The lanes past `count` repeat lane 0's inputs: the fixed-length loops then read only valid
    // addresses, and nothing writes those lanes' results back. Those of interpolation (which
    // writes every lane of the rest), or those of shading and compositing, for a compacted batch.
    void padInputs() {
      if (count == kLanes) return;
      pad(m), pad(i00), pad(fu);
    }
    void padShading() {
      if (count == kLanes) return;
      pad(m), pad(alpha), pad(blue), pad(redGreen), pad(g0), pad(g1), pad(g2);
    }
    // One array's lanes from `count` on set to lane 0's, as a select in each half of eight lanes
    // (gcc's vector types: a loop from count was 19 M instructions of the head's f2b frame).
    template <class T>
    [[gnu::always_inline]] void pad(T* x) const {
      static_assert(sizeof(T) == 4 && kLanes == 16);
      using Half = int32_t __attribute__((vector_size(32)));
      const Half lane = {0, 1, 2, 3, 4, 5, 6, 7};
      int32_t first;
      std::memcpy(&first, x, 4);
      Half lo, hi;
      std::memcpy(&lo, x, sizeof lo);
      std::memcpy(&hi, x + 8, sizeof hi);
      lo = lane < count ? lo : Half{} + first;
      hi = lane + 8 < count ? hi : Half{} + first;
      std::memcpy(x, &lo, sizeof lo);
      std::memcpy(x + 8, &hi, sizeof hi);
    }
  };

  // Density and gradient (bilinear, FixedArith::bilinear in 32-bit lanes), and the density's
  // classification entry (opacity, and the colour for light()). The gradient is interpolated
  // for every sample, visible or not: it comes with the density's loads (Slab::cell), and a
  // batch is compacted after it.
  // Returns whether every lane is visible (the padded lanes repeat lane 0).
  template <bool kAvx2>
  [[gnu::always_inline]] bool interpolate(const Slab& slab, Batch& b, int32_t fv) const {
    if constexpr (kAvx2) {
      interpolateAvx2(slab, b, fv, 0);
      interpolateAvx2(slab, b, fv, 8);
    } else {
      interpolateComponent(slab, b, 0, fv, b.density);
      interpolateComponent(slab, b, 1, fv, b.g0);
      interpolateComponent(slab, b, 2, fv, b.g1);
      interpolateComponent(slab, b, 3, fv, b.g2);
    }
    const uint64_t* lut = rgba.data();
    for (int l = 0; l < kLanes; ++l) {
      const uint64_t e = lut[b.density[l]];
      b.redGreen[l] = uint32_t(e);
      b.blue[l] = low(uint32_t(e >> 32)), b.alpha[l] = high(uint32_t(e >> 32));
    }
    return noneZero(b.alpha);
  }
  // Whether no lane of x is 0, with gcc's vector types: as a loop over lanes (a count or an or of
  // the lanes' tests) gcc unrolled it into scalars, 40 instructions a batch.
  [[gnu::always_inline]] static bool noneZero(const int32_t* x) {
    // Two halves of eight lanes: an AVX2 register each (gcc compares a 16-lane vector lane by lane).
    using Half = int32_t __attribute__((vector_size(2 * kLanes)));
    Half lo, hi;
    std::memcpy(&lo, x, sizeof lo);
    std::memcpy(&hi, x + kLanes / 2, sizeof hi);
    const Half any = (lo == 0) | (hi == 0);  // -1 where x is 0
    uint64_t words[sizeof any / 8];
    std::memcpy(words, &any, sizeof any);
    uint64_t all = 0;
    for (uint64_t w : words) all |= w;
    return all == 0;
  }
  // One component of the slab's cells (0 density, 1..3 gradient), lane by lane.
  [[gnu::always_inline]] void interpolateComponent(const Slab& slab, const Batch& b, int k, int32_t fv,
                                                   int32_t* out) const {
    const int32_t* g = &slab.cell[0][0] + k;
    const int p = 4 * slab.pitch;
    for (int l = 0; l < kLanes; ++l) {
      const int i = 4 * b.i00[l];
      const int32_t r0 = lerp(g[i], g[i + 4], b.fu[l], A.wbits), r1 = lerp(g[i + p], g[i + p + 4], b.fu[l], A.wbits);
      out[l] = lerp(r0, r1, fv, A.wbits);
    }
  }
  // Eight lanes from `first`, all four components: each lane's cells i00 and i00 + 1 are 32
  // contiguous bytes per row of the footprint (Slab::cell), loaded as two 16-byte halves.
  // (Not always_inline: the functions between batchedRowAvx2 and here are built for the baseline
  // too, and gcc will not force an AVX2 body into them; batchedRowAvx2's flatten inlines it.)
  [[gnu::target("avx2")]] void interpolateAvx2(const Slab& slab, Batch& b, int32_t fv, int first) const {
    const int32_t* cells = &slab.cell[0][0];
    const __m256i fu = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b.fu + first));
    const __m256i half = _mm256_set1_epi32((int32_t{1} << A.wbits) >> 1);
    const __m128i w = _mm_cvtsi32_si128(A.wbits);
    const __m256i fvv = _mm256_set1_epi32(fv);
    // Lanes j and j + 4 together: one register holds cell i00's four components for lane j in
    // its low half and for lane j + 4 in its high half, another those of cell i00 + 1, so the
    // lerp along u needs no transpose; the four results are transposed once, within halves.
    __m256i sample[4];  // lanes j | j + 4: density, gradient u, v, s
    for (int j = 0; j < 4; ++j) {
      const __m256i f = _mm256_permutevar8x32_epi32(fu, _mm256_setr_epi32(j, j, j, j, j + 4, j + 4, j + 4, j + 4));
      __m256i along[2];
      for (int r = 0; r < 2; ++r) {
        const int32_t* p = cells + 4 * (b.i00[first + j] + r * slab.pitch);
        const int32_t* q = cells + 4 * (b.i00[first + j + 4] + r * slab.pitch);
        const __m256i c0 = load2x128(p, q), c1 = load2x128(p + 4, q + 4);  // cells i00 and i00 + 1
        along[r] = lerp8(c0, c1, f, half, w);
      }
      sample[j] = lerp8(along[0], along[1], fvv, half, w);
    }
    // 4 x 4 transpose in each half: component k of lanes 0..3 | 4..7.
    const __m256i t0 = _mm256_unpacklo_epi32(sample[0], sample[1]), t1 = _mm256_unpackhi_epi32(sample[0], sample[1]);
    const __m256i t2 = _mm256_unpacklo_epi32(sample[2], sample[3]), t3 = _mm256_unpackhi_epi32(sample[2], sample[3]);
    int32_t* out[4] = {b.density, b.g0, b.g1, b.g2};
    const __m256i comp[4] = {_mm256_unpacklo_epi64(t0, t2), _mm256_unpackhi_epi64(t0, t2),
                             _mm256_unpacklo_epi64(t1, t3), _mm256_unpackhi_epi64(t1, t3)};
    for (int k = 0; k < 4; ++k) _mm256_storeu_si256(reinterpret_cast<__m256i*>(out[k] + first), comp[k]);
  }
  // Four words from p in the low half, four from q in the high half.
  [[gnu::target("avx2"), gnu::always_inline]] static __m256i load2x128(const int32_t* p, const int32_t* q) {
    return _mm256_inserti128_si256(_mm256_castsi128_si256(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))),
                                   _mm_loadu_si128(reinterpret_cast<const __m128i*>(q)), 1);
  }
  // lerp() on eight lanes: a + ((c - a) f + half) >> w.
  [[gnu::target("avx2"), gnu::always_inline]] static __m256i lerp8(__m256i a, __m256i c, __m256i f, __m256i half,
                                                                   __m128i w) {
    return _mm256_add_epi32(a,
                            _mm256_sra_epi32(_mm256_add_epi32(_mm256_mullo_epi32(_mm256_sub_epi32(c, a), f), half), w));
  }
  // The shading LUT's cube-map index of the gradient (num::shadingIndex, as selects).
  // Real: double, or float where floatIndexExact (the dividends below 2^22: floatQuotient).
  template <class Real>
  [[gnu::always_inline]] void shadingIndices(Batch& b) const {
    const int32_t cells = int32_t{1} << A.nbits;
    const Real steps = Real(cells - 1);
    for (int l = 0; l < kLanes; ++l) {
      const int32_t g0 = b.g0[l], g1 = b.g1[l], g2 = b.g2[l];
      const int32_t m0 = g0 < 0 ? -g0 : g0, m1 = g1 < 0 ? -g1 : g1, m2 = g2 < 0 ? -g2 : g2;
      const bool y = m1 > m0;  // axis 1 beats axis 0
      const int32_t best = y ? m1 : m0;
      const bool z = m2 > best;  // axis 2 beats both
      const int32_t m = z ? m2 : best, axis = z ? 2 : (y ? 1 : 0);
      const int32_t major = z ? g2 : (y ? g1 : g0);
      const int32_t a = z ? g0 : (y ? g2 : g1), c = z ? g1 : (y ? g0 : g2);  // g[(axis + 1) % 3], g[(axis + 2) % 3]
      const Real twoM = Real(m == 0 ? 1 : 2 * m);
      const Real inv = 1 / twoM;  // one division for both quotients
      const Real half = Real(m) + Real(0.5);
      const int32_t ia = int32_t((Real(a + m) * steps + half) * inv);
      const int32_t ib = int32_t((Real(c + m) * steps + half) * inv);
      const int32_t face = 2 * axis + (major < 0 ? 1 : 0);
      const int32_t index = 1 + (face * cells + ia) * cells + ib;
      b.shade[l] = m == 0 ? 0 : index;
    }
  }
  // FixedArith::light: lit, premultiplied colour at buffer precision.
  template <bool kAvx2>
  [[gnu::always_inline]] void light(Batch& b) const {
    if constexpr (kAvx2) {
      if (floatLight) return lightFloatAvx2(b);
    }
    const uint32_t* sh = shade.data();
    for (int l = 0; l < kLanes; ++l) {
      const uint32_t redGreen = b.redGreen[l], factors = sh[b.shade[l]];
      const double a = b.alpha[l], diffuse = low(factors), specular = high(factors), amb = a * mb;
      const double litR = std::min(mc, quotient(double(low(redGreen)) * diffuse + biasC, invC) + specular);
      const double litG = std::min(mc, quotient(double(high(redGreen)) * diffuse + biasC, invC) + specular);
      const double litB = std::min(mc, quotient(double(b.blue[l]) * diffuse + biasC, invC) + specular);
      if (completes) b.lit[0][l] = int32_t(litR), b.lit[1][l] = int32_t(litG), b.lit[2][l] = int32_t(litB);
      b.c[0][l] = quotient(litR * amb + biasCA, invCA);
      b.c[1][l] = quotient(litG * amb + biasCA, invCA);
      b.c[2][l] = quotient(litB * amb + biasCA, invCA);
      b.c[num::kAlpha][l] = quotient(amb + biasA, invA);
    }
  }
  // FixedArith::over and under on the visible lanes' rays, in place in the channel buffer
  // (`ch[k]`: channel k of the row, from ray m_lo), with the exact quotient (over: r (ma - a) <
  // 2^40; under: c (mb - r_a) < 2^48). A full batch of neighbouring rays, the dense case, loads
  // and stores each channel as one vector; any other batch gathers its lanes' rays and writes
  // back the lanes it holds. The last index (channel 4) stays 0: post-classification (eligible).
  template <bool kAvx2>
  [[gnu::always_inline]] void composite(const Batch& b, int32_t* const* ch, int m_lo, bool frontToBack) const {
    const uint32_t opaque = compositeLanes<kAvx2>(b, ch, m_lo, frontToBack) & ((1u << b.count) - 1);
    if (completes && opaque != 0) completeOpaque(b, ch, m_lo, opaque);
  }
  // Every ray of a batch was below the termination threshold (the rows do not sample a
  // terminated ray), so a lane whose ray is opaque now (bit l of `opaque`, which compositing
  // found) was made opaque by its sample.
  void completeOpaque(const Batch& b, int32_t* const* ch, int m_lo, uint32_t opaque) const {
    for (; opaque != 0; opaque &= opaque - 1) {
      const int l = std::countr_zero(opaque), i = b.m[l] - m_lo;
      int32_t ray[4];
      for (int k = 0; k < 4; ++k) ray[k] = ch[k][i];
      const int64_t lit[3] = {b.lit[0][l], b.lit[1][l], b.lit[2][l]};
      A.complete(ray, lit);
      for (int k = 0; k < 4; ++k) ch[k][i] = ray[k];
    }
  }
  // Returns, front to back, bit l set where lane l's ray is now at or above the termination
  // threshold (lanes past count included: composite() masks them).
  template <bool kAvx2>
  [[gnu::always_inline]] uint32_t compositeLanes(const Batch& b, int32_t* const* ch, int m_lo, bool frontToBack) const {
    double r[4][kLanes];
    const bool neighbours = b.count == kLanes && b.m[kLanes - 1] - b.m[0] == kLanes - 1;  // m increases along the batch
    const int first = b.m[0] - m_lo;
    if constexpr (kAvx2) {
      if (neighbours) return compositeNeighboursAvx2(b, ch, first, frontToBack);
      return compositeGatheredAvx2(b, ch, m_lo, frontToBack);
    }
    if (neighbours) {
      for (int k = 0; k < 4; ++k)
        for (int l = 0; l < kLanes; ++l) r[k][l] = double(ch[k][first + l]);
    } else {
      for (int k = 0; k < 4; ++k)  // padded lanes read lane 0's ray and are not written
        for (int l = 0; l < kLanes; ++l) r[k][l] = double(ch[k][b.m[l] - m_lo]);
    }
    uint32_t opaque = 0;
    if (frontToBack) {
      for (int l = 0; l < kLanes; ++l) {
        const double transparency = mb - r[num::kAlpha][l];
        for (int k = 0; k < 4; ++k) r[k][l] = std::min(mb, r[k][l] + quotient(b.c[k][l] * transparency + biasB, invB));
        opaque |= uint32_t(A.opaqueAlpha(int64_t(r[num::kAlpha][l]))) << l;
      }
    } else {
      for (int l = 0; l < kLanes; ++l) {
        const double keep = ma - b.alpha[l];
        for (int k = 0; k < 4; ++k) r[k][l] = std::min(mb, b.c[k][l] + quotient(r[k][l] * keep + biasA, invA));
      }
    }
    if (neighbours) {
      for (int k = 0; k < 4; ++k)
        for (int l = 0; l < kLanes; ++l) ch[k][first + l] = int32_t(r[k][l]);
    } else {
      for (int l = 0; l < b.count; ++l)
        for (int k = 0; k < 4; ++k) ch[k][b.m[l] - m_lo] = int32_t(r[k][l]);
    }
    return opaque;
  }
  // light() in the AVX2 build where floatLight: eight lanes at a time, the first division (by mc)
  // in single precision (floatQuotient, exact there), the second (by mc ma, dividends up to 2^44)
  // and the opacity's in double precision, four lanes a register, as light() does them.
  [[gnu::target("avx2,fma")]] void lightFloatAvx2(Batch& b) const {
    const uint32_t* sh = shade.data();
    const __m256i low16 = _mm256_set1_epi32(0xffff);
    const __m256 vmc = _mm256_set1_ps(mcF), vbiasC = _mm256_set1_ps(biasCF), vinvC = _mm256_set1_ps(invCF);
    const __m256d vmb = _mm256_set1_pd(mb), vbiasCA = _mm256_set1_pd(biasCA), vinvCA = _mm256_set1_pd(invCA);
    const __m256d vbiasA = _mm256_set1_pd(biasA), vinvA = _mm256_set1_pd(invA);
    for (int g = 0; g < kLanes; g += 8) {
      const int32_t* i = b.shade + g;
      const __m256i factors =
          _mm256_setr_epi32(int32_t(sh[i[0]]), int32_t(sh[i[1]]), int32_t(sh[i[2]]), int32_t(sh[i[3]]),
                            int32_t(sh[i[4]]), int32_t(sh[i[5]]), int32_t(sh[i[6]]), int32_t(sh[i[7]]));
      const __m256i rg = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b.redGreen + g));
      const __m256 diffuse = _mm256_cvtepi32_ps(_mm256_and_si256(factors, low16));
      const __m256 specular = _mm256_cvtepi32_ps(_mm256_srli_epi32(factors, 16));
      const __m256i colour[3] = {_mm256_and_si256(rg, low16), _mm256_srli_epi32(rg, 16),
                                 _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b.blue + g))};
      __m256 lit[3];
      for (int k = 0; k < 3; ++k) {
        const __m256 q =
            _mm256_round_ps(_mm256_mul_ps(_mm256_fmadd_ps(_mm256_cvtepi32_ps(colour[k]), diffuse, vbiasC), vinvC),
                            _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC);
        lit[k] = _mm256_min_ps(vmc, _mm256_add_ps(q, specular));
        if (completes) _mm256_storeu_si256(reinterpret_cast<__m256i*>(b.lit[k] + g), _mm256_cvttps_epi32(lit[k]));
      }
      const __m256i alpha = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b.alpha + g));
      for (int h = 0; h < 2; ++h) {
        const __m256d amb = _mm256_mul_pd(
            _mm256_cvtepi32_pd(h ? _mm256_extracti128_si256(alpha, 1) : _mm256_castsi256_si128(alpha)), vmb);
        for (int k = 0; k < 3; ++k) {
          const __m256d l = _mm256_cvtps_pd(h ? _mm256_extractf128_ps(lit[k], 1) : _mm256_castps256_ps128(lit[k]));
          _mm256_storeu_pd(b.c[k] + g + 4 * h, truncate(_mm256_mul_pd(_mm256_fmadd_pd(l, amb, vbiasCA), vinvCA)));
        }
        _mm256_storeu_pd(b.c[3] + g + 4 * h, truncate(_mm256_mul_pd(_mm256_add_pd(amb, vbiasA), vinvA)));
      }
    }
  }
  // composite() on a full batch of neighbouring rays in the AVX2 build: four lanes at a time, all
  // four channels of a lane group in registers from the load to the store (the loop over all 16
  // lanes and 4 channels at once kept 16 registers of rays and spilled them). The same operations
  // on the same exact doubles: every product and sum below 2^51 is an integer or half-integer, so
  // a fused multiply-add rounds as the multiply and add do (not at all), and the truncation is
  // quotient()'s.
  [[gnu::target("avx2,fma")]] uint32_t compositeNeighboursAvx2(const Batch& b, int32_t* const* ch, int first,
                                                               bool frontToBack) const {
    return compositeLanesAvx2<true>(b, ch, first, frontToBack);
  }
  // The same for any other batch (rays gathered by m, as after leaping, termination or a
  // compaction): each lane group's rays gathered into a register and its real lanes (below
  // count; the padded ones repeat lane 0) written back one by one. `first` is -m_lo here.
  [[gnu::target("avx2,fma")]] uint32_t compositeGatheredAvx2(const Batch& b, int32_t* const* ch, int m_lo,
                                                             bool frontToBack) const {
    return compositeLanesAvx2<false>(b, ch, -m_lo, frontToBack);
  }
  template <bool kNeighbours>
  [[gnu::target("avx2,fma"), gnu::always_inline]] uint32_t compositeLanesAvx2(const Batch& b, int32_t* const* ch,
                                                                              int first, bool frontToBack) const {
    const __m256d vmb = _mm256_set1_pd(mb);
    const int lanes = kNeighbours ? kLanes : b.count;
    auto load = [&](int k, int g) {
      if constexpr (kNeighbours) {
        return _mm_loadu_si128(reinterpret_cast<const __m128i*>(ch[k] + first + g));
      } else {
        const int32_t* c = ch[k] + first;
        return _mm_setr_epi32(c[b.m[g]], c[b.m[g + 1]], c[b.m[g + 2]], c[b.m[g + 3]]);
      }
    };
    auto store = [&](int k, int g, __m128i x) {
      if constexpr (kNeighbours) {
        _mm_storeu_si128(reinterpret_cast<__m128i*>(ch[k] + first + g), x);
      } else {
        alignas(16) int32_t w[4];
        _mm_store_si128(reinterpret_cast<__m128i*>(w), x);
        int32_t* c = ch[k] + first;
        for (int j = 0; j < 4 && g + j < lanes; ++j) c[b.m[g + j]] = w[j];
      }
    };
    uint32_t opaque = 0;
    if (frontToBack) {
      const __m256d bias = _mm256_set1_pd(biasB), inv = _mm256_set1_pd(invB);
      const __m128i belowCode = _mm_set1_epi32(int32_t(A.opaqueCode) - 1);  // x >= opaqueCode: x > this
      for (int g = 0; g < lanes; g += 4) {
        const __m256d transparency = _mm256_sub_pd(vmb, _mm256_cvtepi32_pd(load(num::kAlpha, g)));
        for (int k = 0; k < 4; ++k) {
          const __m256d r = _mm256_cvtepi32_pd(load(k, g));
          const __m256d q =
              truncate(_mm256_mul_pd(_mm256_fmadd_pd(_mm256_loadu_pd(b.c[k] + g), transparency, bias), inv));
          const __m128i x = _mm256_cvttpd_epi32(_mm256_min_pd(vmb, _mm256_add_pd(r, q)));
          store(k, g, x);
          if (k == num::kAlpha)
            opaque |= uint32_t(_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(x, belowCode)))) << g;
        }
      }
    } else {
      const __m256d vma = _mm256_set1_pd(ma), bias = _mm256_set1_pd(biasA), inv = _mm256_set1_pd(invA);
      for (int g = 0; g < lanes; g += 4) {
        const __m256d keep =
            _mm256_sub_pd(vma, _mm256_cvtepi32_pd(_mm_loadu_si128(reinterpret_cast<const __m128i*>(b.alpha + g))));
        for (int k = 0; k < 4; ++k) {
          const __m256d r = _mm256_cvtepi32_pd(load(k, g));
          const __m256d q = truncate(_mm256_mul_pd(_mm256_fmadd_pd(r, keep, bias), inv));
          store(k, g, _mm256_cvttpd_epi32(_mm256_min_pd(vmb, _mm256_add_pd(_mm256_loadu_pd(b.c[k] + g), q))));
        }
      }
    }
    return opaque;
  }
  [[gnu::target("avx2"), gnu::always_inline]] static __m256d truncate(__m256d x) {
    return _mm256_round_pd(x, _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC);
  }
};

// Bit l set where x[l] == 0, for the kLanes words from x (SSE2).
[[gnu::always_inline]] inline uint32_t zeroMask(const int32_t* x) {
  static_assert(BatchedRows::kLanes == 16);
  uint32_t mask = 0;
  for (int q = 0; q < 4; ++q) {
    const __m128i zero =
        _mm_cmpeq_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(x + 4 * q)), _mm_setzero_si128());
    mask |= uint32_t(_mm_movemask_ps(_mm_castsi128_ps(zero))) << (4 * q);
  }
  return mask;
}

// The batch's samples: density and opacity for all, then shading and compositing for the
// visible ones, compacted unless all are (a transparent sample leaves its ray as it is).
template <bool kAvx2>
[[gnu::always_inline]] inline void shadeAndComposite(const BatchedRows& B, BatchedRows::Batch& b, int32_t* const* ch,
                                                     int m_lo, bool frontToBack) {
  if (B.floatIndex)
    B.shadingIndices<float>(b);
  else
    B.shadingIndices<double>(b);
  B.light<kAvx2>(b);
  B.composite<kAvx2>(b, ch, m_lo, frontToBack);
}

template <bool kAvx2>
[[gnu::always_inline]] inline void runBatch(const BatchedRows& B, const Slab& slab, BatchedRows::Batch& all,
                                            BatchedRows::Batch& visible, int32_t fv, int32_t* const* ch, int m_lo,
                                            bool frontToBack) {
  if (all.count == 0) return;
  all.padInputs();
  if (B.interpolate<kAvx2>(slab, all, fv)) {  // every lane visible: shaded as it is, no compaction
    shadeAndComposite<kAvx2>(B, all, ch, m_lo, frontToBack);
    all.count = 0;
    return;
  }
  // The visible lanes, by the bits of their nonzero opacity (what shading and compositing read).
  visible.count = 0;
  for (uint32_t v = ~zeroMask(all.alpha) & ((1u << all.count) - 1); v != 0; v &= v - 1) {
    const int l = std::countr_zero(v), k = visible.count++;
    visible.m[k] = all.m[l], visible.alpha[k] = all.alpha[l], visible.blue[k] = all.blue[l];
    visible.redGreen[k] = all.redGreen[l];
    visible.g0[k] = all.g0[l], visible.g1[k] = all.g1[l], visible.g2[k] = all.g2[l];
  }
  all.count = 0;
  if (visible.count == 0) return;
  visible.padShading();
  shadeAndComposite<kAvx2>(B, visible, ch, m_lo, frontToBack);
}

// runBatch, the slab rows of the batch's row filled first if they are not yet (`filled`: the row
// has run a batch). (A lambda here kept gcc from inlining the rows into their AVX2 build.)
template <bool kAvx2>
[[gnu::always_inline]] inline void runFilled(const BatchedRows& B, Slab& slab, BatchedRows::Batch& all,
                                             BatchedRows::Batch& visible, int32_t fv, int32_t* const* ch, int m_lo,
                                             bool frontToBack, bool& filled, int iv) {
  if (all.count == 0) return;
  if (!filled) {
    slab.fillRows(iv);
    filled = true;
  }
  runBatch<kAvx2>(B, slab, all, visible, fv, ch, m_lo, frontToBack);
}

// Positions of rays m .. m + kLanes - 1 of a row (FixedArith::sample's u, iu and fu) in 32-bit
// lanes: ray l's u is u0 + l step = (iu0 << 16) + t with t = f0 + l step, f0 = u0's fraction, so
// its integer part is iu0 + (t >> 16) and its fraction t's low 16 bits; t fits 32 bits when
// 0 <= step < kMaxLaneStep (the rows check).
constexpr int64_t kMaxLaneStep = (int64_t{1} << 31) / BatchedRows::kLanes - num::kPositionOne;

// Written with gcc's vector types: as a loop over lanes, gcc unrolled it into scalars before it
// could vectorise it (the lanes' i00 are read one by one next), 9 instructions a sample.
[[gnu::always_inline]] inline void neighbourPositions(BatchedRows::Batch& b, int rowIndex, int64_t u0, int32_t step,
                                                      int m, int wshift) {
  using Lanes = int32_t __attribute__((vector_size(32)));  // eight lanes, one AVX2 register
  constexpr int H = 8;
  static_assert(BatchedRows::kLanes == 2 * H);
  const num::Position p0{u0};
  const int32_t iu0 = p0.voxel(), f0 = int32_t(p0.fraction());
  for (int half = 0; half < 2; ++half) {
    const Lanes lane = Lanes{0, 1, 2, 3, 4, 5, 6, 7} + half * H;
    const Lanes t = f0 + lane * step;
    const Lanes rays = m + lane;
    // num::Position's voxel() and weight() on t, in 32-bit lanes.
    const Lanes i00 = (rowIndex + iu0) + (t >> num::kPositionFracBits);  // slab.index(iu, iv) = slab.index(0, iv) + iu
    const Lanes fu = (t & int32_t(num::kPositionOne - 1)) >> wshift;
    std::memcpy(b.m + half * H, &rays, sizeof rays);
    std::memcpy(b.i00 + half * H, &i00, sizeof i00);
    std::memcpy(b.fu + half * H, &fu, sizeof fu);
  }
  b.count = BatchedRows::kLanes;
}

// One row of batched samples (batchedRowBody): the state its three parts share.
template <bool kAvx2>
struct BatchedRow {
  using Batch = BatchedRows::Batch;
  static constexpr int K = BatchedRows::kLanes;
  const BatchedRows& B;
  const FixedArith& A;
  Slab& slab;
  const SliceSetup& ss;
  const bool frontToBack, terminates;
  const LeapTable* const leap;
  const int iv;
  const int32_t fv;
  const int rowIndex;             // slab.index(0, iv)
  const int64_t leapRow;          // LeapTable::rowBase of the row
  const int32_t* const clearRun;  // the row's transparent blocks before each block (BatchedRows::clearBefore)
  int32_t* const ch[4];
  SampleCount count;
  Batch all, visible;
  bool filled = false;  // the slab rows this row reads (Slab::fillRows), before its first batch

  [[gnu::always_inline]] BatchedRow(const BatchedRows& rows, Slab& s, const SliceSetup& setup, ChannelBuffer& buf,
                                    int n, bool f2b, const LeapTable* table, num::Position v)
      : B(rows), A(rows.A), slab(s), ss(setup), frontToBack(f2b), terminates(f2b && rows.A.opaqueCode > 0), leap(table),
        iv(v.voxel()), fv(int32_t(v.weight(rows.A.wbits))), rowIndex(s.index(0, iv)),
        leapRow(table ? table->rowBase(iv, setup.slice) : 0),
        clearRun(table ? rows.clearBefore.data() + leapRow / table->blocks.x * (table->blocks.x + 1) : nullptr),
        ch{buf.row(0, setup.m_lo, n), buf.row(1, setup.m_lo, n), buf.row(2, setup.m_lo, n), buf.row(3, setup.m_lo, n)} {
  }

  [[gnu::always_inline]] void run(Batch& b) {
    runFilled<kAvx2>(B, slab, b, visible, fv, ch, ss.m_lo, frontToBack, filled, iv);
  }

  // Every ray of the row takes its sample: whole batches of neighbouring rays, their positions
  // computed in lanes. Returns the first ray left for rest() (fewer than kLanes).
  [[gnu::always_inline]] int dense(int m) {
    if (m + K - 1 <= ss.m_hi) {
      slab.fillRows(iv);
      filled = true;
    }
    for (; m + K - 1 <= ss.m_hi; m += K) {
      neighbourPositions(all, rowIndex, ss.origin_u + int64_t(m) * ss.step, int32_t(ss.step), m, A.wshift);
      count.taken += K;
      runBatch<kAvx2>(B, slab, all, visible, fv, ch, ss.m_lo, frontToBack);
    }
    return m;
  }

  // Rows where some rays may not take their sample (terminated, or in a leapt block): a group of
  // kLanes neighbouring rays' positions in lanes, then which of them take it, as rest() decides
  // ray by ray (termination first, then leaping). A group whose rays all take it is a batch of
  // neighbours as in dense(); the rays that take it of any other group join `all`, which runs
  // when full. Returns the first ray left for rest().
  [[gnu::always_inline]] int sparse(int m) {
    Batch group;
    for (; m + K - 1 <= ss.m_hi; m += K) {
      // Bit l: ray m + l is not terminated (its opacity below opaqueCode).
      const uint32_t live =
          terminates ? belowMask(ch[num::kAlpha] + (m - ss.m_lo), int32_t(A.opaqueCode)) : (1u << K) - 1;
      if (live == 0) continue;  // every ray of the group has ended
      const int64_t u0 = ss.origin_u + int64_t(m) * ss.step;
      const uint32_t takes = leap ? leapGroup(group, m, u0, live) : live;
      if (!leap) neighbourPositions(group, rowIndex, u0, int32_t(ss.step), m, A.wshift);
      if (takes == 0) continue;
      count.taken += std::popcount(takes);
      if (takes == live && live == (1u << K) - 1) {
        run(group);
        continue;
      }
      for (uint32_t t = takes; t != 0; t &= t - 1) {
        const int l = std::countr_zero(t), k = all.count++;
        all.m[k] = group.m[l], all.i00[k] = group.i00[l], all.fu[k] = group.fu[l];
        if (all.count == K) run(all);
      }
    }
    return m;
  }
  // Which of a group's live rays take their sample under leaping; the group's positions are
  // filled unless every ray leaps. Its footprints start at iu = u >> 16 from lane 0's to lane
  // K - 1's (step >= 0), so they lie in the row's blocks from blockU(first) to blockU(last): when
  // every block of that run is transparent every lane leaps, when none is no lane does (the
  // lanes' own blocks being among them), and only a run of both kinds is tested lane by lane.
  [[gnu::always_inline]] uint32_t leapGroup(Batch& group, int m, int64_t u0, uint32_t live) {
    const int b0 = leap->blockU(num::Position{u0}.voxel());
    const int b1 = leap->blockU(num::Position::ofRay(u0, ss.step, K - 1).voxel());
    const int clearBlocks = clearRun[b1 + 1] - clearRun[b0];
    if (clearBlocks == b1 - b0 + 1) {
      count.leapt += std::popcount(live);
      return 0;
    }
    neighbourPositions(group, rowIndex, u0, int32_t(ss.step), m, A.wshift);
    if (clearBlocks == 0) return live;
    uint32_t takes = live;
    for (int l = 0; l < K; ++l) takes &= ~(uint32_t(leap->skips(leapRow, group.i00[l] - rowIndex)) << l);
    count.leapt += std::popcount(live & ~takes);
    return takes;
  }

  // The rays from m to the row's end one by one, as the scalar loop takes them, into `all`; then
  // what `all` holds.
  [[gnu::always_inline]] void rest(int m) {
    for (; m <= ss.m_hi; ++m) {
      if (frontToBack && A.opaqueAlpha(ch[num::kAlpha][m - ss.m_lo])) continue;  // early ray termination
      const num::Position u = num::Position::ofRay(ss.origin_u, ss.step, m);
      const int iu = u.voxel();
      if (leap && leap->skips(leapRow, iu)) {
        ++count.leapt;
        continue;
      }
      ++count.taken;
      const int l = all.count++;
      all.m[l] = m;
      all.i00[l] = slab.index(iu, iv);
      all.fu[l] = int32_t(u.weight(A.wbits));
      if (all.count == K) run(all);
    }
    run(all);
  }
};

template <bool kAvx2>
[[gnu::always_inline]] inline SampleCount batchedRowBody(const BatchedRows& B, Slab& slab, const SliceSetup& ss,
                                                         ChannelBuffer& buf, int n, bool frontToBack,
                                                         const LeapTable* leap) {
  BatchedRow<kAvx2> row(B, slab, ss, buf, n, frontToBack, leap, num::Position::ofRay(ss.origin_v, ss.step, n));
  int m = ss.m_lo;
  if (ss.step >= 0 && ss.step < kMaxLaneStep) m = leap || row.terminates ? row.sparse(m) : row.dense(m);
  row.rest(m);
  return row.count;
}

[[gnu::target("avx2,fma"), gnu::flatten]] SampleCount batchedRowAvx2(const BatchedRows& B, Slab& slab,
                                                                     const SliceSetup& ss, ChannelBuffer& buf, int n,
                                                                     bool frontToBack, const LeapTable* leap) {
  return batchedRowBody<true>(B, slab, ss, buf, n, frontToBack, leap);
}
SampleCount batchedRowBaseline(const BatchedRows& B, Slab& slab, const SliceSetup& ss, ChannelBuffer& buf, int n,
                               bool frontToBack, const LeapTable* leap) {
  return batchedRowBody<false>(B, slab, ss, buf, n, frontToBack, leap);
}

// The same method in double precision: exact ray positions, weights, transfer function and Phong.
struct DoubleArith {
  // Colour and opacity, and the normalised density of the ray's last sample (pre-integration).
  struct Ray {
    glm::dvec4 c{0.0};
    double d = 0;
  };
  struct Sample {
    glm::dvec4 c;
    double alpha;
    double density = 0;
  };

  const Frame& f;
  double vmax;
  bool frontToBack;

  explicit DoubleArith(const Frame& frame)
      : f(frame), vmax(double(num::unormMax(frame.volume->bits))), frontToBack(isFrontToBack(frame.plan.method)) {}
  Ray zero() const { return Ray{}; }

  template <class Get>
  static double bilinear(Get get, int i00, int pitch, double fu, double fv) {
    const double r0 = get(i00) + (get(i00 + 1) - get(i00)) * fu;
    const double r1 = get(i00 + pitch) + (get(i00 + pitch + 1) - get(i00 + pitch)) * fu;
    return r0 + (r1 - r0) * fv;
  }

  bool sample(const Slab& slab, const Level& l, const SliceSetup& ss, int m, int n, const Ray& ray, Sample& out) const {
    const double d = f.geometry.e_z + ss.slice, rate = f.plan.rate;
    const double u = f.geometry.eye_slice.x + (m / rate + l.phase.x) * d / l.lattice_depth;
    const double v = f.geometry.eye_slice.y + (n / rate + l.phase.y) * d / l.lattice_depth;
    const int iu = std::clamp(int(std::floor(u)), -1, slab.pitch - 3), iv = int(std::floor(v));
    const double fu = u - iu, fv = v - iv;
    const int i00 = slab.index(iu, iv);
    const double density = bilinear([&](int i) { return double(slab.density(i)); }, i00, slab.pitch, fu, fv) / vmax;
    out.density = density;
    // Post: the transfer function at the sample; pre-integrated: the exact segment table between
    // the ray's last sample and this one, bilinear between its entries.
    glm::dvec4 premultiplied;
    if (f.datapath.preint_bits > 0) {
      const double scale = f.preintegrated.size - 1;
      premultiplied = frontToBack ? f.preintegrated.at(ray.d * scale, density * scale)
                                  : f.preintegrated.at(density * scale, ray.d * scale);
    } else {
      const glm::dvec4 rgba = evalTransfer(f.transfer, density);
      premultiplied = glm::dvec4(glm::dvec3(rgba) * rgba.a, rgba.a);
    }
    const double a = premultiplied.a;
    if (a <= 0) return false;
    glm::dvec3 g;
    for (int k = 0; k < 3; ++k)
      g[k] = bilinear([&](int i) { return double(slab.gradient(i, k)); }, i00, slab.pitch, fu, fv);
    const double len = glm::length(g);
    const glm::dvec2 shade = len > 1e-9 ? f.phong.factors(g / len) : f.phong.ambientOnly();
    const glm::dvec3 lit = glm::min(glm::dvec3(premultiplied) * shade.x + a * shade.y, a);
    out.c = glm::dvec4(lit, a);
    out.alpha = a;
    return true;
  }
  void carry(Ray& r, const Sample& s) const {
    if (f.datapath.preint_bits > 0) r.d = s.density;
  }
  void over(Ray& r, const Sample& s) const {
    r.c = s.c + r.c * (1 - s.alpha);
    carry(r, s);
  }
  // Early ray termination completes the ray as FixedArith::complete does: the sample's colour,
  // not premultiplied, through the remaining transparency.
  void under(Ray& r, const Sample& s) const {
    r.c += s.c * (1 - r.c.a);
    if (opaque(r)) r.c = glm::dvec4(glm::dvec3(r.c) + glm::dvec3(s.c) / s.alpha * (1 - r.c.a), 1.0);
    carry(r, s);
  }
  bool opaque(const Ray& r) const { return f.early_termination > 0 && r.c.a >= f.early_termination; }
  void addWeighted(Ray& acc, const Ray& x, int w) const {
    acc.c += double(w) * x.c;
    acc.d += w * x.d;
  }
  Ray finishMerge(const Ray& sum) const { return finishWide(sum, num::kBartlettShift); }
  Ray finishWide(const Ray& sum, int shift) const {
    const double s = std::ldexp(1.0, -shift);
    return {sum.c * s, sum.d * s};
  }
  Ray mid2(const Ray& a, const Ray& b) const { return {(a.c + b.c) * 0.5, (a.d + b.d) * 0.5}; }
  Ray mid4(const Ray& a, const Ray& b, const Ray& c, const Ray& d) const {
    return {(a.c + b.c + c.c + d.c) * 0.25, (a.d + b.d + c.d + d.d) * 0.25};
  }
};

// Algorithm 1 (back to front, merging) and its front-to-back form (splitting); under- and
// oversampling are the one-level case of the back-to-front loop.
// `leap` (the fixed-point model only, with post-classification): skip the samples of transparent
// blocks. `batch` (the fixed-point model only): take each row through BatchedRows instead of the
// scalar loop below, which it equals.
// The buffer is RayBuffer for the scalar loop, ChannelBuffer for BatchedRows (then `batch` is set).
template <class Arith, class Buffer = RayBuffer<typename Arith::Ray>>
Buffer runSliceOrder(const Frame& f, const Arith& A, int threads, RenderCounts& counts, const LeapTable* leap = nullptr,
                     const BatchedRows* batch = nullptr) {
  using Ray = typename Arith::Ray;
  const auto t0 = std::chrono::steady_clock::now();
  const auto& levels = f.plan.levels;
  const int L = static_cast<int>(levels.size());
  const SliceView view(*f.volume, f.geometry.frame);
  Slab slab(f.geometry.frame.dims);
  slab.avx2 = batch && batch->avx2;
  counts.samples_per_slice.assign(f.geometry.slices(), 0);
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  RowTeam team(threads);

  auto compositeSlice = [&](const Level& level, const SliceSetup& ss, Buffer& buf, bool frontToBack) {
    if (ss.samples() == 0) return;
    if (batch)
      slab.beginLazy(view, ss.slice);
    else
      slab.fill(view, ss.slice, team);
    const SampleCount c =
        parallelRows<SampleCount>(team, ss.n_lo, ss.n_hi, ss.samples(), [&](int n, SampleCount& count) {
          if constexpr (std::is_same_v<Buffer, ChannelBuffer>) {
            count += batch->avx2 ? batchedRowAvx2(*batch, slab, ss, buf, n, frontToBack, leap)
                                 : batchedRowBaseline(*batch, slab, ss, buf, n, frontToBack, leap);
          } else {
            typename Arith::Sample s;
            // Space leaping: the footprint's first voxel along v is fixed for the row, along u it is
            // the sample's position's integer part (FixedArith::sample addresses the slab the same way).
            const int64_t leapRow =
                leap ? leap->rowBase(num::Position::ofRay(ss.origin_v, ss.step, n).voxel(), ss.slice) : 0;
            for (int m = ss.m_lo; m <= ss.m_hi; ++m) {
              Ray& ray = buf.at(m, n);
              if (frontToBack && A.opaque(ray)) continue;  // early ray termination
              if (leap && leap->skips(leapRow, num::Position::ofRay(ss.origin_u, ss.step, m).voxel())) {
                ++count.leapt;  // transparent: the ray stays as it is (post-classification carries nothing)
                continue;
              }
              ++count.taken;
              if (!A.sample(slab, level, ss, m, n, ray, s)) {
                A.carry(ray, s);
                continue;
              }
              if (frontToBack)
                A.under(ray, s);
              else
                A.over(ray, s);
            }
          }
        });
    counts.samples_per_slice[ss.slice] += c.taken;
    counts.samples += c.taken;
    counts.samples_leapt += c.leapt;
  };

  const bool frontToBack = isFrontToBack(f.plan.method);
  Buffer buf(levels[frontToBack ? 0 : L - 1], A.zero());
  if (!frontToBack) {
    for (int i = L - 1; i >= 0; --i) {
      for (const SliceSetup& ss : levels[i].slices) compositeSlice(levels[i], ss, buf, false);
      if (i > 0)
        buf = f.plan.method == Method::ErBox ? boxMergeBuffer(buf, levels[i - 1], A)
              : f.plan.wide_k > 0            ? wideBartlettBuffer(buf, levels[i - 1], A, f.plan.wide_k)
                                             : bartlettMergeBuffer(buf, levels[i - 1], A);
    }
  } else {
    for (int i = 0; i < L; ++i) {
      if (i > 0) buf = bilinearSplit(buf, levels[i], A);
      for (auto it = levels[i].slices.rbegin(); it != levels[i].slices.rend(); ++it)
        compositeSlice(levels[i], *it, buf, true);
    }
    // The deepest rays hold the whole composite; the cascaded Bartlett merge (the adjoint of the
    // splits, §2.3) filters them back to the baseplane lattice.
    for (int i = L - 1; i > 0; --i) buf = bartlettMergeBuffer(buf, levels[i - 1], A);
  }
  counts.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return buf;
}

}  // namespace

GoldenResult renderGolden(const Frame& frame, int threads, const LeapTable* table, GoldenKernel kernel) {
  GoldenResult result;
  const FixedArith arith(frame);
  LeapTable built;
  if (!table && frame.leap_block > 0) {
    built = buildLeapTable(SliceView(*frame.volume, frame.geometry.frame), frame.leap_block, frame.classification);
    table = &built;
  }
  if (table)
    result.leap = {table->block, table->blockCount(), table->transparent_blocks, table->bits(frame.datapath.voxel_bits),
                   table->seconds};
  std::optional<BatchedRows> batch;
  if (kernel != GoldenKernel::Scalar && BatchedRows::eligible(frame.datapath)) {
    batch.emplace(arith);
    batch->avx2 = kernel == GoldenKernel::Auto && __builtin_cpu_supports("avx2");
    if (table) batch->setLeap(*table);
  }
  result.kernel = batch ? kernel : GoldenKernel::Scalar;
  result.kernel_name = !batch ? "scalar" : batch->avx2 ? "batched-avx2" : "batched-baseline";
  auto toBaseplane = [&](const auto& buf) {  // row-major from ray (m_lo, n_lo), as the buffers
    result.baseplane.width = buf.width;
    result.baseplane.height = buf.height;
    result.baseplane.rays.resize(size_t(buf.width) * buf.height);
    size_t i = 0;
    for (int n = buf.n_lo; n < buf.n_lo + buf.height; ++n)
      for (int m = buf.m_lo; m < buf.m_lo + buf.width; ++m, ++i) {
        const FixedArith::Ray r = buf.get(m, n);
        for (int k = 0; k < 4; ++k) result.baseplane.rays[i][size_t(k)] = static_cast<uint32_t>(r[size_t(k)]);
      }
  };
  if (batch)
    toBaseplane(runSliceOrder<FixedArith, ChannelBuffer>(frame, arith, threads, result.counts, table, &*batch));
  else
    toBaseplane(runSliceOrder(frame, arith, threads, result.counts, table));
  result.bits = frame.datapath.buffer_bits;
  return result;
}

DoubleResult renderDouble(const Frame& frame, int threads) {
  DoubleResult result;
  const DoubleArith arith(frame);
  const auto buf = runSliceOrder(frame, arith, threads, result.counts);
  result.baseplane.width = buf.width;
  result.baseplane.height = buf.height;
  result.baseplane.rays.resize(buf.rays.size());
  for (size_t i = 0; i < buf.rays.size(); ++i) result.baseplane.rays[i] = buf.rays[i].c;
  return result;
}

int64_t reciprocalQuotient(int64_t n, int64_t den) {
  return int64_t(BatchedRows::quotient(double(n) + 0.5, 1 / double(den)));
}
int64_t floatReciprocalQuotient(int64_t n, int64_t den) {
  return int64_t(BatchedRows::floatQuotient(float(n) + 0.5f, 1 / float(den)));
}
bool floatLightExact(const num::Datapath& dp) { return BatchedRows::floatLightExact(dp); }
bool floatIndexExact(const num::Datapath& dp) { return BatchedRows::floatIndexExact(dp); }

namespace {
// The fixed-point model's rounding of splits and merges (FixedArith's mid2, mid4, addWeighted and
// finishMerge) without a frame, for the tests of the two buffers' splits and merges.
struct BufferArith {
  using Ray = std::array<int64_t, num::kRayChannels>;
  Ray mid2(const Ray& a, const Ray& b) const {
    Ray r;
    for (size_t k = 0; k < r.size(); ++k) r[k] = num::midpoint2(a[k], b[k]);
    return r;
  }
  Ray mid4(const Ray& a, const Ray& b, const Ray& c, const Ray& d) const {
    Ray r;
    for (size_t k = 0; k < r.size(); ++k) r[k] = num::midpoint4(a[k], b[k], c[k], d[k]);
    return r;
  }
  void addWeighted(Ray& acc, const Ray& x, int w) const {
    for (size_t k = 0; k < acc.size(); ++k) acc[k] += w * x[k];
  }
  Ray finishMerge(const Ray& sum) const {
    Ray r;
    for (size_t k = 0; k < r.size(); ++k) r[k] = num::roundShift(sum[k], num::kBartlettShift);
    return r;
  }
};

// A level holding only the lattice [m_lo, m_hi] x [n_lo, n_hi] (the buffers' extent), for the
// exposed merges and splits below.
Level latticeOnly(int m_lo, int m_hi, int n_lo, int n_hi) {
  Level l;
  l.m_lo = m_lo, l.m_hi = m_hi, l.n_lo = n_lo, l.n_hi = n_hi;
  return l;
}

// `from`'s rays (width x height from (m_lo, n_lo), four channels) into `Buffer`, through `resample`
// (a split or a merge) to the rays [to_m_lo, to_m_hi] x [to_n_lo, to_n_hi], row-major.
template <class Buffer, class Resample>
std::vector<std::array<int64_t, 4>> resampled(const std::vector<std::array<int64_t, 4>>& from, int m_lo, int n_lo,
                                              int width, int height, int to_m_lo, int to_m_hi, int to_n_lo, int to_n_hi,
                                              Resample resample) {
  const Level fromLevel = latticeOnly(m_lo, m_lo + width - 1, n_lo, n_lo + height - 1);
  const Level toLevel = latticeOnly(to_m_lo, to_m_hi, to_n_lo, to_n_hi);
  Buffer buffer(fromLevel, BufferArith::Ray{});
  for (int n = n_lo; n < n_lo + height; ++n)
    for (int m = m_lo; m < m_lo + width; ++m) {
      BufferArith::Ray r{};
      for (size_t k = 0; k < 4; ++k) r[k] = from[size_t(n - n_lo) * size_t(width) + size_t(m - m_lo)][k];
      buffer.set(m, n, r);
    }
  const Buffer out = resample(buffer, toLevel);
  std::vector<std::array<int64_t, 4>> rays;
  for (int n = to_n_lo; n <= to_n_hi; ++n)
    for (int m = to_m_lo; m <= to_m_hi; ++m) {
      const BufferArith::Ray r = out.get(m, n);
      rays.push_back({r[0], r[1], r[2], r[3]});
    }
  return rays;
}
}  // namespace

std::vector<std::array<int64_t, 4>> bilinearSplit(bool channelBuffer, const std::vector<std::array<int64_t, 4>>& parent,
                                                  int m_lo, int n_lo, int width, int height, int cm_lo, int cm_hi,
                                                  int cn_lo, int cn_hi) {
  auto split = [](const auto& buffer, const Level& child) { return bilinearSplit(buffer, child, BufferArith{}); };
  return channelBuffer ? resampled<ChannelBuffer>(parent, m_lo, n_lo, width, height, cm_lo, cm_hi, cn_lo, cn_hi, split)
                       : resampled<RayBuffer<BufferArith::Ray>>(parent, m_lo, n_lo, width, height, cm_lo, cm_hi, cn_lo,
                                                                cn_hi, split);
}

std::vector<std::array<int64_t, 4>> bartlettMerge(bool channelBuffer, const std::vector<std::array<int64_t, 4>>& child,
                                                  int m_lo, int n_lo, int width, int height, int pm_lo, int pm_hi,
                                                  int pn_lo, int pn_hi) {
  auto merge = [](const auto& buffer, const Level& parent) {
    return bartlettMergeBuffer(buffer, parent, BufferArith{});
  };
  return channelBuffer ? resampled<ChannelBuffer>(child, m_lo, n_lo, width, height, pm_lo, pm_hi, pn_lo, pn_hi, merge)
                       : resampled<RayBuffer<BufferArith::Ray>>(child, m_lo, n_lo, width, height, pm_lo, pm_hi, pn_lo,
                                                                pn_hi, merge);
}

std::vector<int64_t> bartlettMerge(const std::vector<int64_t>& child, int m_lo, int n_lo, int width, int height,
                                   int pm_lo, int pm_hi, int pn_lo, int pn_hi) {
  return scalarMerge(false, child, m_lo, n_lo, width, height, pm_lo, pm_hi, pn_lo, pn_hi);
}

std::vector<int64_t> boxMerge(const std::vector<int64_t>& child, int m_lo, int n_lo, int width, int height, int pm_lo,
                              int pm_hi, int pn_lo, int pn_hi) {
  return scalarMerge(true, child, m_lo, n_lo, width, height, pm_lo, pm_hi, pn_lo, pn_hi);
}

std::vector<int64_t> scalarMerge(bool box, const std::vector<int64_t>& child, int m_lo, int n_lo, int width, int height,
                                 int pm_lo, int pm_hi, int pn_lo, int pn_hi) {
  struct Scalar {
    using Ray = std::array<int64_t, 1>;
    void addWeighted(Ray& acc, const Ray& x, int w) const { acc[0] += w * x[0]; }
    Ray finishMerge(const Ray& s) const { return {num::roundShift(s[0], num::kBartlettShift)}; }
  };
  const Level childLevel = latticeOnly(m_lo, m_lo + width - 1, n_lo, n_lo + height - 1);
  const Level parentLevel = latticeOnly(pm_lo, pm_hi, pn_lo, pn_hi);
  RayBuffer<Scalar::Ray> c(childLevel, {0});
  for (size_t i = 0; i < child.size(); ++i) c.rays[i] = {child[i]};
  const auto p = box ? boxMergeBuffer(c, parentLevel, Scalar{}) : bartlettMergeBuffer(c, parentLevel, Scalar{});
  std::vector<int64_t> out;
  for (const auto& r : p.rays) out.push_back(r[0]);
  return out;
}

}  // namespace ercube
