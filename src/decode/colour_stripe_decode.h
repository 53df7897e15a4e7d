// One-shot decoding of de Bruijn colour stripes (pattern/colour_stripes.h) after Zhang, Curless & Seitz,
// "Rapid shape acquisition using color structured light and multi-pass dynamic programming" (3DPVT 2002).
//
// "Transition j" below is boundary j of the layout (ColourStripeLayout::boundaries): the XOR transitions between
// neighbouring stripes without spacing, each stripe's left and right edge against its black gaps with spacing.
//
// Per camera row (the stripes are vertical in the projector, the baseline horizontal, so a row crosses them):
//  1. Edges. The image in linear fractions of full scale, I(x) = (red, green, blue). An edge lies between x and
//     x + 1 where |I(x + 1) - I(x)|² is the maximum within 2 pixels each side (ties to the left) and its signed
//     colour change e = I(x + 2) - I(x - 1) has a channel of at least min_edge_contrast.
//  2. Per-channel change q^ (the change in units of a full swing of the projector primary). Without colour
//     calibration q^ = e / max_c |e_c| (every transition turns at least one channel fully on or off, so the
//     largest channel change stands for a full swing: neutral surfaces need nothing else). With a ColourResponse
//     (the camera's response R to each projector primary at each pixel, measured from extra frames) q^ = R^-1 e,
//     which removes colour albedo and cross-talk.
//  3. Score of edge i against transition j with channel signs s in {-1, 0, +1}^3 (the paper's, alpha 0.2, beta
//     0.8): per channel s = +1: clamp((q^ - alpha) / (beta - alpha), -1, 1); s = -1: the same of -q^;
//     s = 0: clamp(1 - (|q^| - alpha) / (beta - alpha), -1, 1); the edge score is the minimum over channels.
//  4. Dynamic programming (pass 1): edges i (left to right) against transitions j (in projector order),
//     sigma(i, j) = max(sigma(i-1, j-1) + score(i, j), sigma(i-1, j), sigma(i, j-1)); backtracking gives a
//     monotone matching (the ordering assumption). That recursion scores a matching that skips transitions
//     between matched edges as high as the consecutive one (every edge whose colour change fits some later
//     transition scores alike), so Stria adds run_bonus to a match whose previous match is of the previous
//     transition (edges may be skipped between them: spurious edges of texture or noise): a second table of
//     alignments ending in a match of transition j carries the bonus. run_bonus = 0 is the paper's recursion.
//  5. Validation. Matches are cut into runs: consecutive matches whose transitions step by one and whose camera
//     gaps (between sub-pixel positions, step 8, from the edge's own signs; divided by the projector gap between
//     the two transitions' columns) change by at most a factor max_gap_ratio from one to the next (an edge at an
//     occlusion boundary is usually too near or too far), and with no edge between them of half their contrast
//     or more (a skipped strong edge means a skewed alignment). Runs shorter than min_run_edges are dropped
//     (default: the shortest unique window, max(n, ColourStripeLayout::unique_window); n without spacing).
//  6. Extra passes (up to num_passes in all): the DP again on the edges and transitions not in a kept run, in
//     their order: it recovers segments that the ordering assumption lost (an occluder before a wall shows its
//     stripes out of order). Their runs must be at least min_run_edges_extra long (default that + 1: among the
//     leftovers, short chance runs are likelier). A pass that keeps no new run ends the loop.
//  7. Vertical check: a kept edge needs an edge of the same transition within max_vertical_shift_px in the row
//     above or below (else it is dropped); one-row accidents do not survive.
//  8. Sub-pixel position: of f(x) = sum_c s_c I_c(x) (the transition's changing channels with their signs), the
//     vertex of the parabola through the logarithms of the three largest neighbouring differences f(x + 1) - f(x)
//     around the edge (a Gaussian-blurred step has a Gaussian derivative: exact for it at any phase against the
//     pixels; the linear mid-level crossing it replaced locked toward pixel boundaries by up to 0.13 px), then
//     (that is ColourSampling::kFull; a camera that sampled colour more coarsely than luma has other positions,
//     see ColourSampling), then averaged along the transition's chain over edge_smoothing_rows rows above and below (as the Gray decoder
//     smooths along its edge chains). The edge's projector column is u_j (ColourStripeLayout::boundaries).
//     Confidence: the edge's score, in (0, 1].
//
// The CodeMap: u at the pixel nearest each kept edge (u_j moved to the pixel centre along the slope between the
// edge and its run neighbour), and with `dense` also at every pixel between two neighbouring edges of one run
// (linear in x: a smooth surface between them). v is empty (column codes only: triangulate with the column plane).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "decode/code_map.h"
#include "pattern/colour_stripes.h"

