#include "decode/colour_stripe_decode.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <omp.h>
#include <Eigen/Dense>
#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr int kNumSignPatterns = 27;  // {-1, 0, +1}^3
constexpr double kGreyChannelSpreadDn8 = 2.0;  // an image whose channels never differ by more (8-bit DN) is grey
constexpr int kGreyCheckStride = 7;
// An edge's squared gradient is the largest within this many pixels on each side: a blurred edge's ramp gives one
// edge, and stripes narrower than about 3 camera pixels cannot be decoded anyway.
constexpr int kSuppressionPx = 2;
// Validation: an edge skipped inside a run may have at most this fraction of its neighbours' contrast.
constexpr float kStrongSkipFraction = 0.5f;   // pixels sampled for the grey check, every 7th in each direction

int SignPattern(const int signs[3]) { return (signs[0] + 1) + 3 * (signs[1] + 1) + 9 * (signs[2] + 1); }

float ChannelScore(int sign, float q, float alpha, float beta) {
  const float span = beta - alpha;
  float value = 0;
  if (sign == 0) {
    value = 1 - (std::abs(q) - alpha) / span;
  } else {
    value = (sign * q - alpha) / span;
  }
  return std::clamp(value, -1.0f, 1.0f);
}

// A row of the image as linear (red, green, blue) fractions of full scale.
void LoadRow(const cv::Mat& image, int row, std::vector<Eigen::Vector3f>* out) {
  const int width = image.cols;
  out->resize(static_cast<size_t>(width));
  if (image.depth() == CV_8U) {
    const uint8_t* p = image.ptr<uint8_t>(row);
    constexpr float kScale = 1.0f / 255.0f;
    for (int x = 0; x < width; ++x, p += 3) (*out)[x] = Eigen::Vector3f(p[2], p[1], p[0]) * kScale;
  } else {
    const uint16_t* p = image.ptr<uint16_t>(row);
    constexpr float kScale = 1.0f / 65535.0f;
    for (int x = 0; x < width; ++x, p += 3) (*out)[x] = Eigen::Vector3f(p[2], p[1], p[0]) * kScale;
  }
}

void CheckColourImage(const cv::Mat& image, const std::string& where, const char* what) {
  if (image.empty()) ThrowInputError(where, std::string(what) + " is empty", "Give the camera image of the frame");
  if (image.channels() != 3 || (image.depth() != CV_8U && image.depth() != CV_16U)) {
    ThrowInputError(where,
                    std::string(what) + " has " + std::to_string(image.channels()) +
                        " channel(s); colour stripes need an 8- or 16-bit 3-channel (BGR) camera image",
                    "Record colour-stripe sessions with a colour camera (camera.channels 3)");
  }
}

// True when no sampled pixel's channels differ by more than kGreyChannelSpreadDn8.
bool LooksGrey(const cv::Mat& image) {
  const double limit = kGreyChannelSpreadDn8 * (image.depth() == CV_8U ? 1.0 : 257.0);
  for (int y = 0; y < image.rows; y += kGreyCheckStride) {
    for (int x = 0; x < image.cols; x += kGreyCheckStride) {
      double b = 0, g = 0, r = 0;
      if (image.depth() == CV_8U) {
        const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
        b = p[0], g = p[1], r = p[2];
      } else {
        const cv::Vec3w p = image.at<cv::Vec3w>(y, x);
        b = p[0], g = p[1], r = p[2];
      }
      if (std::max({std::abs(b - g), std::abs(g - r), std::abs(b - r)}) > limit) return false;
    }
  }
  return true;
}

struct RowEdge {
  int xi = 0;            // the edge lies between xi and xi + 1
  float x = 0;           // sub-pixel position from the observed signs
  float contrast = 0;    // largest channel change
  Eigen::Vector3f e;     // signed change
  Eigen::Vector3f q;     // per-channel change in full swings
};

// The DP of one pass over edges `ids` (ascending indices into the row's edges) and transitions `trans`
// (ascending); appends (edge, transition, score) matches in ascending order.
struct Match {
  int edge;
  int transition;
  float score;
};

