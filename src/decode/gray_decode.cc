#include "decode/gray_decode.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "decode/map_allocator.h"
#include "util/error.h"
#include "util/options.h"

#define STRIA_DECODE_INLINE inline __attribute__((always_inline))
#define STRIA_DECODE_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))

namespace stria {
namespace {

constexpr int kTilePixels = 32768;  // pixels decoded together: each frame's part streams; accumulators stay in L2
constexpr int kMaxBitsPerAxis = 16;    // GrayCodeOptions allows projectors up to 65536 pixels
constexpr int kMaxSmoothing = 8;       // bound of subpixel_smoothing
constexpr int kDirectionRowStep = 31;  // rows sampled to choose the scanline direction (odd: meets every
                                       // phase of power-of-two stripes)
constexpr int kRowsPerTask = 16;       // camera rows per OpenMP chunk of the sub-pixel pass
constexpr int kBandColumns = 32;       // camera columns refined together (their pixels share cache lines)
constexpr double kThresholdSlack = 1e-9;  // so that 5.0 / 255 * 255 still means 5 levels
constexpr float kUndecided = 1e30f;       // L_d, L_g sentinels that leave every robust bit undecided
constexpr float kDifferenceScale = 127;   // stored edge differences: int8 fractions of white − black
constexpr int kLabelValid = static_cast<int>(CodeLabel::kValid);
constexpr int kLabelLowContrast = static_cast<int>(CodeLabel::kLowContrast);
constexpr int kLabelUncertain = static_cast<int>(CodeLabel::kUncertainBit);
constexpr int kLabelOutOfRange = static_cast<int>(CodeLabel::kOutOfRange);
constexpr int kLabelSaturated = static_cast<int>(CodeLabel::kSaturated);
constexpr uint8_t kFlagUncertain = 1;
constexpr uint8_t kFlagOutOfRange = 2;

// Which frame of the sequence carries what.
struct AxisFrames {
  bool present = false;
  int size = 0;  // projector pixels along the axis
  int lowest_bit = 0;
  std::vector<int> bits;              // projected bits, in sequence order
  int pattern[kMaxBitsPerAxis] = {};  // frame index of each projected bit's pattern
  int inverse[kMaxBitsPerAxis] = {};  // frame index of each bit's inverse, -1 without inverses
};

struct FrameRoles {
  int white = -1;
  int black = -1;
  bool inverses = true;
  AxisFrames axes[2];           // GrayAxis::kColumns, GrayAxis::kRows
  std::vector<int> bit_frames;  // every pattern and inverse frame
  std::vector<int> robust;      // frames of the finest bits, for L_max and L_min
};

// Thresholds in the frames' integer units.
struct Thresholds {
  int contrast = 0;        // white − black below this: kLowContrast
  int saturation = 0;      // white at or above this: kSaturated
  int margin = 0;          // accumulated bit margin below this: weak
  float margin_scale = 1;  // accumulated margin × scale = margin on the |pattern − inverse| scale
  float min_direct = 0;
  float black_level = 0;
  bool tolerate_edge_bit = true;
  bool robust = false;
  bool subpixel = true;
};

// Until the sub-pixel pass, a pixel's entry in the u or v map holds, as 32 bits: the block index (16 bits) and
// the differences d (int8, in 1/127 of white − black) of the bits that change at the boundary with the next
// block (up) and with the previous one (down). The sub-pixel pass turns them into coordinates.
STRIA_DECODE_INLINE uint32_t PackCode(uint32_t block, int up, int down) {
  return block << 16 | static_cast<uint32_t>(static_cast<uint8_t>(up)) << 8 |
         static_cast<uint32_t>(static_cast<uint8_t>(down));
}
STRIA_DECODE_INLINE int PackedBlock(uint32_t word) { return static_cast<int>(word >> 16); }
STRIA_DECODE_INLINE float PackedUp(uint32_t word) { return static_cast<int8_t>(static_cast<uint8_t>(word >> 8)); }
STRIA_DECODE_INLINE float PackedDown(uint32_t word) { return static_cast<int8_t>(static_cast<uint8_t>(word)); }

// std::min and std::max are not always inlined into the cloned kernels; these are, so the loops vectorise.
template <typename T>
STRIA_DECODE_INLINE T Min(T a, T b) {
  return b < a ? b : a;
}
template <typename T>
STRIA_DECODE_INLINE T Max(T a, T b) {
  return a < b ? b : a;
}
template <typename T>
STRIA_DECODE_INLINE T Clamp(T value, T low, T high) {
  return Min(Max(value, low), high);
}

// log2 of a power of two below 2^24, from the float exponent (vectorises, unlike __builtin_ctz).
STRIA_DECODE_INLINE uint32_t Log2OfPowerOfTwo(uint32_t power) {
  const float f = static_cast<float>(static_cast<int>(power));
  uint32_t bits;
  std::memcpy(&bits, &f, sizeof(bits));
  return (bits >> 23) - 127;
}

// Per-thread buffers of one tile; those a configuration does not use stay empty.
template <typename T>
struct TileScratch {
  static constexpr int kBitsPerPlane = 8 * static_cast<int>(sizeof(T));
  static constexpr int kPlanes = kMaxBitsPerAxis / kBitsPerPlane;
  using Difference = std::conditional_t<sizeof(T) == 1, int16_t, int32_t>;  // pattern − inverse

  TileScratch(const FrameRoles& roles, const Thresholds& thresholds) {
    const size_t n = kTilePixels;
    gray.resize(kPlanes * n);
    weak.resize(kPlanes * n);
    strong.resize(n);
    flags.resize(n);
    block.resize(2 * n);
    if (!roles.inverses) mid.resize(n);
    if (roles.white < 0) {
      high.resize(n);
      low.resize(n);
    }
    if (thresholds.robust) {
      robust_max.resize(n);
      robust_min.resize(n);
      direct.resize(n);
      global.resize(n);
    }
    if (thresholds.subpixel) {
      bit_up.resize(n);
      bit_down.resize(n);
      difference_up.resize(n);
      difference_down.resize(n);
    }
  }

