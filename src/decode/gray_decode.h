// Decoding Gray-code captures (pattern/gray_code.h) into a CodeMap.
//
// Integer pass. Per pixel and bit the decision is pattern > inverse (or, without inverses, pattern >
// (white + black) / 2, and the margin is 2·|pattern − (white + black) / 2| so that it is on the same scale as
// |pattern − inverse|). Without white and black frames, white and black are taken as the maximum and minimum
// over all bit frames of the pixel (a pixel sees every pair lit once, so max − min is its contrast). A pixel is
// kValid when white − black ≥ min_contrast, every bit's margin ≥ min_bit_margin, the code lies inside the
// projector and white < saturation. Labels are tested in this order: kSaturated, kLowContrast, kUncertainBit,
// kOutOfRange (code_map.h).
//   Edge bit: a pixel that straddles a stripe edge sees pattern ≈ inverse in the one bit that changes there, so
// the strict rule drops a band of pixels along every edge (SimRig plane at its defaults: coverage 94 % instead
// of 100 %).
// With `tolerate_edge_bit`, a single weak bit is accepted when it is exactly the bit that separates the pixel's
// code c from c − 1 or c + 1: either reading of it then gives c or its neighbour, so it can never cause an
// error above one code, and the sub-pixel pass places the pixel from the edge's zero crossing anyway. A weak
// bit anywhere else, or two weak bits, still make the pixel kUncertainBit. The tolerated bit is left out of
// the confidence.
//   With lowest_bit > 0 codes resolve blocks of 2^lowest_bit projector pixels; the integer coordinate is the
// block's centre (of the part inside the projector).
//
// Sub-pixel pass (`subpixel`). Per axis the scanline direction is chosen globally from the integer code map:
// camera rows when codes change between horizontal neighbours at least as often as between vertical ones (column
// codes on an ordinary rig), else camera columns. Along a scanline, where neighbouring valid pixels hold codes c
// and c ± 1, the edge between them (projector coordinate c + 0.5, or the block boundary) lies at the zero
// crossing of d = pattern − inverse of the one bit that differs, found by linear interpolation of d between the
// two pixels (d is kept per pixel for the two bits that can change at its block's ends, in 1/127 of white −
// black). Each valid pixel of a run of one code gets the coordinate on the line through the run's two edges.
// A run with an edge on one side only (at an invalid pixel or a code jump) is extrapolated along the line
// through that edge and the next edge of its chain (beyond the neighbouring run, stepping the code the same
// way); with no such pair it keeps its integer coordinate, as do runs with no edge at all. Codes that jump by
// more than one between neighbours are not edges (projector pixels smaller than camera pixels, depth
// discontinuities). Refined coordinates are clamped to the pixel's code block. Finally a symmetric triangular
// smoothing of half-width `subpixel_smoothing` pixels, shrunk so that its window never leaves a stretch of
// refined pixels whose codes step by at most one, averages the edge noise; it leaves linear coordinates exact.
//   Measured, u / v RMS against truth (gray_decode_test):
//   - synthetic affine map (0.8 projector px per camera px, 3° rotation, 4x4 area samples, blur 0.7 camera px,
//     1 % noise, 10 % ambient, 8 or 16 bit): 0.032 / 0.034 px (integer codes 0.29), no gross errors, coverage
//     100 %. Without smoothing 0.040 / 0.041; per-run least-squares lines through 2 to 4 edges on each side
//     measured 0.032-0.028 / 0.033-0.031 at several times the cost; a cubic zero crossing gained at most
//     0.003 px. Half of the error is the test's 4x4 sampling: with 12x12 samples 0.017 / 0.019 px.
//   - SimRig plane at its defaults (1280x1024 camera, noise 1 %, ambient 10 %, defocus 0.6 px): 0.011 / 0.013 px,
//     coverage 100 %, no gross errors (0.020 / 0.029 without smoothing).
//   At depth discontinuities and shadow edges (SimRig sphere, box, step, bunny scenes) 0.04-0.3 % of the decoded
// pixels are more than a pixel off: mixed pixels whose area mostly sees the other surface decode to that
// surface's code, with ordinary margins and confidences.
//
// Robust bits (`robust_bits`, needs inverses), after Xu & Aliaga 2007 as in Brown's scan3d-capture: from the
// `robust_high_frequency_bits` finest projected bits of every projected axis (pattern and inverse frames),
// Lmax and Lmin are the per-pixel maximum and minimum; L_d = (Lmax − Lmin) / (1 − b) and
// L_g = 2 (Lmin − b Lmax) / (1 − b²) with b = projector_black_level. A bit is uncertain when L_d < min_direct;
// otherwise it is decided as pattern > inverse when L_d > L_g, else only when pattern ≤ L_d and inverse ≥ L_g
// (0) or pattern ≥ L_g and inverse ≤ L_d (1), and uncertain otherwise. An uncertain bit whose margin is below
// min_bit_margin is a weak bit as above (a stripe edge); one with a larger margin (global light pulling the
// two apart the wrong way) makes the pixel kUncertainBit. The rule never reverses pattern > inverse; it only
// withholds decisions. Measured (gray_decode_test, global light up to twice the direct light, following the
// coarse stripes of a displaced region): plain decoding 47 % gross errors, robust 0.01 % at 30 % coverage; on
// captures without global light it keeps full coverage.
//
// Performance: one pass over the frames in tiles of 32768 pixels (accumulators in L2, written by the tile's first
// bits rather than cleared, up to four bits per pass over them; branch-free loops that GCC vectorises, the code
// resolution on 16-bit lanes; compiled for AVX-512, AVX2 and baseline x86-64 and picked at run time, OpenMP over
// tiles; each output pixel written once), then
// one pass over the code maps per axis (OpenMP over scanlines; per scanline branch-free passes, the run searches
// as vectorised running max/min scans, see gray_decode.cc). Nothing is allocated beyond the output maps and
// per-thread buffers under a megabyte; the maps are 2 MiB-aligned huge pages (first writes of fresh maps would
// otherwise cost a page fault per 4 KiB). bench/gray_decode_bench.cc measures it: 1920x1200, 46 frames, 2 threads
// of the project's VM, integer codes 5.3 ms before the tile changes of the third session (0.59 of the throughput of
// merely reading the frames, 81x OpenCV's getProjPixel), which cut the single-thread CPU time by a fifth;
// docs/results.md has the measured figures with and without sub-pixel refinement.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "decode/code_map.h"
#include "pattern/gray_code.h"