// Per DP cell: the best alignment overall (S), the best ending in a match of (i, j) (M), and the best whose last
// match uses transition j with an edge <= i (T). M(i, j) = score(i, j) + max(S(i-1, j-1), T(i-1, j-1) + bonus):
// a match that continues the previous one (next transition, any edges skipped between) earns `bonus`.
struct DpTables {
  std::vector<float> s, m, t;
  std::vector<uint8_t> choice;  // bits 0-1: S from M (0), up (1), left (2); bit 2: M from T; bit 3: T from M
};

void Align(const std::vector<int>& ids, const std::vector<int>& trans, const std::vector<float>& scores,
           const std::vector<int>& pattern_of_transition, float bonus, float min_score, DpTables* dp, std::vector<Match>* matches) {
  constexpr float kNone = -1e30f;
  const size_t m = ids.size();
  const size_t t = trans.size();
  const size_t stride = t + 1;
  const size_t cells = (m + 1) * stride;
  dp->s.assign(cells, 0.0f);
  dp->m.assign(cells, kNone);
  dp->t.assign(cells, kNone);
  dp->choice.assign(cells, 0);
  for (size_t i = 1; i <= m; ++i) {
    const float* edge_scores = &scores[static_cast<size_t>(ids[i - 1]) * kNumSignPatterns];
    for (size_t j = 1; j <= t; ++j) {
      const size_t here = i * stride + j;
      const size_t diagonal = here - stride - 1;
      uint8_t choice = 0;
      const float from_s = dp->s[diagonal];
      const float from_t = dp->t[diagonal] + bonus;
      const float score = edge_scores[pattern_of_transition[static_cast<size_t>(trans[j - 1])]];
      float match = kNone;  // only edges that fit the transition match
      if (score > min_score) {
        match = score + from_s;
        if (from_t > from_s) {
          match = score + from_t;
          choice |= 4;
        }
      }
      dp->m[here] = match;
      float best_t = dp->t[here - stride];
      if (match > best_t) {
        best_t = match;
        choice |= 8;
      }
      dp->t[here] = best_t;
      const float up = dp->s[here - stride];
      const float left = dp->s[here - 1];
      float best = match;
      if (up >= best) {
        best = up;
        choice = static_cast<uint8_t>((choice & ~3) | 1);
      }
      if (left > best) {
        best = left;
        choice = static_cast<uint8_t>((choice & ~3) | 2);
      }
      dp->s[here] = best;
      dp->choice[here] = choice;
    }
  }
  std::vector<Match> reversed;
  enum class State { kS, kM, kT } state = State::kS;
  size_t i = m, j = t;
  while (i > 0 && j > 0) {
    const size_t here = i * stride + j;
    const uint8_t choice = dp->choice[here];
    if (state == State::kS) {
      const int from = choice & 3;
      if (from == 1) {
        --i;
      } else if (from == 2) {
        --j;
      } else {
        state = State::kM;
      }
    } else if (state == State::kM) {
      const int edge = ids[i - 1];
      const int transition = trans[j - 1];
      reversed.push_back({edge, transition,
                          scores[static_cast<size_t>(edge) * kNumSignPatterns +
                                 static_cast<size_t>(pattern_of_transition[static_cast<size_t>(transition)])]});
      state = (choice & 4) ? State::kT : State::kS;
      --i;
      --j;
    } else {
      if (choice & 8) {
        state = State::kM;
      } else {
        --i;
      }
    }
  }
  matches->assign(reversed.rbegin(), reversed.rend());
}