namespace stria {

// How the camera sampled colour, which decides where a labelled edge is placed (step 8 above). The labels use the
// image's three channels whatever the sampling; only the sub-pixel position differs.
enum class ColourSampling {
  // Every channel at every pixel (the simulated rig, three-chip cameras): f = sum_c s_c I_c as in step 8.
  kFull,
  // YUYV 4:2:2 (luma per pixel, chroma per pixel pair, converted to BGR with the chroma repeated over the pair;
  // columns 2m and 2m + 1 form a pair): the chroma steps are 2-px plateaus. The fit below observes the BT.601
  // luma at each pixel and the chroma U, V of each pair's mean, by inverting the conversion (a pixel with a
  // channel at 0 or full scale, clipped by the conversion, gives no sample).
  kLumaChroma422,
  // A colour filter array (the 2x2 tile, row by row, V4L2's names: RGGB, BGGR (BA81), GRBG, GBRG), demosaiced by
  // interpolation, which leaves each site's own sample untouched: the fit observes those native samples of the
  // boundary's changing channels (red and blue lie on every other pixel of every other row; their interpolated
  // ramps would place the edge where the interpolation puts its corners).
  //
  // The fit (both): near a labelled edge between columns xi and xi + 1 of row y, each true channel is modelled as
  // a_c + B_c sum_e s_{e,c} Phi((x - x_e) / sigma) over the edge (x_e = x0, unknown) and the row's other labelled
  // edges whose steps reach the window (x_e fixed: stripes are a few pixels wide), s their channel signs, B_c a
  // channel's swing, Phi the normal integral; each observed signal has its own offset. Levenberg-Marquardt over
  // columns xi - 3 .. xi + 4 of rows y - 2 .. y + 2, from the Gaussian vertex (of the luma for YUYV). Boundaries
  // that change green fit sigma too; the others (red or blue only: too coarsely sampled for it) take the median
  // sigma of those; then every labelled edge is fitted again with sigma fixed and its neighbours at their fitted
  // positions. An edge whose window leaves the image or whose fit fails (too few samples, x0 moved more than
  // 1 px) loses its label.
  kBayerRggb,
  kBayerBggr,
  kBayerGrbg,
  kBayerGbrg,
};

// The sampling of a camera pixel format by its V4L2 fourcc, as sessions record it (camera.pixel_format): YUYV
// gives kLumaChroma422; RGGB, BA81, GRBG, GBRG and their 16-bit forms (RG16, BYR2, GR16, GB16) the Bayer tiles;
// anything else (empty: unknown or simulated; MJPG, whose chroma sampling the JPEG does not tell) kFull.
ColourSampling ColourSamplingOfPixelFormat(const std::string& fourcc);
const char* ColourSamplingName(ColourSampling sampling);  // "full", "luma-chroma-4:2:2", "bayer-RGGB", ...

struct ColourStripeDecodeOptions {
  double alpha = 0.2;               // score: a change below alpha (in full swings) counts as none
  double beta = 0.8;                // score: a change above beta counts as full; alpha < beta
  double min_edge_contrast = 0.05;  // an edge's largest channel change, fraction of full scale
  int num_passes = 3;               // DP passes (1 = the single-pass method)
  double run_bonus = 1.0;           // DP: added to a match that continues the previous one (0 = the paper's DP)
  double min_match_score = 0.1;     // DP: an edge matches a transition only with a higher score, in [-1, 1)
  int min_run_edges = 0;            // validation: shortest kept run of edges; 0 = the shortest unique window
  // The same for the extra passes, whose leftovers hold fewer true runs among more chances: 0 = that + 1.
  int min_run_edges_extra = 0;
  double max_gap_ratio = 1.5;       // validation: the largest change of camera gap between neighbouring edges
  bool vertical_check = true;       // validation: an edge needs the same transition in the row above or below
  double max_vertical_shift_px = 2.0;  // camera pixels
  // Sub-pixel positions are averaged (triangular weights) over this many rows above and below along the
  // transition's chain of edges (symmetric pairs only, so straight chains stay exact); 0 = none.
  int edge_smoothing_rows = 3;
  bool dense = false;               // CodeMap: also interpolate u between neighbouring edges of a run
  // The camera's colour sampling (above); stria reconstruct sets it from the session's camera.pixel_format.
  ColourSampling sampling = ColourSampling::kFull;
  // Calibrated scores: a pixel whose response matrix has |det| below this (a dark or colourless pixel) falls
  // back to the uncalibrated normalisation.
  double min_response_determinant = 1e-4;
  int threads = 0;                  // 0 = all cores