namespace stria {

struct GrayDecodeOptions {
  double min_contrast = 0.04;    // white − black, as a fraction of full scale (255 or 65535)
  double min_bit_margin = 0.01;  // |pattern − inverse|, as a fraction of full scale
  bool subpixel = true;          // refine from stripe edges (else integer codes: projector pixel centres)
  double saturation = 1.0;       // white ≥ this fraction of full scale is labelled kSaturated (1.0 = off)

  // Accept one weak bit when it is the bit that changes between the pixel's code and a neighbouring code
  // (the pixel sits on that stripe edge); see above. false = every bit must clear min_bit_margin.
  bool tolerate_edge_bit = true;
  // Sub-pixel: half-width, in edges, of the triangular smoothing of edge positions along their chain
  // (0 = interpolate between the raw zero crossings).
  int subpixel_smoothing = 3;

  // Robust bit classification under global (indirect) light, after Xu & Aliaga 2007: the direct and global
  // components of each pixel are estimated from the `robust_high_frequency_bits` finest projected bits, and
  // a bit is only decided when the direct part separates it from the global part.
  bool robust_bits = false;
  int robust_high_frequency_bits = 3;  // how many of the finest bits estimate L_direct, L_global (per axis)
  double projector_black_level = 0.0;  // b: light a black projector pixel still emits, fraction of white
  double min_direct = 0.02;            // L_direct below this (fraction of full scale) makes the bit uncertain

  int threads = 0;  // 0 = all cores (OpenMP)

  std::string Check() const;
};

// Decodes `frames` (one per pattern of the sequence, in sequence order: frames[i] shows GrayCodeFrames(code)[i]),
// all of one size and type, CV_8UC1 or CV_16UC1. Throws InternalError on a count, size or type mismatch (the
// session reader has already checked files), InputError when `code` or `options` are invalid or robust_bits is
// asked of a sequence without inverses. The result has u when the sequence has columns, v when it has rows.
CodeMap DecodeGray(const GrayCodeOptions& code, const std::vector<cv::Mat>& frames,
                   const GrayDecodeOptions& options = {});

// The same, into `result`: maps that already have the camera's size and type are overwritten in place (no
// allocation, for decoding view after view; shallow copies of them see the new values), others are allocated,
// and u or v is released when the sequence lacks its axis.
void DecodeGray(const GrayCodeOptions& code, const std::vector<cv::Mat>& frames, const GrayDecodeOptions& options,
                CodeMap* result);

}  // namespace stria