// Keeps the matches that form runs of at least `min_run` (transitions stepping by one, camera gaps per projector
// pixel changing by at most max_gap_ratio between neighbours). Where two neighbouring gaps disagree, the odd one is the one the
// next gap does not confirm: an edge at an occlusion or shadow boundary is cut off the run, not the run at it.
std::vector<Match> KeepRuns(const std::vector<Match>& matches, const std::vector<RowEdge>& edges,
                            const std::vector<double>& column_of_transition, int min_run, double max_gap_ratio) {
  std::vector<Match> kept;
  size_t start = 0;
  const auto flush = [&](size_t end) {
    if (static_cast<int>(end - start) >= min_run) kept.insert(kept.end(), matches.begin() + start, matches.begin() + end);
    start = end;
  };
  const auto x = [&](size_t k) { return static_cast<double>(edges[static_cast<size_t>(matches[k].edge)].x); };
  const auto u = [&](size_t k) { return column_of_transition[static_cast<size_t>(matches[k].transition)]; };
  // Camera pixels per projector pixel between matches k - 1 and k (the gap, normalised by the projected one).
  const auto gap_of = [&](size_t k) { return (x(k) - x(k - 1)) / (u(k) - u(k - 1)); };
  const auto consistent = [&](double a, double b) { return a <= max_gap_ratio * b && b <= max_gap_ratio * a; };
  for (size_t k = 1; k < matches.size(); ++k) {
    if (matches[k].transition != matches[k - 1].transition + 1) {
      flush(k);
      continue;
    }
    // A strong edge skipped between two neighbours of a run breaks it (a spurious edge is weaker than both).
    const float weaker = std::min(edges[static_cast<size_t>(matches[k - 1].edge)].contrast,
                                  edges[static_cast<size_t>(matches[k].edge)].contrast);
    bool strong_skip = false;
    for (int i = matches[k - 1].edge + 1; i < matches[k].edge && !strong_skip; ++i) {
      strong_skip = edges[static_cast<size_t>(i)].contrast >= kStrongSkipFraction * weaker;
    }
    if (strong_skip) {
      flush(k);
      continue;
    }
    if (k - start < 2) continue;
    const double gap = gap_of(k);
    const double previous = gap_of(k - 1);
    if (consistent(gap, previous)) continue;
    const bool next_confirms = k + 1 < matches.size() && matches[k + 1].transition == matches[k].transition + 1 &&
                               consistent(gap_of(k + 1), gap);
    // The earlier gap is odd: cut before k - 1 (when it was the run's only gap, its first edge goes alone).
    flush(next_confirms ? k - 1 : k);
  }
  flush(matches.size());
  return kept;
}

// Per camera row, the camera column of the labelled edge of each transition (NaN where the row has none).
std::vector<std::vector<float>> EdgeColumnsByTransition(const std::vector<std::vector<ColourEdge>>& rows,
                                                        int num_transitions, int threads) {
  const int height = static_cast<int>(rows.size());
  std::vector<std::vector<float>> column_of(static_cast<size_t>(height));
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int y = 0; y < height; ++y) {
    std::vector<float>& columns = column_of[static_cast<size_t>(y)];
    columns.assign(static_cast<size_t>(num_transitions), std::numeric_limits<float>::quiet_NaN());
    for (const ColourEdge& edge : rows[static_cast<size_t>(y)]) {
      if (edge.transition >= 0) columns[static_cast<size_t>(edge.transition)] = edge.x;
    }
  }
  return column_of;
}

// The sub-pixel edge of f = sum_c s_c I_c (the channels that change, with their signs) near the gap between xi
// and xi + 1: a blurred step (a Gaussian point spread) has a Gaussian derivative, so the vertex of the parabola
// through the logarithms of f's three largest neighbouring differences is its centre (exact for a Gaussian
// profile, whatever the edge's phase against the pixels; a crossing interpolated linearly between two pixels
// locks toward the pixel boundary, by up to 0.13 px on the simulated rig).
float SubpixelPosition(const std::vector<Eigen::Vector3f>& row, int xi, const int signs[3]) {
  const Eigen::Vector3f s(static_cast<float>(signs[0]), static_cast<float>(signs[1]), static_cast<float>(signs[2]));
  const int width = static_cast<int>(row.size());
  const auto f = [&](int x) { return s.dot(row[static_cast<size_t>(std::clamp(x, 0, width - 1))]); };
  const auto g = [&](int x) { return f(x + 1) - f(x); };  // the difference at x + 0.5
  int best = xi;
  for (const int x : {xi - 1, xi + 1}) {
    if (g(x) > g(best)) best = x;
  }
  const float centre = g(best);
  if (!(centre > 0)) return static_cast<float>(xi) + 0.5f;
  const float floor = 1e-3f * centre;  // a neighbour at or below zero (the profile's foot or noise)
  const float before = std::log(std::max(g(best - 1), floor));
  const float here = std::log(centre);
  const float after = std::log(std::max(g(best + 1), floor));
  const float curvature = before - 2 * here + after;
  float offset = 0;
  if (curvature < 0) offset = std::clamp(0.5f * (before - after) / curvature, -0.5f, 0.5f);
  return static_cast<float>(best) + 0.5f + offset;
}

}  // namespace