  std::vector<T> gray, weak;  // kPlanes planes of kTilePixels: Gray bits, bits with a weak margin
  std::vector<T> strong;      // smallest margin among the bits that are not weak
  std::vector<uint8_t> flags;
  std::vector<uint16_t> block;  // per axis (kTilePixels apart): block indices
  std::vector<T> mid;                                   // (white + black) / 2, without inverses
  std::vector<T> high, low;                             // white and black from the bit frames, without them
  std::vector<T> robust_max, robust_min;                // L_max, L_min
  std::vector<float> direct, global;                    // L_d, L_g
  std::vector<uint8_t> bit_up, bit_down;                // sub-pixel: the bits that change at the block's ends
  std::vector<Difference> difference_up, difference_down;
};

template <typename T>
struct TileJob {
  const FrameRoles* roles = nullptr;
  const Thresholds* thresholds = nullptr;
  const T* const* frames = nullptr;  // per frame, the tile's first pixel
  int n = 0;
  float* coordinate[2] = {nullptr, nullptr};  // u, v at the tile's first pixel (null when the axis is absent)
  float* confidence = nullptr;
  uint8_t* label = nullptr;
  TileScratch<T>* scratch = nullptr;
};

FrameRoles MakeFrameRoles(const GrayCodeOptions& code, const std::vector<GrayFrame>& sequence, int robust_bits) {
  FrameRoles roles;
  roles.inverses = code.inverses;
  for (int a = 0; a < 2; ++a) {
    AxisFrames& axis = roles.axes[a];
    axis.present = a == 0 ? code.columns : code.rows;
    axis.size = a == 0 ? code.projector_width : code.projector_height;
    axis.lowest_bit = code.lowest_bit;
    std::fill(std::begin(axis.inverse), std::end(axis.inverse), -1);
  }
  for (int i = 0; i < static_cast<int>(sequence.size()); ++i) {
    const GrayFrame& frame = sequence[static_cast<size_t>(i)];
    if (frame.kind == GrayFrame::Kind::kWhite) roles.white = i;
    if (frame.kind == GrayFrame::Kind::kBlack) roles.black = i;
    if (frame.kind != GrayFrame::Kind::kBit) continue;
    STRIA_CHECK(frame.bit >= 0 && frame.bit < kMaxBitsPerAxis) << "bit " << frame.bit;
    AxisFrames& axis = roles.axes[frame.axis == GrayAxis::kColumns ? 0 : 1];
    if (frame.inverse) {
      axis.inverse[frame.bit] = i;
    } else {
      axis.pattern[frame.bit] = i;
      axis.bits.push_back(frame.bit);
    }
    roles.bit_frames.push_back(i);
  }
  for (const AxisFrames& axis : roles.axes) {
    if (!axis.present) continue;
    const int finest = std::min(robust_bits, static_cast<int>(axis.bits.size()));
    for (int bit = axis.lowest_bit; bit < axis.lowest_bit + finest; ++bit) {
      roles.robust.push_back(axis.pattern[bit]);
      if (axis.inverse[bit] >= 0) roles.robust.push_back(axis.inverse[bit]);
    }
  }
  return roles;
}

int Levels(double fraction, double full) { return static_cast<int>(std::ceil(fraction * full - kThresholdSlack)); }

Thresholds MakeThresholds(const GrayDecodeOptions& options, bool inverses, int full_scale) {
  const double full = full_scale;
  Thresholds thresholds;
  thresholds.contrast = Levels(options.min_contrast, full);
  thresholds.saturation = options.saturation >= 1.0 ? full_scale + 1 : Levels(options.saturation, full);
  // Without inverses the accumulated margin is |pattern − (white + black) / 2|, half of |pattern − inverse|.
  const double margin_scale = inverses ? 1.0 : 2.0;
  thresholds.margin = std::min(full_scale, Levels(options.min_bit_margin / margin_scale, full));
  thresholds.margin_scale = static_cast<float>(margin_scale);
  thresholds.min_direct = static_cast<float>(options.min_direct * full);
  thresholds.black_level = static_cast<float>(options.projector_black_level);
  thresholds.tolerate_edge_bit = options.tolerate_edge_bit;
  thresholds.robust = options.robust_bits;
  thresholds.subpixel = options.subpixel;
  return thresholds;
}

// Makes `map` a `size` x `type` image, reusing its buffer when it already is one (map_allocator.h).
void CreateMap(const cv::Size& size, int type, cv::Mat* map) {
  if (map->size() == size && map->type() == type) return;
  map->release();
  map->allocator = internal::HugePageMatAllocator();
  map->create(size, type);
}

// ---- Integer pass: the per-tile kernel ----

// What an accumulation finds in its outputs: earlier bits (kNone), nothing yet in the bit plane (kPlane: gray
// and weak are written, not ORed), nothing yet in the plane nor in strong (kPlaneAndStrong: the tile's first
// bit). Writing the first values saves clearing the accumulators of every tile.
enum class Init { kNone, kPlane, kPlaneAndStrong };

template <Init kInit, typename T>
STRIA_DECODE_INLINE void AccumulateBit(const T* __restrict p, const T* __restrict q, int n, T bit, T threshold,
                                       T* __restrict gray, T* __restrict weak, T* __restrict strong) {
  constexpr T kMax = std::numeric_limits<T>::max();
  constexpr bool kFreshPlane = kInit != Init::kNone;
  constexpr bool kFreshStrong = kInit == Init::kPlaneAndStrong;
  for (int i = 0; i < n; ++i) {
    const T a = p[i];
    const T b = q[i];
    const T margin = static_cast<T>(Max(a, b) - Min(a, b));
    const bool is_weak = margin < threshold;
    const T set = a > b ? bit : T{0};
    const T weak_set = is_weak ? bit : T{0};
    const T strong_margin = is_weak ? kMax : margin;
    gray[i] = kFreshPlane ? set : static_cast<T>(gray[i] | set);
    weak[i] = kFreshPlane ? weak_set : static_cast<T>(weak[i] | weak_set);
    strong[i] = kFreshStrong ? strong_margin : Min(strong[i], strong_margin);
  }
}

// Two bits of one bit plane in one pass: half the accumulator traffic of two AccumulateBit calls.
template <Init kInit, typename T>
STRIA_DECODE_INLINE void AccumulateTwoBits(const T* __restrict p0, const T* __restrict q0, const T* __restrict p1,
                                           const T* __restrict q1, int n, T bit0, T bit1, T threshold,
                                           T* __restrict gray, T* __restrict weak, T* __restrict strong) {
  constexpr T kMax = std::numeric_limits<T>::max();
  constexpr bool kFreshPlane = kInit != Init::kNone;
  constexpr bool kFreshStrong = kInit == Init::kPlaneAndStrong;
  for (int i = 0; i < n; ++i) {
    const T a0 = p0[i];
    const T b0 = q0[i];
    const T a1 = p1[i];
    const T b1 = q1[i];
    const T margin0 = static_cast<T>(Max(a0, b0) - Min(a0, b0));
    const T margin1 = static_cast<T>(Max(a1, b1) - Min(a1, b1));
    const bool weak0 = margin0 < threshold;
    const bool weak1 = margin1 < threshold;
    // One select per statement: nested conditionals keep GCC from vectorising the loop.
    const T set0 = a0 > b0 ? bit0 : T{0};
    const T set1 = a1 > b1 ? bit1 : T{0};
    const T weak_set0 = weak0 ? bit0 : T{0};
    const T weak_set1 = weak1 ? bit1 : T{0};
    const T strong0 = weak0 ? kMax : margin0;
    const T strong1 = weak1 ? kMax : margin1;
    const T set = static_cast<T>(set0 | set1);
    const T weak_set = static_cast<T>(weak_set0 | weak_set1);
    const T strong_margin = Min(strong0, strong1);
    gray[i] = kFreshPlane ? set : static_cast<T>(gray[i] | set);
    weak[i] = kFreshPlane ? weak_set : static_cast<T>(weak[i] | weak_set);
    strong[i] = kFreshStrong ? strong_margin : Min(strong[i], strong_margin);
  }
}

// One bit's contribution to a pixel's accumulators (as in AccumulateBit).
template <typename T>
struct BitTerms {
  T set;       // bit if pattern > inverse
  T weak_set;  // bit if the margin is weak
  T strong;    // the margin, or the maximum when weak
};
template <typename T>
STRIA_DECODE_INLINE BitTerms<T> Terms(T a, T b, T bit, T threshold) {
  constexpr T kMax = std::numeric_limits<T>::max();
  const T margin = static_cast<T>(Max(a, b) - Min(a, b));
  const bool is_weak = margin < threshold;
  BitTerms<T> terms;
  terms.set = a > b ? bit : T{0};
  terms.weak_set = is_weak ? bit : T{0};
  terms.strong = is_weak ? kMax : margin;
  return terms;
}

// Four bits of one bit plane in one pass (pj, qj: bit j's pattern and inverse; bits[j] its value in the plane):
// a quarter of the accumulator traffic of AccumulateBit (on the benchmark's input 14 % less CPU time per decode
// than pairs of bits); eight input streams at once still suit the hardware prefetchers.
template <Init kInit, typename T>
STRIA_DECODE_INLINE void AccumulateFourBits(const T* __restrict p0, const T* __restrict q0, const T* __restrict p1,
                                            const T* __restrict q1, const T* __restrict p2, const T* __restrict q2,
                                            const T* __restrict p3, const T* __restrict q3, int n,
                                            const T* bits, T threshold, T* __restrict gray, T* __restrict weak,
                                            T* __restrict strong) {
  constexpr bool kFreshPlane = kInit != Init::kNone;
  constexpr bool kFreshStrong = kInit == Init::kPlaneAndStrong;
  const T bit0 = bits[0];
  const T bit1 = bits[1];
  const T bit2 = bits[2];
  const T bit3 = bits[3];
  for (int i = 0; i < n; ++i) {
    const BitTerms<T> t0 = Terms(p0[i], q0[i], bit0, threshold);
    const BitTerms<T> t1 = Terms(p1[i], q1[i], bit1, threshold);
    const BitTerms<T> t2 = Terms(p2[i], q2[i], bit2, threshold);
    const BitTerms<T> t3 = Terms(p3[i], q3[i], bit3, threshold);
    const T set = static_cast<T>(t0.set | t1.set | t2.set | t3.set);
    const T weak_set = static_cast<T>(t0.weak_set | t1.weak_set | t2.weak_set | t3.weak_set);
    const T strong_margin = Min(Min(t0.strong, t1.strong), Min(t2.strong, t3.strong));
    gray[i] = kFreshPlane ? set : static_cast<T>(gray[i] | set);
    weak[i] = kFreshPlane ? weak_set : static_cast<T>(weak[i] | weak_set);
    strong[i] = kFreshStrong ? strong_margin : Min(strong[i], strong_margin);
  }
}

// As AccumulateBit, plus the robust rule: a bit that the direct/global split leaves undecided although its
// margin is large (global light, not an edge) makes the pixel uncertain outright.
template <Init kInit, typename T>
STRIA_DECODE_INLINE void AccumulateBitRobust(const T* __restrict p, const T* __restrict q, int n, T bit,
                                             T threshold, const float* __restrict direct,
                                             const float* __restrict global, T* __restrict gray,
                                             T* __restrict weak, T* __restrict strong, uint8_t* __restrict flags) {
  constexpr T kMax = std::numeric_limits<T>::max();
  constexpr bool kFreshPlane = kInit != Init::kNone;
  constexpr bool kFreshStrong = kInit == Init::kPlaneAndStrong;
  for (int i = 0; i < n; ++i) {
    const T a = p[i];
    const T b = q[i];
    const float fa = a;
    const float fb = b;
    const float d = direct[i];
    const float g = global[i];
    const T margin = static_cast<T>(Max(a, b) - Min(a, b));
    // Bitwise, not short-circuit, operators: the loop has no branches and vectorises.
    const bool decided = (d > g) | ((fa <= d) & (fb >= g)) | ((fa >= g) & (fb <= d));
    const bool is_weak = margin < threshold;
    const T set = a > b ? bit : T{0};
    const T weak_set = is_weak ? bit : T{0};
    const T strong_margin = (is_weak | !decided) ? kMax : margin;
    const uint8_t flag = (decided | is_weak) ? 0 : kFlagUncertain;
    gray[i] = kFreshPlane ? set : static_cast<T>(gray[i] | set);
    weak[i] = kFreshPlane ? weak_set : static_cast<T>(weak[i] | weak_set);
    strong[i] = kFreshStrong ? strong_margin : Min(strong[i], strong_margin);
    flags[i] = kFreshStrong ? flag : static_cast<uint8_t>(flags[i] | flag);
  }
}

template <typename T>
STRIA_DECODE_INLINE void MaxMin(const T* __restrict p, int n, T* __restrict high, T* __restrict low) {
  for (int i = 0; i < n; ++i) {
    high[i] = Max(high[i], p[i]);
    low[i] = Min(low[i], p[i]);
  }
}

// Per pixel of the tile: the block index from the accumulated Gray bits (into axis a's part of s.block), whether
// the weak bits are acceptable, and whether the block lies inside the projector. Everything fits 16 bits (codes
// have at most 16 bits), so the loop runs on 16-bit lanes. kFreshFlags: the first writer of s.flags in the tile.
template <bool kFreshFlags, typename T>
STRIA_DECODE_INLINE void ResolveAxis(const AxisFrames& axis, int a, bool tolerate, int n, TileScratch<T>& s) {
  constexpr int kShift = TileScratch<T>::kBitsPerPlane;
  constexpr int kPlanes = TileScratch<T>::kPlanes;
  const T* __restrict gray = s.gray.data();
  const T* __restrict weak = s.weak.data();
  const T* __restrict gray_high = s.gray.data() + (kPlanes > 1 ? kTilePixels : 0);
  const T* __restrict weak_high = s.weak.data() + (kPlanes > 1 ? kTilePixels : 0);
  const int high_shift = kPlanes > 1 ? kShift : 0;
  uint8_t* __restrict flags = s.flags.data();
  uint16_t* __restrict blocks = s.block.data() + a * kTilePixels;
  const int lowest = axis.lowest_bit;
  // (block << lowest) >= size, i.e. block > the last block that starts inside the projector.
  const uint16_t last_block = static_cast<uint16_t>((axis.size - 1) >> lowest);
  for (int i = 0; i < n; ++i) {
    // With one plane, the "high" plane is the same one and ORs in nothing new.
    const uint16_t g = static_cast<uint16_t>(gray[i] | gray_high[i] << high_shift);
    const uint16_t w = static_cast<uint16_t>(weak[i] | weak_high[i] << high_shift);
    uint16_t binary = static_cast<uint16_t>(g ^ (g >> 1));
    binary = static_cast<uint16_t>(binary ^ (binary >> 2));
    binary = static_cast<uint16_t>(binary ^ (binary >> 4));
    binary = static_cast<uint16_t>(binary ^ (binary >> 8));
    const uint16_t block = static_cast<uint16_t>(binary >> lowest);
    // One weak bit j (in block units) is harmless when flipping it changes the block index by one, i.e. when
    // the block index's low j + 1 bits are 2^j − 1 or 2^j. (Weak bits lie at or above lowest, so w_block ≠ 0
    // when w ≠ 0; the 16-bit wrap of low_bits + 1 only happens for w_block = 2^15, where it cannot matter.)
    const uint16_t w_block = static_cast<uint16_t>(w >> lowest);
    const uint16_t low_bits = static_cast<uint16_t>(block & static_cast<uint16_t>(2 * w_block - 1));
    const bool single = static_cast<uint16_t>(w & static_cast<uint16_t>(w - 1)) == 0;
    const bool at_edge = (static_cast<uint16_t>(low_bits + 1) == w_block) | (low_bits == w_block);
    const bool ok = (w == 0) | (tolerate & single & at_edge);
    const bool out = block > last_block;
    const uint8_t uncertain = ok ? 0 : kFlagUncertain;
    const uint8_t out_of_range = out ? kFlagOutOfRange : 0;
    const uint8_t flag = static_cast<uint8_t>(uncertain | out_of_range);
    blocks[i] = block;
    flags[i] = kFreshFlags ? flag : static_cast<uint8_t>(flags[i] | flag);
  }
}

// Integer mode: the block's centre (of its part inside the projector) where the pixel is valid, else NaN. Runs
// after the labels, so that each output pixel is written once.
STRIA_DECODE_INLINE void BlockCentres(const AxisFrames& axis, int n, const uint16_t* __restrict blocks,
                                      const uint8_t* __restrict label, float* __restrict coordinate) {
  const uint32_t lowest = static_cast<uint32_t>(axis.lowest_bit);
  const uint32_t last = static_cast<uint32_t>(axis.size - 1);
  const uint32_t block_size = 1u << lowest;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int i = 0; i < n; ++i) {
    const uint32_t start = static_cast<uint32_t>(blocks[i]) << lowest;
    const uint32_t end = Min(start + block_size - 1, last);
    const float centre = 0.5f * static_cast<float>(static_cast<int>(start + end));
    coordinate[i] = label[i] == kLabelValid ? centre : nan;
  }
}

// Sub-pixel mode: the bits that change at the block's upper and lower boundaries. Gray(b) and Gray(b + 1)
// differ in the lowest set bit of b + 1; block 0 has no lower boundary (bit 16 + lowest: never projected).
// Returns the set of those bits over the tile (bit j − lowest_bit set when some pixel needs bit j): the coarse
// bits change at few blocks, and a tile of rows often meets none of them.
template <typename T>
STRIA_DECODE_INLINE uint32_t BoundaryBits(const AxisFrames& axis, int a, int n, TileScratch<T>& s) {
  const uint16_t* __restrict blocks = s.block.data() + a * kTilePixels;
  uint8_t* __restrict bit_up = s.bit_up.data();
  uint8_t* __restrict bit_down = s.bit_down.data();
  const uint32_t lowest = static_cast<uint32_t>(axis.lowest_bit);
  uint32_t needed = 0;
  for (int i = 0; i < n; ++i) {
    const uint32_t above = static_cast<uint32_t>(blocks[i]) + 1;
    const uint32_t below = static_cast<uint32_t>(blocks[i]) | 0x10000u;
    const uint32_t up = above & (0u - above);
    const uint32_t down = below & (0u - below);
    bit_up[i] = static_cast<uint8_t>(lowest + Log2OfPowerOfTwo(up));
    bit_down[i] = static_cast<uint8_t>(lowest + Log2OfPowerOfTwo(down));
    needed |= up | down;
  }
  return needed;
}

// For sub-pixel mode: picks, per pixel, pattern − inverse of the bits that change at its block's boundaries.
// kFresh: the axis's first bit, which also writes 0 where it is not picked (blocks at the projector's ends have
// no boundary on one side, and keep 0 there).
template <bool kFresh, typename T, typename D>
STRIA_DECODE_INLINE void SelectDifferences(const T* __restrict p, const T* __restrict q, int n, int bit,
                                           const uint8_t* __restrict bit_up, const uint8_t* __restrict bit_down,
                                           D* __restrict up, D* __restrict down) {
  const uint8_t b = static_cast<uint8_t>(bit);
  for (int i = 0; i < n; ++i) {
    const D d = static_cast<D>(static_cast<D>(p[i]) - static_cast<D>(q[i]));
    const D old_up = kFresh ? D{0} : up[i];
    const D old_down = kFresh ? D{0} : down[i];
    up[i] = bit_up[i] == b ? d : old_up;
    down[i] = bit_down[i] == b ? d : old_down;
  }
}

// Writes the packed words (PackCode) of axis a into the tile's part of its coordinate map.
template <typename T>
STRIA_DECODE_INLINE void PackAxis(int a, int n, int difference_scale, const T* __restrict white,
                                  const T* __restrict black, TileScratch<T>& s, float* __restrict coordinate) {
  const uint16_t* __restrict blocks = s.block.data() + a * kTilePixels;
  const auto* __restrict up = s.difference_up.data();
  const auto* __restrict down = s.difference_down.data();
  for (int i = 0; i < n; ++i) {
    const float contrast = static_cast<float>(Max(static_cast<int>(white[i]) - static_cast<int>(black[i]), 1));
    const float scale = kDifferenceScale * static_cast<float>(difference_scale) / contrast;
    const float u = Clamp(static_cast<float>(up[i]) * scale, -kDifferenceScale, kDifferenceScale);
    const float d = Clamp(static_cast<float>(down[i]) * scale, -kDifferenceScale, kDifferenceScale);
    const uint32_t word = PackCode(blocks[i], static_cast<int>(u + (u >= 0 ? 0.5f : -0.5f)),
                                   static_cast<int>(d + (d >= 0 ? 0.5f : -0.5f)));
    std::memcpy(coordinate + i, &word, sizeof(word));
  }
}

template <typename T>
STRIA_DECODE_INLINE void DecodeTileImpl(const TileJob<T>& job) {
  constexpr T kMax = std::numeric_limits<T>::max();
  constexpr int kPlanes = TileScratch<T>::kPlanes;
  constexpr int kBitsPerPlane = TileScratch<T>::kBitsPerPlane;
  const FrameRoles& roles = *job.roles;
  const Thresholds& thresholds = *job.thresholds;
  TileScratch<T>& s = *job.scratch;
  const int n = job.n;

  const T* white = nullptr;
  const T* black = nullptr;
  if (roles.white >= 0) {
    white = job.frames[roles.white];
    black = job.frames[roles.black];
  } else {
    std::fill_n(s.high.data(), n, T{0});
    std::fill_n(s.low.data(), n, kMax);
    for (const int f : roles.bit_frames) MaxMin(job.frames[f], n, s.high.data(), s.low.data());
    white = s.high.data();
    black = s.low.data();
  }
  if (!roles.inverses) {
    T* __restrict mid = s.mid.data();
    for (int i = 0; i < n; ++i) mid[i] = static_cast<T>((static_cast<uint32_t>(white[i]) + black[i]) >> 1);
  }
  if (thresholds.robust) {
    T* lmax = s.robust_max.data();
    T* lmin = s.robust_min.data();
    std::fill_n(lmax, n, T{0});
    std::fill_n(lmin, n, kMax);
    for (const int f : roles.robust) MaxMin(job.frames[f], n, lmax, lmin);
    const float b = thresholds.black_level;
    const float direct_scale = 1.0f / (1.0f - b);
    const float global_scale = 2.0f / (1.0f - b * b);
    float* __restrict direct = s.direct.data();
    float* __restrict global = s.global.data();
    for (int i = 0; i < n; ++i) {
      const float hi = lmax[i];
      const float lo = lmin[i];
      const float d = (hi - lo) * direct_scale;
      const float g = (lo - b * hi) * global_scale;
      const bool enough = d >= thresholds.min_direct;
      direct[i] = enough ? d : -kUndecided;
      global[i] = enough ? g : kUndecided;
    }
  }

  // No accumulator is cleared: the tile's first bit writes strong (and, robust, flags), each plane's first bit
  // writes gray and weak, and the first axis's ResolveAxis writes flags.
  const T margin_threshold = static_cast<T>(thresholds.margin);
  bool fresh_strong = true;
  bool fresh_flags = !thresholds.robust;  // robust: the first AccumulateBitRobust writes flags
  for (int a = 0; a < 2; ++a) {
    const AxisFrames& axis = roles.axes[a];
    if (!axis.present) continue;
    T* gray = s.gray.data();
    T* weak = s.weak.data();
    bool fresh_plane[kPlanes];
    for (int plane = 0; plane < kPlanes; ++plane) fresh_plane[plane] = true;
    const int num_bits = static_cast<int>(axis.bits.size());
    const auto pattern = [&](int k) { return job.frames[axis.pattern[axis.bits[static_cast<size_t>(k)]]]; };
    const auto inverse = [&](int k) {
      return roles.inverses ? job.frames[axis.inverse[axis.bits[static_cast<size_t>(k)]]] : s.mid.data();
    };
    for (int k = 0; k < num_bits;) {
      const int bit = axis.bits[static_cast<size_t>(k)];
      const int plane = bit / kBitsPerPlane;
      // Up to four consecutive bits of one plane go in one pass (robust bits one at a time).
      int group = 1;
      while (!thresholds.robust && group < 4 && k + group < num_bits &&
             axis.bits[static_cast<size_t>(k + group)] / kBitsPerPlane == plane) {
        ++group;
      }
      const int step = group;
      const ptrdiff_t plane_offset = static_cast<ptrdiff_t>(plane) * kTilePixels;
      const auto value_of = [&](int j) {
        return static_cast<T>(1u << (axis.bits[static_cast<size_t>(j)] % kBitsPerPlane));
      };
      // Three bits go through the four-bit pass with the third bit twice: ORing a bit and taking a minimum twice
      // change nothing.
      const int fourth = group == 3 ? k + 2 : k + 3;
      T values[4] = {};
      for (int j = 0; j < Min(group, 3); ++j) values[j] = value_of(k + j);
      if (group >= 3) values[3] = value_of(fourth);
      const T bit_value = values[0];
      const Init init = !fresh_plane[plane] ? Init::kNone : (fresh_strong ? Init::kPlaneAndStrong : Init::kPlane);
      T* plane_gray = gray + plane_offset;
      T* plane_weak = weak + plane_offset;
      if (step >= 3) {
        const T* p0 = pattern(k);
        const T* q0 = inverse(k);
        const T* p1 = pattern(k + 1);
        const T* q1 = inverse(k + 1);
        const T* p2 = pattern(k + 2);
        const T* q2 = inverse(k + 2);
        const T* p3 = pattern(fourth);
        const T* q3 = inverse(fourth);
        if (init == Init::kNone) {
          AccumulateFourBits<Init::kNone>(p0, q0, p1, q1, p2, q2, p3, q3, n, values, margin_threshold, plane_gray,
                                          plane_weak, s.strong.data());
        } else if (init == Init::kPlane) {
          AccumulateFourBits<Init::kPlane>(p0, q0, p1, q1, p2, q2, p3, q3, n, values, margin_threshold, plane_gray,
                                           plane_weak, s.strong.data());
        } else {
          AccumulateFourBits<Init::kPlaneAndStrong>(p0, q0, p1, q1, p2, q2, p3, q3, n, values, margin_threshold,
                                                    plane_gray, plane_weak, s.strong.data());
        }
      } else if (step == 2) {
        const T next_value = values[1];
        const T* p0 = pattern(k);
        const T* q0 = inverse(k);
        const T* p1 = pattern(k + 1);
        const T* q1 = inverse(k + 1);
        if (init == Init::kNone) {
          AccumulateTwoBits<Init::kNone>(p0, q0, p1, q1, n, bit_value, next_value, margin_threshold, plane_gray,
                                         plane_weak, s.strong.data());
        } else if (init == Init::kPlane) {
          AccumulateTwoBits<Init::kPlane>(p0, q0, p1, q1, n, bit_value, next_value, margin_threshold, plane_gray,
                                          plane_weak, s.strong.data());
        } else {
          AccumulateTwoBits<Init::kPlaneAndStrong>(p0, q0, p1, q1, n, bit_value, next_value, margin_threshold,
                                                   plane_gray, plane_weak, s.strong.data());
        }
      } else if (thresholds.robust) {
        const T* p = pattern(k);
        const T* q = inverse(k);
        const float* direct = s.direct.data();
        const float* global = s.global.data();
        if (init == Init::kNone) {
          AccumulateBitRobust<Init::kNone>(p, q, n, bit_value, margin_threshold, direct, global, plane_gray,
                                           plane_weak, s.strong.data(), s.flags.data());
        } else if (init == Init::kPlane) {
          AccumulateBitRobust<Init::kPlane>(p, q, n, bit_value, margin_threshold, direct, global, plane_gray,
                                            plane_weak, s.strong.data(), s.flags.data());
        } else {
          AccumulateBitRobust<Init::kPlaneAndStrong>(p, q, n, bit_value, margin_threshold, direct, global,
                                                     plane_gray, plane_weak, s.strong.data(), s.flags.data());
        }
      } else {
        const T* p = pattern(k);
        const T* q = inverse(k);
        if (init == Init::kNone) {
          AccumulateBit<Init::kNone>(p, q, n, bit_value, margin_threshold, plane_gray, plane_weak, s.strong.data());
        } else if (init == Init::kPlane) {
          AccumulateBit<Init::kPlane>(p, q, n, bit_value, margin_threshold, plane_gray, plane_weak, s.strong.data());
        } else {
          AccumulateBit<Init::kPlaneAndStrong>(p, q, n, bit_value, margin_threshold, plane_gray, plane_weak,
                                               s.strong.data());
        }
      }
      fresh_plane[plane] = false;
      fresh_strong = false;
      k += step;
    }
    for (int plane = 0; plane < kPlanes; ++plane) {  // a plane that holds none of the axis's bits
      if (!fresh_plane[plane]) continue;
      std::fill_n(gray + plane * kTilePixels, n, T{0});
      std::fill_n(weak + plane * kTilePixels, n, T{0});
    }
    if (fresh_strong) {  // an axis without bits (not made by GrayCodeOptions; kept for safety)
      std::fill_n(s.strong.data(), n, kMax);
      if (thresholds.robust) std::fill_n(s.flags.data(), n, uint8_t{0});
      fresh_strong = false;
    }
    if (fresh_flags) {
      ResolveAxis<true>(axis, a, thresholds.tolerate_edge_bit, n, s);
      fresh_flags = false;
    } else {
      ResolveAxis<false>(axis, a, thresholds.tolerate_edge_bit, n, s);
    }
    if (thresholds.subpixel) {
      const uint32_t needed = BoundaryBits(axis, a, n, s);
      bool fresh_differences = true;
      for (const int bit : axis.bits) {
        if ((needed >> (bit - axis.lowest_bit) & 1u) == 0) continue;  // no pixel of the tile picks this bit
        const T* p = job.frames[axis.pattern[bit]];
        const T* q = roles.inverses ? job.frames[axis.inverse[bit]] : s.mid.data();
        if (fresh_differences) {
          SelectDifferences<true>(p, q, n, bit, s.bit_up.data(), s.bit_down.data(), s.difference_up.data(),
                                  s.difference_down.data());
        } else {
          SelectDifferences<false>(p, q, n, bit, s.bit_up.data(), s.bit_down.data(), s.difference_up.data(),
                                   s.difference_down.data());
        }
        fresh_differences = false;
      }
      if (fresh_differences) {
        std::fill_n(s.difference_up.data(), n, 0);
        std::fill_n(s.difference_down.data(), n, 0);
      }
      PackAxis(a, n, roles.inverses ? 1 : 2, white, black, s, job.coordinate[a]);
    }
  }
  if (fresh_flags) std::fill_n(s.flags.data(), n, uint8_t{0});  // no axis (not made by GrayCodeOptions)

  const T* __restrict strong = s.strong.data();
  const uint8_t* __restrict flags = s.flags.data();
  uint8_t* __restrict label = job.label;
  float* __restrict confidence = job.confidence;
  const int min_contrast = thresholds.contrast;
  const int saturation = thresholds.saturation;
  const float margin_scale = thresholds.margin_scale;
  for (int i = 0; i < n; ++i) {
    const int w = white[i];
    const int contrast = w - static_cast<int>(black[i]);
    const int f = flags[i];
    int code = (f & kFlagOutOfRange) != 0 ? kLabelOutOfRange : kLabelValid;
    code = (f & kFlagUncertain) != 0 ? kLabelUncertain : code;
    code = contrast < min_contrast ? kLabelLowContrast : code;
    code = w >= saturation ? kLabelSaturated : code;
    label[i] = static_cast<uint8_t>(code);
  }
  for (int i = 0; i < n; ++i) {  // a separate loop: GCC does not vectorise the two together
    const int contrast = Max(static_cast<int>(white[i]) - static_cast<int>(black[i]), 1);
    const float ratio = static_cast<float>(static_cast<int>(strong[i])) * margin_scale / static_cast<float>(contrast);
    const float clamped = Min(ratio, 1.0f);  // outside the conditional, or the loop does not vectorise
    confidence[i] = label[i] == kLabelValid ? clamped : 0.0f;
  }
  if (thresholds.subpixel) return;  // the sub-pixel pass turns the packed words into coordinates
  for (int a = 0; a < 2; ++a) {
    if (!roles.axes[a].present) continue;
    BlockCentres(roles.axes[a], n, s.block.data() + a * kTilePixels, label, job.coordinate[a]);
  }
}

STRIA_DECODE_CLONES void DecodeTile(const TileJob<uint8_t>& job) { DecodeTileImpl(job); }
STRIA_DECODE_CLONES void DecodeTile(const TileJob<uint16_t>& job) { DecodeTileImpl(job); }

template <typename T>
void IntegerPass(const FrameRoles& roles, const Thresholds& thresholds, const std::vector<cv::Mat>& frames,
                 int threads, CodeMap* result) {
  const int width = frames[0].cols;
  const int height = frames[0].rows;
  bool continuous = true;
  for (const cv::Mat& frame : frames) continuous = continuous && frame.isContinuous();
  const int rows = continuous ? 1 : height;
  const ptrdiff_t cols = continuous ? static_cast<ptrdiff_t>(width) * height : width;
  const ptrdiff_t tiles_per_row = (cols + kTilePixels - 1) / kTilePixels;
  const ptrdiff_t num_tiles = tiles_per_row * rows;
  float* coordinate[2] = {result->HasU() ? result->u.ptr<float>() : nullptr,
                          result->HasV() ? result->v.ptr<float>() : nullptr};
  float* confidence = result->confidence.ptr<float>();
  uint8_t* label = result->label.ptr<uint8_t>();

#pragma omp parallel num_threads(threads)
  {
    TileScratch<T> scratch(roles, thresholds);
    std::vector<const T*> pointers(frames.size());
    TileJob<T> job;
    job.roles = &roles;
    job.thresholds = &thresholds;
    job.frames = pointers.data();
    job.scratch = &scratch;
#pragma omp for schedule(dynamic, 1)
    for (ptrdiff_t tile = 0; tile < num_tiles; ++tile) {
      const int row = static_cast<int>(tile / tiles_per_row);
      const ptrdiff_t col = (tile % tiles_per_row) * kTilePixels;
      const ptrdiff_t offset = row * cols + col;
      for (size_t f = 0; f < frames.size(); ++f) pointers[f] = frames[f].ptr<T>(row) + col;
      job.n = static_cast<int>(std::min<ptrdiff_t>(kTilePixels, cols - col));
      for (int a = 0; a < 2; ++a) job.coordinate[a] = coordinate[a] != nullptr ? coordinate[a] + offset : nullptr;
      job.confidence = confidence + offset;
      job.label = label + offset;
      DecodeTile(job);
    }
  }
}

// ---- Sub-pixel pass: from packed codes (above) to coordinates ----

STRIA_DECODE_INLINE uint32_t LoadWord(const float* at) {
  uint32_t word;
  std::memcpy(&word, at, sizeof(word));
  return word;
}

STRIA_DECODE_INLINE bool IsEdge(int c0, int c1) { return c0 >= 0 && c1 >= 0 && (c1 - c0 == 1 || c0 - c1 == 1); }

// Counts neighbour pairs of valid pixels whose codes differ by one block, horizontally and vertically, on every
// kDirectionRowStep-th row. Returns true when stripes cross camera rows at least as often as columns.
bool StripesCrossRows(const cv::Mat& packed, const cv::Mat& label) {
  int64_t horizontal = 0;
  int64_t vertical = 0;
  const auto code = [](const uint8_t* l, const float* c, int x) {
    return l[x] == kLabelValid ? PackedBlock(LoadWord(c + x)) : -1;
  };
  for (int y = 0; y + 1 < packed.rows; y += kDirectionRowStep) {
    const float* c0 = packed.ptr<float>(y);
    const float* c1 = packed.ptr<float>(y + 1);
    const uint8_t* l0 = label.ptr<uint8_t>(y);
    const uint8_t* l1 = label.ptr<uint8_t>(y + 1);
    for (int x = 0; x + 1 < packed.cols; ++x) {
      const int here = code(l0, c0, x);
      horizontal += IsEdge(here, code(l0, c0, x + 1)) ? 1 : 0;
      vertical += IsEdge(here, code(l1, c1, x)) ? 1 : 0;
    }
  }
  return horizontal >= vertical;
}

// Eight lanes of generic vectors (GCC's and Clang's; each clone lowers them to its own registers); comparisons
// give lanes of 0 or -1, and ?: selects lane by lane. __builtin_shufflevector (GCC 12, Clang) takes constant lane
// indices into its two inputs side by side.
constexpr int kLanes = 8;
using LaneFloats = float __attribute__((vector_size(4 * kLanes)));
using LaneInts = int32_t __attribute__((vector_size(4 * kLanes)));

// Loads lanes from unaligned memory (by pointer: returning vectors by value changes the baseline clone's ABI).
template <typename V, typename T>
STRIA_DECODE_INLINE void LoadLanes(const T* at, V* lanes) {
  std::memcpy(lanes, at, sizeof(V));
}

constexpr int kNoRunEnd = std::numeric_limits<int>::max();

// values[i] = max(values[0..i]) for values ≥ 0: log-step shifts within eight lanes, then the maximum carried
// from the lanes before.
STRIA_DECODE_INLINE void RunningMax(int* __restrict values, int n) {
  const LaneInts none = {};
  LaneInts carried = {};
  int i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    LaneInts v;
    LoadLanes(values + i, &v);
    LaneInts shifted = __builtin_shufflevector(none, v, 7, 8, 9, 10, 11, 12, 13, 14);
    v = v > shifted ? v : shifted;
    shifted = __builtin_shufflevector(none, v, 6, 7, 8, 9, 10, 11, 12, 13);
    v = v > shifted ? v : shifted;
    shifted = __builtin_shufflevector(none, v, 4, 5, 6, 7, 8, 9, 10, 11);
    v = v > shifted ? v : shifted;
    v = v > carried ? v : carried;
    carried = __builtin_shufflevector(v, v, 7, 7, 7, 7, 7, 7, 7, 7);
    std::memcpy(values + i, &v, sizeof(v));
  }
  int last = carried[0];
  for (; i < n; ++i) {
    last = Max(last, values[i]);
    values[i] = last;
  }
}