  std::string Check() const;
};

// The camera's colour response to the projector's primaries, per camera pixel.
struct ColourResponse {
  // CV_32FC(9): row-major 3x3 matrix R(c, p), camera channel c (red, green, blue) per unit of projector primary p
  // (red, green, blue), in fractions of full scale, the black frame subtracted.
  cv::Mat response;
};

// From camera images under the black, red, green and blue calibration frames (frames 2..5 of a colour-stripe
// sequence with calibration_frames; CV_8UC3 or CV_16UC3 BGR, one size). `where` names the source in errors.
ColourResponse EstimateColourResponse(const cv::Mat& black, const cv::Mat& red, const cv::Mat& green,
                                      const cv::Mat& blue, const std::string& where);

// One detected colour edge.
struct ColourEdge {
  int row = 0;
  float x = 0;              // sub-pixel camera column of the edge (pixel centres at integers)
  int transition = -1;      // matched transition j, -1 when unlabelled (unmatched or dropped by validation)
  float u = 0;              // projector column u_j of the transition (NaN when unlabelled)
  float score = 0;          // the score of its match (step 3), 0 when unmatched
  float confidence = 0;     // in [0, 1]; 0 when unlabelled
  int pass = 0;             // the DP pass that labelled it (1-based), 0 when unlabelled
  float change[3] = {0, 0, 0};  // signed change e (red, green, blue), fraction of full scale
};

struct ColourStripeDecodeResult {
  std::vector<ColourEdge> edges;  // every detected edge, row by row, left to right
  CodeMap codes;                  // u, confidence, label (CodeLabel) per camera pixel; no v
  int num_labelled = 0;           // edges with a transition
  std::vector<int> labelled_per_pass;  // edges labelled by pass 1, 2, ... (after validation)
};

// Decodes one camera image of the stripe frame (CV_8UC3 or CV_16UC3, BGR). `response` may be null (no colour
// calibration) or must be of the image's size. `expected_size`, when not empty, is the camera's size.
// Throws InputError naming `where` for a grey image (one channel, or three equal channels), a size other than
// expected_size, or invalid options.
ColourStripeDecodeResult DecodeColourStripes(const ColourStripeOptions& pattern, const cv::Mat& image,
                                             const ColourStripeDecodeOptions& options = {},
                                             const ColourResponse* response = nullptr,
                                             const std::string& where = "colour-stripe image",
                                             cv::Size expected_size = cv::Size());

// Evaluation against a true projector-u map (CV_32FC1 of the image's size, NaN where unknown; SimRig truth) and
// optionally a mask of lit pixels (CV_8UC1, non-zero where the projector lights the pixel; u of a shadowed pixel
// is not what it shows): the true u at a labelled edge is interpolated between its two pixels (the nearer one
// when they lie on different surfaces, |du| > 2 boundary pitches, or only one is lit); a label is right when
// |u_true - u_j| < pitch / 2 (pitch: ColourStripeLayout::BoundaryPitch, the stripe width without spacing).
struct ColourLabelStats {
  int detected = 0;   // edges detected
  int labelled = 0;   // edges with a label
  int evaluated = 0;  // labelled edges with a true u
  int correct = 0;
  int wrong = 0;
  double label_accuracy = 0;    // correct / evaluated (0 when none)
  double wrong_label_rate = 0;  // wrong / evaluated
};
ColourLabelStats EvaluateColourLabels(const ColourStripeOptions& pattern, const ColourStripeDecodeResult& result,
                                      const cv::Mat& true_u, const cv::Mat& lit = cv::Mat());

}  // namespace stria