std::string ColourStripeDecodeOptions::Check() const {
  STRIA_CHECK_OPTION_GE(alpha, 0.0);
  STRIA_CHECK_OPTION_GT(beta, alpha);
  STRIA_CHECK_OPTION_LE(beta, 1.0);
  STRIA_CHECK_OPTION_GT(min_edge_contrast, 0.0);
  STRIA_CHECK_OPTION_LT(min_edge_contrast, 1.0);
  STRIA_CHECK_OPTION_GE(num_passes, 1);
  STRIA_CHECK_OPTION_GE(run_bonus, 0.0);
  STRIA_CHECK_OPTION_GE(min_match_score, -1.0);
  STRIA_CHECK_OPTION_LT(min_match_score, 1.0);
  STRIA_CHECK_OPTION_GE(min_run_edges, 0);
  STRIA_CHECK_OPTION_GE(min_run_edges_extra, 0);
  STRIA_CHECK_OPTION_GE(max_gap_ratio, 1.0);
  STRIA_CHECK_OPTION_GE(max_vertical_shift_px, 0.0);
  STRIA_CHECK_OPTION_GE(edge_smoothing_rows, 0);
  STRIA_CHECK_OPTION_GE(min_response_determinant, 0.0);
  STRIA_CHECK_OPTION_GE(threads, 0);
  return {};
}

ColourResponse EstimateColourResponse(const cv::Mat& black, const cv::Mat& red, const cv::Mat& green,
                                      const cv::Mat& blue, const std::string& where) {
  const cv::Mat* primaries[3] = {&red, &green, &blue};
  CheckColourImage(black, where, "the black frame");
  const char* names[3] = {"the red frame", "the green frame", "the blue frame"};
  for (int p = 0; p < 3; ++p) {
    CheckColourImage(*primaries[p], where, names[p]);
    if (primaries[p]->size() != black.size() || primaries[p]->type() != black.type()) {
      ThrowInputError(where, std::string(names[p]) + " differs in size or type from the black frame",
                      "Give calibration frames of one camera");
    }
  }
  ColourResponse result;
  result.response.create(black.rows, black.cols, CV_32FC(9));
  std::vector<Eigen::Vector3f> dark, lit[3];
  for (int y = 0; y < black.rows; ++y) {
    LoadRow(black, y, &dark);
    for (int p = 0; p < 3; ++p) LoadRow(*primaries[p], y, &lit[p]);
    float* out = result.response.ptr<float>(y);
    for (int x = 0; x < black.cols; ++x, out += 9) {
      for (int p = 0; p < 3; ++p) {
        const Eigen::Vector3f column = lit[p][static_cast<size_t>(x)] - dark[static_cast<size_t>(x)];
        for (int c = 0; c < 3; ++c) out[3 * c + p] = column[c];
      }
    }
  }
  return result;
}