// values[i] = min(values[i..n-1]), the mirror image of RunningMax (with kNoRunEnd as the empty minimum).
STRIA_DECODE_INLINE void RunningMinFromRight(int* __restrict values, int n) {
  const LaneInts none = LaneInts{} + kNoRunEnd;
  LaneInts carried = none;
  int i = n;
  for (; i - kLanes >= 0; i -= kLanes) {
    LaneInts v;
    LoadLanes(values + i - kLanes, &v);
    LaneInts shifted = __builtin_shufflevector(v, none, 1, 2, 3, 4, 5, 6, 7, 8);
    v = v < shifted ? v : shifted;
    shifted = __builtin_shufflevector(v, none, 2, 3, 4, 5, 6, 7, 8, 9);
    v = v < shifted ? v : shifted;
    shifted = __builtin_shufflevector(v, none, 4, 5, 6, 7, 8, 9, 10, 11);
    v = v < shifted ? v : shifted;
    v = v < carried ? v : carried;
    carried = __builtin_shufflevector(v, v, 0, 0, 0, 0, 0, 0, 0, 0);
    std::memcpy(values + i - kLanes, &v, sizeof(v));
  }
  int next = carried[0];
  for (--i; i >= 0; --i) {
    next = Min(next, values[i]);
    values[i] = next;
  }
}