ColourStripeDecodeResult DecodeColourStripes(const ColourStripeOptions& pattern, const cv::Mat& image,
                                             const ColourStripeDecodeOptions& options,
                                             const ColourResponse* response, const std::string& where,
                                             cv::Size expected_size) {
  ThrowIfInvalid(options, "ColourStripeDecodeOptions");
  CheckColourImage(image, where, "the image");
  if (!expected_size.empty() && image.size() != expected_size) {
    ThrowInputError(where,
                    "the image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                        " but the camera is " + std::to_string(expected_size.width) + "x" +
                        std::to_string(expected_size.height),
                    "Give a frame of this session's camera");
  }
  if (LooksGrey(image)) {
    ThrowInputError(where, "the image is grey (its three channels are equal)",
                    "Colour stripes need a colour camera image; record with camera.channels 3 and a colour sensor");
  }
  if (response != nullptr) {
    STRIA_CHECK(response->response.type() == CV_32FC(9) && response->response.size() == image.size())
        << "colour response of another size or type";
  }
  const ColourStripeLayout layout = MakeColourStripeLayout(pattern);
  // The labelled boundaries (the transitions without spacing; stripe edges with it): "transitions" below.
  const int num_transitions = layout.NumBoundaries();
  std::vector<int> pattern_of_transition(static_cast<size_t>(num_transitions));
  std::vector<double> column_of_transition(static_cast<size_t>(num_transitions));
  for (int j = 0; j < num_transitions; ++j) {
    const ColourStripeBoundary& boundary = layout.boundaries[static_cast<size_t>(j)];
    pattern_of_transition[static_cast<size_t>(j)] = SignPattern(boundary.signs);
    column_of_transition[static_cast<size_t>(j)] = boundary.column;
  }
  const int shortest_unique = std::max(pattern.n, layout.unique_window);
  const int min_run = options.min_run_edges > 0 ? options.min_run_edges : shortest_unique;
  const int min_run_extra = options.min_run_edges_extra > 0 ? options.min_run_edges_extra : shortest_unique + 1;
  const float alpha = static_cast<float>(options.alpha);
  const float beta = static_cast<float>(options.beta);
  const float min_contrast = static_cast<float>(options.min_edge_contrast);
  const float run_bonus = static_cast<float>(options.run_bonus);
  const float min_score = static_cast<float>(options.min_match_score);
  const int width = image.cols;
  const int height = image.rows;

  std::vector<std::vector<ColourEdge>> rows(static_cast<size_t>(height));
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
#pragma omp parallel num_threads(threads)
  {
    std::vector<Eigen::Vector3f> pixels;
    std::vector<float> gradient;
    std::vector<RowEdge> edges;
    std::vector<float> scores;
    DpTables dp;
    std::vector<Match> matches;
    std::vector<int> ids, trans;
#pragma omp for schedule(dynamic, 8)
    for (int y = 0; y < height; ++y) {
      LoadRow(image, y, &pixels);
      edges.clear();
      // 1. Edges: maxima of the squared gradient over +-kSuppressionPx with enough contrast.
      gradient.resize(static_cast<size_t>(std::max(width - 1, 0)));
      for (int x = 0; x + 1 < width; ++x) {
        gradient[static_cast<size_t>(x)] =
            (pixels[static_cast<size_t>(x) + 1] - pixels[static_cast<size_t>(x)]).squaredNorm();
      }
      for (int x = 1; x + 2 < width; ++x) {
        const float current = gradient[static_cast<size_t>(x)];
        bool maximum = current > 0;
        for (int k = 1; k <= kSuppressionPx && maximum; ++k) {
          if (x - k >= 0) maximum &= current >= gradient[static_cast<size_t>(x - k)];
          if (x + k + 1 < width) maximum &= current > gradient[static_cast<size_t>(x + k)];
        }
        if (maximum) {
          const Eigen::Vector3f e = pixels[static_cast<size_t>(x) + 2] - pixels[static_cast<size_t>(x) - 1];
          const float largest = e.cwiseAbs().maxCoeff();
          if (largest >= min_contrast) {
            RowEdge edge;
            edge.xi = x;
            edge.e = e;
            edge.q = e / largest;
            edge.contrast = largest;
            if (response != nullptr) {
              const float* r0 = response->response.ptr<float>(y) + 9 * x;
              Eigen::Matrix3f r;
              for (int k = 0; k < 9; ++k) r(k / 3, k % 3) = 0.5f * (r0[k] + r0[k + 9]);
              const float determinant = r.determinant();
              if (std::abs(static_cast<double>(determinant)) >= options.min_response_determinant) edge.q = r.inverse() * e;
            }
            int observed[3];
            for (int c = 0; c < 3; ++c) observed[c] = edge.q[c] > 0.5f ? 1 : (edge.q[c] < -0.5f ? -1 : 0);
            edge.x = SubpixelPosition(pixels, x, observed);
            edges.push_back(edge);
          }
        }
      }
      // 2-3. Scores per sign pattern.
      const size_t m = edges.size();
      scores.assign(m * kNumSignPatterns, -1.0f);
      for (size_t i = 0; i < m; ++i) {
        for (int p = 0; p < kNumSignPatterns; ++p) {
          const int s[3] = {p % 3 - 1, (p / 3) % 3 - 1, p / 9 - 1};
          float score = 1.0f;
          for (int c = 0; c < 3; ++c) score = std::min(score, ChannelScore(s[c], edges[i].q[c], alpha, beta));
          scores[i * kNumSignPatterns + static_cast<size_t>(p)] = score;
        }
      }
      // 4-6. Passes of DP and run validation on what is left.
      std::vector<int> edge_transition(m, -1), edge_pass(m, 0);
      std::vector<float> edge_score(m, 0.0f);
      std::vector<char> transition_used(static_cast<size_t>(num_transitions), 0);
      for (int pass = 0; pass < options.num_passes; ++pass) {
        ids.clear();
        trans.clear();
        for (size_t i = 0; i < m; ++i) {
          if (edge_transition[i] < 0) ids.push_back(static_cast<int>(i));
        }
        for (int j = 0; j < num_transitions; ++j) {
          if (!transition_used[static_cast<size_t>(j)]) trans.push_back(j);
        }
        if (ids.empty() || trans.empty()) break;
        Align(ids, trans, scores, pattern_of_transition, run_bonus, min_score, &dp, &matches);
        const std::vector<Match> kept =
            KeepRuns(matches, edges, column_of_transition, pass == 0 ? min_run : min_run_extra, options.max_gap_ratio);
        if (kept.empty()) break;
        for (const Match& match : kept) {
          edge_transition[static_cast<size_t>(match.edge)] = match.transition;
          edge_score[static_cast<size_t>(match.edge)] = match.score;
          edge_pass[static_cast<size_t>(match.edge)] = pass + 1;
          transition_used[static_cast<size_t>(match.transition)] = 1;
        }
      }
      // 8. Output edges with sub-pixel positions.
      std::vector<ColourEdge>& out = rows[static_cast<size_t>(y)];
      out.resize(m);
      for (size_t i = 0; i < m; ++i) {
        ColourEdge& edge = out[i];
        edge.row = y;
        for (int c = 0; c < 3; ++c) edge.change[c] = edges[i].e[c];
        const int j = edge_transition[i];
        if (j >= 0) {
          edge.transition = j;
          edge.u = static_cast<float>(column_of_transition[static_cast<size_t>(j)]);
          edge.score = edge_score[i];
          edge.confidence = std::clamp(edge_score[i], 0.0f, 1.0f);
          edge.pass = edge_pass[i];
          edge.x = SubpixelPosition(pixels, edges[i].xi, layout.boundaries[static_cast<size_t>(j)].signs);
        } else {
          edge.u = std::numeric_limits<float>::quiet_NaN();
          edge.x = static_cast<float>(edges[i].xi) + 0.5f;
        }
      }
    }
  }

  // 7. Vertical check: the same transition near the same column in the row above or below.
  if (options.vertical_check) {
    const std::vector<std::vector<float>> column_of = EdgeColumnsByTransition(rows, num_transitions, threads);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float shift = static_cast<float>(options.max_vertical_shift_px);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int y = 0; y < height; ++y) {
      for (ColourEdge& edge : rows[static_cast<size_t>(y)]) {
        if (edge.transition < 0) continue;
        bool supported = false;
        for (const int other : {y - 1, y + 1}) {
          if (other < 0 || other >= height) continue;
          const float x = column_of[static_cast<size_t>(other)][static_cast<size_t>(edge.transition)];
          supported |= std::abs(x - edge.x) <= shift;  // false for NaN
        }
        if (!supported) {
          edge.transition = -1;
          edge.u = nan;
          edge.score = edge.confidence = 0;
          edge.pass = -edge.pass;  // remembered as dropped (negative) until the CodeMap is written
        }
      }
    }
  }

  // Smoothing of sub-pixel positions along each transition's chain of edges in neighbouring rows.
  if (options.edge_smoothing_rows > 0) {
    const int half = options.edge_smoothing_rows;
    const std::vector<std::vector<float>> column_of = EdgeColumnsByTransition(rows, num_transitions, threads);
    const float shift = static_cast<float>(options.max_vertical_shift_px);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int y = 0; y < height; ++y) {
      for (ColourEdge& edge : rows[static_cast<size_t>(y)]) {
        if (edge.transition < 0) continue;
        // Symmetric: a row pair (y - d, y + d) counts only when both continue the chain, so that a straight
        // chain keeps its position exactly.
        float sum = static_cast<float>(half + 1) * edge.x;
        float weight = static_cast<float>(half + 1);
        float last_up = edge.x, last_down = edge.x;
        for (int d = 1; d <= half; ++d) {
          if (y - d < 0 || y + d >= height) break;
          const float up = column_of[static_cast<size_t>(y - d)][static_cast<size_t>(edge.transition)];
          const float down = column_of[static_cast<size_t>(y + d)][static_cast<size_t>(edge.transition)];
          if (!(std::abs(up - last_up) <= shift && std::abs(down - last_down) <= shift)) break;
          const float w = static_cast<float>(half + 1 - d);
          sum += w * (up + down);
          weight += 2 * w;
          last_up = up;
          last_down = down;
        }
        edge.x = sum / weight;
      }
    }
  }

  // The CodeMap.
  ColourStripeDecodeResult result;
  CodeMap& codes = result.codes;
  codes.projector_width = pattern.projector_width;
  codes.projector_height = pattern.projector_height;
  codes.u.create(height, width, CV_32FC1);
  codes.u.setTo(std::numeric_limits<float>::quiet_NaN());
  codes.confidence = cv::Mat::zeros(height, width, CV_32FC1);
  codes.label.create(height, width, CV_8UC1);
  codes.label.setTo(static_cast<int>(CodeLabel::kLowContrast));
  result.labelled_per_pass.assign(static_cast<size_t>(options.num_passes), 0);
  for (int y = 0; y < height; ++y) {
    std::vector<ColourEdge>& row = rows[static_cast<size_t>(y)];
    float* u = codes.u.ptr<float>(y);
    float* confidence = codes.confidence.ptr<float>(y);
    uint8_t* label = codes.label.ptr<uint8_t>(y);
    // Labelled edges in this row, left to right.
    std::vector<const ColourEdge*> labelled;
    for (ColourEdge& edge : row) {
      const int pixel = std::clamp(static_cast<int>(std::lround(edge.x)), 0, width - 1);
      if (edge.transition >= 0) {
        labelled.push_back(&edge);
        ++result.labelled_per_pass[static_cast<size_t>(edge.pass - 1)];
      } else if (edge.pass < 0) {
        edge.pass = 0;
        if (label[pixel] != static_cast<uint8_t>(CodeLabel::kValid)) {
          label[pixel] = static_cast<uint8_t>(CodeLabel::kInconsistent);
        }
      }
    }
    std::sort(labelled.begin(), labelled.end(), [](const ColourEdge* a, const ColourEdge* b) { return a->x < b->x; });
    result.num_labelled += static_cast<int>(labelled.size());
    for (size_t k = 0; k < labelled.size(); ++k) {
      const ColourEdge& edge = *labelled[k];
      // The slope du/dx from the run neighbour (the next edge of the next transition, or the previous).
      float slope = 0;
      const ColourEdge* next = k + 1 < labelled.size() ? labelled[k + 1] : nullptr;
      const ColourEdge* before = k > 0 ? labelled[k - 1] : nullptr;
      if (next != nullptr && next->transition == edge.transition + 1 && next->x > edge.x) {
        slope = (next->u - edge.u) / (next->x - edge.x);
      } else if (before != nullptr && before->transition == edge.transition - 1 && before->x < edge.x) {
        slope = (edge.u - before->u) / (edge.x - before->x);
      }
      const int pixel = static_cast<int>(std::lround(edge.x));
      if (pixel >= 0 && pixel < width && edge.confidence > confidence[pixel]) {
        u[pixel] = edge.u + (static_cast<float>(pixel) - edge.x) * slope;
        confidence[pixel] = edge.confidence;
        label[pixel] = static_cast<uint8_t>(CodeLabel::kValid);
      }
      if (options.dense && next != nullptr && next->transition == edge.transition + 1 && next->x > edge.x) {
        const float weakest = std::min(edge.confidence, next->confidence);
        for (int x = pixel + 1; x < static_cast<int>(std::lround(next->x)) && x < width; ++x) {
          if (x < 0) continue;
          u[x] = edge.u + (static_cast<float>(x) - edge.x) * slope;
          confidence[x] = weakest;
          label[x] = static_cast<uint8_t>(CodeLabel::kValid);
        }
      }
    }
    result.edges.insert(result.edges.end(), row.begin(), row.end());
  }
  return result;
}