// The pixel pair of the edge that a run start key (LineSolver::CarryEdges) names, -1 for none; likewise for a run
// end key.
STRIA_DECODE_INLINE int RunStart(int key) { return (key & 1) != 0 ? (key >> 2) - 1 : -1; }
STRIA_DECODE_INLINE int RunEnd(int key) { return (key & 1) != 0 ? -1 : key >> 2; }

// Per pixel: the positions of the edges that open and close its run (from the run keys), position 0's where
// there is none. Unconditional loads and restrict parameters (GCC ignores restrict on the locals of a member
// function), so that GCC vectorises the loop.
STRIA_DECODE_INLINE void GatherEdgePositions(const int* __restrict left, const int* __restrict right,
                                             const float* __restrict edge_x, int n, float* __restrict left_x,
                                             float* __restrict right_x) {
  for (int i = 0; i < n; ++i) {
    const int start = left[i];
    const int end = right[i];
    left_x[i] = edge_x[Max((start >> 2) - 1, 0) & -(start & 1)];
    right_x[i] = edge_x[(end >> 2) & ((end & 1) - 1)];
  }
}

// LineSolver::Smooth for one width: h is the number of window steps m = 1, 2, ... whose pairs i − m and
// i + m − 1 are linked, all smaller ones being linked too; the weighted sum is formed in the order
// (h + 1)·value[i] + Σ_m (h + 1 − m)⁺·(value[i − m] + value[i + m]). link and value are padded by kSmoothing.
template <int kSmoothing>
STRIA_DECODE_INLINE void SmoothLine(const int* __restrict link, const float* __restrict value, int n,
                                    float* __restrict out) {
  for (int i = 0; i < n; ++i) {
    int h = 0;
    int linked = 1;
    for (int m = 1; m <= kSmoothing; ++m) {
      linked &= (link[i - m] != 0) & (link[i + m - 1] != 0);
      h += linked;
    }
    float sum = static_cast<float>(h + 1) * value[i];
    for (int m = 1; m <= kSmoothing; ++m) {
      sum += static_cast<float>(Max(h + 1 - m, 0)) * (value[i - m] + value[i + m]);
    }
    const float smoothed = sum / static_cast<float>((h + 1) * (h + 1));
    const float original = out[i];
    out[i] = h > 0 ? smoothed : original;
  }
}

// Turns one scanline of packed codes into coordinates (gray_decode.h). Every pass is a branch-free loop over
// per-pixel arrays, vectorised by GCC or written in GCC vector types: codes; edge crossings between neighbours;
// the edge that opens each pixel's run (a running maximum of run-start keys) and the one that closes it (a
// running minimum from the right); the line through them; for the compacted list of runs with an edge on one
// side only, the line through that edge and the next of its chain; a symmetric triangular smoothing over linked
// pixels. Buffers are reused from line to line. The results are those of the plain per-pixel formulas: the same
// float operations in the same order.
class LineSolver {
 public:
  LineSolver(const AxisFrames& axis, int smoothing, int max_length)
      : axis_(axis), smoothing_(smoothing), max_length_(max_length) {
    const size_t size = static_cast<size_t>(max_length) + 2 * kMaxSmoothing + 1;
    for (std::vector<float>* v : {&edge_x_, &edge_c_, &value_, &left_x_, &right_x_}) v->assign(size, 0.0f);
    for (std::vector<int>* v : {&codes_, &same_, &step_, &left_, &right_, &link_, &refined_, &one_sided_}) {
      v->assign(size, 0);
    }
    position_.resize(size);
    for (size_t i = 0; i < size; ++i) position_[i] = static_cast<float>(i);
  }