ColourLabelStats EvaluateColourLabels(const ColourStripeOptions& pattern, const ColourStripeDecodeResult& result,
                                      const cv::Mat& true_u, const cv::Mat& lit) {
  STRIA_CHECK_EQ(true_u.type(), CV_32FC1);
  STRIA_CHECK(lit.empty() || (lit.type() == CV_8UC1 && lit.size() == true_u.size()));
  const auto truth_at = [&](int row, int x) {
    if (!lit.empty() && lit.at<uint8_t>(row, x) == 0) return std::numeric_limits<double>::quiet_NaN();
    return static_cast<double>(true_u.at<float>(row, x));
  };
  ColourLabelStats stats;
  const double width = MakeColourStripeLayout(pattern).BoundaryPitch();
  for (const ColourEdge& edge : result.edges) {
    ++stats.detected;
    if (edge.transition < 0) continue;
    ++stats.labelled;
    STRIA_CHECK(edge.row >= 0 && edge.row < true_u.rows);
    const int x0 = std::clamp(static_cast<int>(std::floor(edge.x)), 0, true_u.cols - 1);
    const int x1 = std::min(x0 + 1, true_u.cols - 1);
    const double u0 = truth_at(edge.row, x0);
    const double u1 = truth_at(edge.row, x1);
    const double t = std::clamp(static_cast<double>(edge.x) - x0, 0.0, 1.0);
    double truth = std::numeric_limits<double>::quiet_NaN();
    if (std::isfinite(u0) && std::isfinite(u1)) {
      truth = std::abs(u1 - u0) <= 2 * width ? (1 - t) * u0 + t * u1 : (t < 0.5 ? u0 : u1);
    } else if (std::isfinite(u0)) {
      truth = u0;
    } else if (std::isfinite(u1)) {
      truth = u1;
    }
    if (!std::isfinite(truth)) continue;
    ++stats.evaluated;
    if (std::abs(truth - static_cast<double>(edge.u)) < width / 2) {
      ++stats.correct;
    } else {
      ++stats.wrong;
    }
  }
  if (stats.evaluated > 0) {
    stats.label_accuracy = static_cast<double>(stats.correct) / stats.evaluated;
    stats.wrong_label_rate = static_cast<double>(stats.wrong) / stats.evaluated;
  }
  return stats;
}

}  // namespace stria