  // words and labels of the line's n pixels (contiguous); writes n coordinates (NaN where invalid) to out.
  STRIA_DECODE_INLINE void Solve(const uint32_t* words, const uint8_t* labels, int n, float* out) {
    STRIA_CHECK_LE(n, max_length_);
    FindEdges(words, labels, n);
    CarryEdges(n);
    Place(n, out);
    if (smoothing_ > 0) Smooth(n, out);
  }

 private:
  // codes (block, -1 where invalid), same (pixel i continues the run of i − 1) and, between pixels i and i + 1,
  // the edge's position along the line, its projector coordinate (NaN position where the pair is no edge) and
  // its code step (+1, -1; 0 where the pair is no edge).
  STRIA_DECODE_INLINE void FindEdges(const uint32_t* __restrict words, const uint8_t* __restrict labels, int n) {
    int* __restrict codes = codes_.data();
    int* __restrict same = same_.data();
    float* __restrict edge_x = edge_x_.data();
    float* __restrict edge_c = edge_c_.data();
    int* __restrict step = step_.data();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const int lowest = axis_.lowest_bit;
    for (int i = 0; i < n; ++i) codes[i] = labels[i] == kLabelValid ? PackedBlock(words[i]) : -1;
    codes[n] = -1;
    same[0] = 0;
    for (int i = 1; i <= n; ++i) same[i] = (codes[i] >= 0) & (codes[i] == codes[i - 1]);
    for (int i = 0; i + 1 < n; ++i) {
      const int c0 = codes[i];
      const int c1 = codes[i + 1];
      const bool up = c1 - c0 == 1;
      const bool edge = (c0 >= 0) & (c1 >= 0) & (up | (c0 - c1 == 1));
      // Growing codes: the boundary above pixel i's block is the one below pixel i + 1's, and vice versa.
      const float d0 = static_cast<float>(up ? PackedUp(words[i]) : PackedDown(words[i]));
      const float d1 = static_cast<float>(up ? PackedDown(words[i + 1]) : PackedUp(words[i + 1]));
      const float denominator = d0 - d1;
      const float crossing = Clamp(d0 / (denominator == 0 ? 1.0f : denominator), 0.0f, 1.0f);
      const float t = denominator == 0 ? 0.5f : crossing;
      edge_x[i] = edge ? static_cast<float>(i) + t : nan;
      edge_c[i] = static_cast<float>(Max(Max(c0, c1), 0) << lowest) - 0.5f;
      step[i] = edge ? c1 - c0 : 0;
    }
    edge_x[n - 1] = nan;
    edge_c[n - 1] = 0;
    step[n - 1] = 0;
  }

  // left_[i], right_[i]: keys of the edges that open and close pixel i's run (RunStart, RunEnd below). A run
  // start j is keyed 4j + 2·(the edge steps the code down) + 1 when an edge opens it, 4j when not, other pixels
  // 0: the running maximum of the keys is then the key of the last start at or before i. Likewise a run end j
  // is keyed 4j + 2·(the edge steps the code up) when an edge closes it, 4j + 1 when not, other pixels INT_MAX,
  // and the running minimum from the right is the key of the run's end. The scans run on eight lanes at a time.
  STRIA_DECODE_INLINE void CarryEdges(int n) {
    const int* __restrict same = same_.data();
    const int* __restrict step = step_.data();
    int* __restrict left = left_.data();
    int* __restrict right = right_.data();
    left[0] = 0;  // pixel 0: a start without an edge
    for (int i = 1; i < n; ++i) {
      const int edge = step[i - 1] != 0;
      left[i] = (4 * i + 2 * (step[i - 1] < 0) + edge) & -(same[i] ^ 1);
    }
    for (int i = 0; i < n; ++i) {  // same[n] = 0
      right[i] = same[i + 1] != 0 ? kNoRunEnd : 4 * i + 2 * (step[i] > 0) + (step[i] == 0);
    }
    RunningMax(left, n);
    RunningMinFromRight(right, n);
  }

  // The line through a pixel's two edges, clamped to its block; the block's centre where that line is missing
  // and no extrapolation applies; NaN where invalid. link_[i]: pixels i and i + 1 are both refined and their
  // codes differ by at most one (smoothing may cross the pair).
  STRIA_DECODE_INLINE void Place(int n, float* __restrict out) {
    const int* __restrict codes = codes_.data();
    const int* __restrict left = left_.data();
    const int* __restrict right = right_.data();
    const float* __restrict edge_x = edge_x_.data();
    const float* __restrict edge_c = edge_c_.data();
    const int* __restrict steps = step_.data();
    float* __restrict left_x = left_x_.data();
    float* __restrict right_x = right_x_.data();
    int* __restrict one_sided = one_sided_.data();
    const float* __restrict position = position_.data();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const int lowest_bit = axis_.lowest_bit;
    GatherEdgePositions(left, right, edge_x, n, left_x, right_x);
    // Runs with both edges (most pixels), eight pixels at a time in GCC vector types (GCC does not vectorise
    // this loop itself), then the remaining pixels with the same operations in the same order. The edges'
    // coordinates follow from the pixel's code and the edges' directions (edge_c, as FindEdges sets it).
    const int vector_end = n - n % kLanes;
    constexpr int32_t kNoSign = 0x7fffffff;  // |x| clears the sign bit, as std::abs does
    for (int i = 0; i < vector_end; i += kLanes) {
      LaneInts start, end, code;
      LaneFloats lx, rx, x;
      LoadLanes(left + i, &start);
      LoadLanes(right + i, &end);
      LoadLanes(codes + i, &code);
      LoadLanes(left_x + i, &lx);
      LoadLanes(right_x + i, &rx);
      LoadLanes(position + i, &x);
      const LaneInts has_left = (start & 1) != 0;
      const LaneInts has_right = (end & 1) == 0;
      const LaneInts block = code > 0 ? code : LaneInts{};  // invalid pixels (-1): any value, no UB shift
      const LaneFloats lc = __builtin_convertvector((block + ((start >> 1) & 1)) << lowest_bit, LaneFloats) - 0.5f;
      const LaneFloats rc = __builtin_convertvector((block + ((end >> 1) & 1)) << lowest_bit, LaneFloats) - 0.5f;
      const LaneFloats span = rx - lx;
      const LaneInts both =
          has_left & has_right & (reinterpret_cast<LaneFloats>(reinterpret_cast<LaneInts>(span) & kNoSign) > 1e-3f);
      const LaneFloats value = lc + (x - lx) * (rc - lc) / (both ? span : LaneFloats{} + 1.0f);
      const LaneFloats result = both ? value : LaneFloats{} + nan;
      const LaneInts needs_chain = (has_left | has_right) & ~both;
      std::memcpy(out + i, &result, sizeof(result));
      std::memcpy(one_sided + i, &needs_chain, sizeof(needs_chain));
    }
    for (int i = vector_end; i < n; ++i) {
      const bool has_left = (left[i] & 1) != 0;
      const bool has_right = (right[i] & 1) == 0;
      const float lx = left_x[i];
      const float rx = right_x[i];
      const int block = Max(codes[i], 0);
      const float lc = static_cast<float>((block + ((left[i] >> 1) & 1)) << lowest_bit) - 0.5f;
      const float rc = static_cast<float>((block + ((right[i] >> 1) & 1)) << lowest_bit) - 0.5f;
      const float span = rx - lx;
      const bool both = has_left & has_right & (std::abs(span) > 1e-3f);
      const float value = lc + (position[i] - lx) * (rc - lc) / (both ? span : 1.0f);
      out[i] = both ? value : nan;
      one_sided[i] = (has_left | has_right) & !both;
    }
    // A run with an edge on one side only (or two edges at one place): the line through that edge ("near") and
    // the next one of its chain ("far": on the far side of the neighbouring run, stepping the code the same
    // way). About a fifth of the pixels on the benchmark's input: their indices are compacted, then placed with
    // selects (which pixels need it varies irregularly along the line; branches would mispredict).
    int* __restrict list = one_sided;  // compacted in place: list[k] ≤ i
    int count = 0;
    for (int i = 0; i < n; ++i) {
      const int flagged = one_sided[i];
      list[count] = i;
      count += flagged != 0;
    }
    for (int k = 0; k < count; ++k) {
      const int i = list[k];
      const int l = RunStart(left[i]);
      const int r = RunEnd(right[i]);
      const int near = l >= 0 ? l : r;
      const int near0 = Max(near, 0);
      const int far_left = RunStart(left[near0]);
      const int far_right = RunEnd(right[near0 + 1]);
      const int far = l >= 0 ? far_left : far_right;
      const int far0 = Max(far, 0);
      const float near_x = edge_x[near0];
      const float near_c = edge_c[near0];
      const float far_x = edge_x[far0];
      const float far_c = edge_c[far0];
      const float outer_span = near_x - far_x;
      const bool chained = (near >= 0) & (far >= 0) & (std::abs(outer_span) > 1e-3f) & (steps[far0] == steps[near0]);
      const float value = near_c + (position[i] - near_x) * (near_c - far_c) / (chained ? outer_span : 1.0f);
      out[i] = chained ? value : nan;
    }
    const int lowest = axis_.lowest_bit;
    const int block_size = 1 << lowest;
    const int last_pixel = axis_.size - 1;
    int* __restrict refined = refined_.data();
    for (int i = 0; i < n; ++i) {
      const int c = codes[i];
      const int block_start = Max(c, 0) << lowest;  // c = -1 (invalid): any value, replaced by NaN
      const int block_end = Min(block_start + block_size - 1, last_pixel);
      const float clamped = Clamp(out[i], static_cast<float>(block_start) - 0.5f, static_cast<float>(block_end) + 0.5f);
      const float centre = 0.5f * static_cast<float>(block_start + block_end);
      const bool is_refined = (c >= 0) & !std::isnan(out[i]);
      refined[i] = is_refined;
      out[i] = c < 0 ? nan : (is_refined ? clamped : centre);
    }
    refined[n] = 0;
    int* __restrict link = link_.data() + kMaxSmoothing;  // padded for Smooth's windows
    for (int i = 0; i < n; ++i) {
      const int step = codes[i + 1] - codes[i];
      link[i] = refined[i] & refined[i + 1] & (step >= -1) & (step <= 1);
    }
  }

  // out[i] = Σ_{|m| ≤ h} (h + 1 − |m|) out[i + m] / (h + 1)², with h ≤ smoothing_ the largest half-width whose
  // window is linked throughout: exact where the coordinates are linear along the line. One pass per smoothing
  // width known at compile time (the loops over m unroll and the pixel loop vectorises).
  STRIA_DECODE_INLINE void Smooth(int n, float* __restrict out) {
    switch (smoothing_) {
      case 1: return SmoothWith<1>(n, out);
      case 2: return SmoothWith<2>(n, out);
      case 3: return SmoothWith<3>(n, out);
      case 4: return SmoothWith<4>(n, out);
      case 5: return SmoothWith<5>(n, out);
      case 6: return SmoothWith<6>(n, out);
      case 7: return SmoothWith<7>(n, out);
      default: return SmoothWith<kMaxSmoothing>(n, out);
    }
  }

  template <int kSmoothing>
  STRIA_DECODE_INLINE void SmoothWith(int n, float* __restrict out) {
    static_assert(kSmoothing >= 1 && kSmoothing <= kMaxSmoothing, "smoothing out of range");
    int* __restrict link = link_.data() + kMaxSmoothing;
    float* __restrict value = value_.data() + kMaxSmoothing;
    for (int m = 1; m <= kSmoothing; ++m) link[-m] = 0;
    for (int m = 0; m <= kSmoothing; ++m) link[n - 1 + m] = 0;
    for (int m = 1; m <= kSmoothing; ++m) value[-m] = value[n - 1 + m] = 0;
    for (int i = 0; i < n; ++i) value[i] = std::isnan(out[i]) ? 0.0f : out[i];
    SmoothLine<kSmoothing>(link, value, n, out);
  }

  const AxisFrames& axis_;
  const int smoothing_;
  const int max_length_;
  std::vector<int> codes_, same_;                    // per pixel (codes one past the line: -1)
  std::vector<float> edge_x_, edge_c_;               // per pixel pair
  std::vector<int> step_;                            // per pixel pair
  std::vector<int> left_, right_;                    // per pixel: keys of the run's opening, closing edge
  std::vector<int> link_, refined_;                  // per pixel (link_ offset by kMaxSmoothing: padding)
  std::vector<float> value_;                         // smoothing input, padded by kMaxSmoothing
  std::vector<float> left_x_, right_x_;              // per pixel: positions of its run's edges (gathered)
  std::vector<int> one_sided_;                       // per pixel: an edge, but not two usable ones
  std::vector<float> position_;                      // position_[i] = i
};

STRIA_DECODE_CLONES void SolveLine(LineSolver& solver, const uint32_t* words, const uint8_t* labels, int n,
                                   float* out) {
  solver.Solve(words, labels, n, out);
}

// Scanlines along camera rows.
void RefineRows(const AxisFrames& axis, int smoothing, int threads, const cv::Mat& label, cv::Mat* coordinate) {
  const int width = label.cols;
#pragma omp parallel num_threads(threads)
  {
    std::vector<uint32_t> words(static_cast<size_t>(width));
    std::vector<float> out(static_cast<size_t>(width));
    LineSolver solver(axis, smoothing, width);
#pragma omp for schedule(dynamic, kRowsPerTask)
    for (int y = 0; y < label.rows; ++y) {
      float* row = coordinate->ptr<float>(y);
      std::memcpy(words.data(), row, static_cast<size_t>(width) * sizeof(uint32_t));
      SolveLine(solver, words.data(), label.ptr<uint8_t>(y), width, out.data());
      std::memcpy(row, out.data(), static_cast<size_t>(width) * sizeof(float));
    }
  }
}

// Scanlines along camera columns, in bands of kBandColumns: the band is gathered row by row (contiguous
// reads) into column-major buffers, solved column by column, and scattered back.
void RefineColumns(const AxisFrames& axis, int smoothing, int threads, const cv::Mat& label, cv::Mat* coordinate) {
  const int width = label.cols;
  const int height = label.rows;
  const int bands = (width + kBandColumns - 1) / kBandColumns;
#pragma omp parallel num_threads(threads)
  {
    const size_t band_size = static_cast<size_t>(kBandColumns) * static_cast<size_t>(height);
    std::vector<uint32_t> words(band_size);
    std::vector<uint8_t> labels(band_size);
    std::vector<float> out(band_size);
    LineSolver solver(axis, smoothing, height);
#pragma omp for schedule(dynamic, 1)
    for (int band = 0; band < bands; ++band) {
      const int x0 = band * kBandColumns;
      const int columns = std::min(kBandColumns, width - x0);
      for (int y = 0; y < height; ++y) {
        const float* c = coordinate->ptr<float>(y) + x0;
        const uint8_t* l = label.ptr<uint8_t>(y) + x0;
        for (int b = 0; b < columns; ++b) {
          words[static_cast<size_t>(b) * height + y] = LoadWord(c + b);
          labels[static_cast<size_t>(b) * height + y] = l[b];
        }
      }
      for (int b = 0; b < columns; ++b) {
        const size_t offset = static_cast<size_t>(b) * height;
        SolveLine(solver, words.data() + offset, labels.data() + offset, height, out.data() + offset);
      }
      for (int y = 0; y < height; ++y) {
        float* c = coordinate->ptr<float>(y) + x0;
        for (int b = 0; b < columns; ++b) c[b] = out[static_cast<size_t>(b) * height + y];
      }
    }
  }
}

void SubpixelPass(const FrameRoles& roles, int smoothing, int threads, CodeMap* result) {
  for (int a = 0; a < 2; ++a) {
    const AxisFrames& axis = roles.axes[a];
    if (!axis.present) continue;
    cv::Mat* coordinate = a == 0 ? &result->u : &result->v;
    if (StripesCrossRows(*coordinate, result->label)) {
      RefineRows(axis, smoothing, threads, result->label, coordinate);
    } else {
      RefineColumns(axis, smoothing, threads, result->label, coordinate);
    }
  }
}

}  // namespace

std::string GrayDecodeOptions::Check() const {
  STRIA_CHECK_OPTION_GE(min_contrast, 0.0);
  STRIA_CHECK_OPTION_LT(min_contrast, 1.0);
  STRIA_CHECK_OPTION_GE(min_bit_margin, 0.0);
  STRIA_CHECK_OPTION_LT(min_bit_margin, 1.0);
  STRIA_CHECK_OPTION_GT(saturation, 0.0);
  STRIA_CHECK_OPTION_LE(saturation, 1.0);
  STRIA_CHECK_OPTION_GE(subpixel_smoothing, 0);
  STRIA_CHECK_OPTION_LE(subpixel_smoothing, kMaxSmoothing);
  STRIA_CHECK_OPTION_GE(robust_high_frequency_bits, 1);
  STRIA_CHECK_OPTION_LE(robust_high_frequency_bits, kMaxBitsPerAxis);
  STRIA_CHECK_OPTION_GE(projector_black_level, 0.0);
  STRIA_CHECK_OPTION_LT(projector_black_level, 1.0);
  STRIA_CHECK_OPTION_GE(min_direct, 0.0);
  STRIA_CHECK_OPTION_LT(min_direct, 1.0);
  STRIA_CHECK_OPTION_GE(threads, 0);
  return {};
}

CodeMap DecodeGray(const GrayCodeOptions& code, const std::vector<cv::Mat>& frames,
                   const GrayDecodeOptions& options) {
  CodeMap result;
  DecodeGray(code, frames, options, &result);
  return result;
}

void DecodeGray(const GrayCodeOptions& code, const std::vector<cv::Mat>& frames, const GrayDecodeOptions& options,
                CodeMap* result) {
  STRIA_CHECK(result != nullptr);
  const std::vector<GrayFrame> sequence = GrayCodeFrames(code);
  ThrowIfInvalid(options, "GrayDecodeOptions");
  if (options.robust_bits && !code.inverses) {
    ThrowInputError("GrayDecodeOptions", "robust_bits needs a Gray-code sequence with inverse patterns",
                    "Capture with inverses or set robust_bits to false");
  }
  STRIA_CHECK_EQ(frames.size(), sequence.size()) << "frames given for the Gray-code sequence";
  STRIA_CHECK(!frames[0].empty()) << "frame 0 is empty";
  const int type = frames[0].type();
  STRIA_CHECK(type == CV_8UC1 || type == CV_16UC1) << "frames must be CV_8UC1 or CV_16UC1, got type " << type;
  for (size_t i = 1; i < frames.size(); ++i) {
    STRIA_CHECK(frames[i].size() == frames[0].size() && frames[i].type() == type)
        << "frame " << i << " is " << frames[i].cols << "x" << frames[i].rows << " type " << frames[i].type()
        << ", frame 0 is " << frames[0].cols << "x" << frames[0].rows << " type " << type;
  }

  const FrameRoles roles = MakeFrameRoles(code, sequence, options.robust_high_frequency_bits);
  const bool eight_bit = type == CV_8UC1;
  const Thresholds thresholds = MakeThresholds(options, code.inverses, eight_bit ? 255 : 65535);
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();

  result->projector_width = code.projector_width;
  result->projector_height = code.projector_height;
  const cv::Size size = frames[0].size();
  if (code.columns) {
    CreateMap(size, CV_32FC1, &result->u);
  } else {
    result->u.release();
  }
  if (code.rows) {
    CreateMap(size, CV_32FC1, &result->v);
  } else {
    result->v.release();
  }
  CreateMap(size, CV_32FC1, &result->confidence);
  CreateMap(size, CV_8UC1, &result->label);
  if (eight_bit) {
    IntegerPass<uint8_t>(roles, thresholds, frames, threads, result);
  } else {
    IntegerPass<uint16_t>(roles, thresholds, frames, threads, result);
  }
  if (options.subpixel) SubpixelPass(roles, options.subpixel_smoothing, threads, result);
}

}  // namespace stria

