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
float WeightedSubpixelPosition(const std::vector<Eigen::Vector3f>& row, int xi, const Eigen::Vector3f& s);

float SubpixelPosition(const std::vector<Eigen::Vector3f>& row, int xi, const int signs[3]) {
  const Eigen::Vector3f s(static_cast<float>(signs[0]), static_cast<float>(signs[1]), static_cast<float>(signs[2]));
  return WeightedSubpixelPosition(row, xi, s);
}

// The same for f = w . I with weights w (rising at the edge).
float WeightedSubpixelPosition(const std::vector<Eigen::Vector3f>& row, int xi, const Eigen::Vector3f& s) {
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

// ColourSampling::kLumaChroma422: the BT.601 luma weights (red, green, blue) with the sign of the boundary's luma
// change, so that f rises at the edge.
Eigen::Vector3f LumaWeights(const int signs[3]) {
  const Eigen::Vector3f luma(0.299f, 0.587f, 0.114f);
  const float change = luma.dot(Eigen::Vector3f(static_cast<float>(signs[0]), static_cast<float>(signs[1]),
                                                static_cast<float>(signs[2])));
  return change < 0 ? Eigen::Vector3f(-luma) : luma;
}

// The image's channel c (0 red, 1 green, 2 blue) at (y, x), a fraction of full scale.
float ChannelAt(const cv::Mat& image, int y, int x, int c) {
  const int index = 3 * x + (2 - c);
  if (image.depth() == CV_8U) return static_cast<float>(image.ptr<uint8_t>(y)[index]) * (1.0f / 255.0f);
  return static_cast<float>(image.ptr<uint16_t>(y)[index]) * (1.0f / 65535.0f);
}

// The channel (0 red, 1 green, 2 blue) behind the colour filter at (y, x) >= 0 of a Bayer sampling.
int BayerChannelAt(ColourSampling sampling, int y, int x) {
  const char* tile = "RGGB";
  if (sampling == ColourSampling::kBayerBggr) tile = "BGGR";
  if (sampling == ColourSampling::kBayerGrbg) tile = "GRBG";
  if (sampling == ColourSampling::kBayerGbrg) tile = "GBRG";
  const char filter = tile[2 * (y % 2) + x % 2];
  return filter == 'R' ? 0 : (filter == 'G' ? 1 : 2);
}

// The sub-pixel fits (ColourSampling). The true channels along the row near the edge are modelled as
//   t_c(x) = a_c + B_c sum_e s_{e,c} Phi((x - x_e) / sigma)
// over the edge itself (x_e = x0, the unknown) and its labelled neighbours in the row (x_e fixed; stripes are a
// few pixels wide, so a neighbour's step reaches into the window), with s_{e,c} the boundaries' channel signs and
// B_c the channel's swing (the same for neighbouring stripes of one surface). Each observation is a linear
// function of t (a Bayer site: its own channel; YUYV: the luma at the pixel, a chroma of the pair's mean), with
// its own offset per observed signal. Samples: columns xi - kFitHalfWidth .. xi + 1 + kFitHalfWidth of rows
// y - kFitRows .. y + kFitRows (Bayer: every other row holds red or blue, so five rows give each channel two or
// three rows).
constexpr int kFitHalfWidth = 3;
constexpr int kFitRows = 2;
constexpr int kFitIterations = 25;
constexpr double kFitMinSigmaPx = 0.2;
constexpr double kFitMaxSigmaPx = 3.0;
constexpr double kFitMaxShiftPx = 1.0;  // a fit farther from its start is not trusted
constexpr int kMaxFitGroups = 3;        // observed signals with their own offset
constexpr int kMaxFitNeighbours = 4;
constexpr int kMaxFitSamples = (2 * kFitRows + 1) * (2 * kFitHalfWidth + 2) * kMaxFitGroups;

struct FitEdgeSigns {
  double x = 0;
  int signs[3] = {0, 0, 0};
};

// One observation: value = a_group + sum_c coef_c B_c (P_c(x1) + P_c(x2)) / 2, P_c(x) = sum_e s_{e,c} Phi(..)
// (x2 = x1 for a pixel's own sample; a YUYV pair's chroma averages its two pixels).
struct StepSample {
  double x1 = 0, x2 = 0, value = 0;
  double coef[3] = {0, 0, 0};
  int group = 0;
};

struct StepSamples {
  std::array<StepSample, kMaxFitSamples> samples{};
  std::array<int, kMaxFitGroups> per_group{};
  int size = 0;
  int num_groups = 0;
  int own_signs[3] = {0, 0, 0};
  std::array<FitEdgeSigns, kMaxFitNeighbours> neighbours{};
  int num_neighbours = 0;
  void Add(double x1, double x2, double value, int group, const double coef[3]) {
    if (size >= kMaxFitSamples) return;
    StepSample& sample = samples[static_cast<size_t>(size++)];
    sample.x1 = x1;
    sample.x2 = x2;
    sample.value = value;
    sample.group = group;
    for (int c = 0; c < 3; ++c) sample.coef[c] = coef[c];
    ++per_group[static_cast<size_t>(group)];
  }
};

// Levenberg-Marquardt over x0, sigma, the offsets a_g and the swings B_c, from x0 = start, sigma = 1 px; with
// fixed_sigma > 0 sigma stays that. Returns NaN when a group has fewer than 3 samples, the edge's own channels
// are not seen, or the fit moves x0 more than kFitMaxShiftPx; *sigma (when not null) gets the fitted sigma, or
// 0 then.
float FitStep(const StepSamples& data, float start, double fixed_sigma, double* sigma) {
  if (sigma != nullptr) *sigma = 0;
  constexpr float kNoFit = std::numeric_limits<float>::quiet_NaN();
  constexpr int kMaxParams = 2 + kMaxFitGroups + 3;
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxParams, 1>;
  using Residuals = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxFitSamples, 1>;
  using Jacobian = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxFitSamples, kMaxParams>;
  using Normal = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxParams, kMaxParams>;
  const int num_groups = data.num_groups;
  const int num_samples = data.size;
  // The channels with a swing parameter: those some sample sees and some edge in the window changes.
  int param_of_channel[3] = {-1, -1, -1};
  int num_params = 2 + num_groups;
  for (int c = 0; c < 3; ++c) {
    bool changes = data.own_signs[c] != 0;
    for (int n = 0; n < data.num_neighbours; ++n) changes |= data.neighbours[static_cast<size_t>(n)].signs[c] != 0;
    bool seen = false;
    for (int i = 0; i < num_samples; ++i) seen |= data.samples[static_cast<size_t>(i)].coef[c] != 0;
    if (changes && seen) param_of_channel[c] = num_params++;
  }
  if (num_groups == 0 || num_samples < num_params + 2) return kNoFit;
  for (int g = 0; g < num_groups; ++g) {
    if (data.per_group[static_cast<size_t>(g)] < 3) return kNoFit;  // two samples cannot place a step and its levels
  }
  bool own_seen = false;
  for (int c = 0; c < 3; ++c) own_seen |= data.own_signs[c] != 0 && param_of_channel[c] >= 0;
  if (!own_seen) return kNoFit;
  Vector p = Vector::Zero(num_params);
  p[0] = static_cast<double>(start);
  p[1] = fixed_sigma > 0 ? fixed_sigma : 1.0;
  constexpr double kInvSqrt2 = 0.70710678118654752;
  constexpr double kInvSqrt2Pi = 0.39894228040143268;
  const auto residuals = [&](const Vector& q, Residuals* r, Jacobian* jacobian) {
    r->resize(num_samples);
    if (jacobian != nullptr) jacobian->setZero(num_samples, num_params);
    const double s = q[1];
    for (int i = 0; i < num_samples; ++i) {
      const StepSample& sample = data.samples[static_cast<size_t>(i)];
      // Per channel: P_c averaged over x1, x2, its derivatives by x0 and by sigma.
      double profile[3] = {0, 0, 0}, by_x0[3] = {0, 0, 0}, by_sigma[3] = {0, 0, 0};
      const bool pair = sample.x2 != sample.x1;
      const double weight = pair ? 0.5 : 1.0;
      for (int k = 0; k < (pair ? 2 : 1); ++k) {
        const double x = k == 0 ? sample.x1 : sample.x2;
        const double z = (x - q[0]) / s;
        const double step = 0.5 * (1 + std::erf(z * kInvSqrt2));
        const double density = kInvSqrt2Pi * std::exp(-0.5 * z * z) / s;
        for (int c = 0; c < 3; ++c) {
          profile[c] += weight * data.own_signs[c] * step;
          by_x0[c] -= weight * data.own_signs[c] * density;
          by_sigma[c] -= weight * data.own_signs[c] * density * z;
        }
        for (int n = 0; n < data.num_neighbours; ++n) {
          const FitEdgeSigns& other = data.neighbours[static_cast<size_t>(n)];
          const double zn = (x - other.x) / s;
          const double stepn = 0.5 * (1 + std::erf(zn * kInvSqrt2));
          const double densityn = kInvSqrt2Pi * std::exp(-0.5 * zn * zn) / s;
          for (int c = 0; c < 3; ++c) {
            profile[c] += weight * other.signs[c] * stepn;
            by_sigma[c] -= weight * other.signs[c] * densityn * zn;
          }
        }
      }
      const int a = 2 + sample.group;
      double value = q[a];
      double d_x0 = 0, d_sigma = 0;
      for (int c = 0; c < 3; ++c) {
        const int b = param_of_channel[c];
        if (b < 0 || sample.coef[c] == 0) continue;
        value += sample.coef[c] * q[b] * profile[c];
        d_x0 += sample.coef[c] * q[b] * by_x0[c];
        d_sigma += sample.coef[c] * q[b] * by_sigma[c];
        if (jacobian != nullptr) (*jacobian)(i, b) = sample.coef[c] * profile[c];
      }
      (*r)[i] = value - sample.value;
      if (jacobian != nullptr) {
        (*jacobian)(i, 0) = d_x0;
        (*jacobian)(i, 1) = fixed_sigma > 0 ? 0.0 : d_sigma;
        (*jacobian)(i, a) = 1;
      }
    }
  };
  Residuals r, trial_r;
  Jacobian jacobian;
  // The levels at the start: a linear fit with x0 and sigma fixed.
  residuals(p, &r, &jacobian);
  p.tail(num_params - 2) = jacobian.rightCols(num_params - 2).colPivHouseholderQr().solve(-r);
  residuals(p, &r, &jacobian);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  for (int iteration = 0; iteration < kFitIterations; ++iteration) {
    const Normal normal = jacobian.transpose() * jacobian;
    const Vector gradient = jacobian.transpose() * r;
    Normal damped = normal;
    damped.diagonal() += lambda * (normal.diagonal().array() + 1e-12).matrix();
    if (fixed_sigma > 0) damped(1, 1) = 1;  // sigma's column is zero
    const Vector delta = damped.ldlt().solve(-gradient);
    if (!delta.allFinite()) break;
    Vector trial = p + delta;
    trial[1] = std::clamp(trial[1], kFitMinSigmaPx, kFitMaxSigmaPx);
    residuals(trial, &trial_r, nullptr);
    const double trial_cost = trial_r.squaredNorm();
    if (trial_cost < cost) {
      const bool converged = std::abs(trial[0] - p[0]) < 1e-4;
      p = trial;
      cost = trial_cost;
      residuals(p, &r, &jacobian);
      lambda = std::max(lambda / 3, 1e-9);
      if (converged) break;
    } else {
      lambda *= 4;
      if (lambda > 1e6) break;
    }
  }
  if (!std::isfinite(p[0]) || std::abs(p[0] - static_cast<double>(start)) > kFitMaxShiftPx) return kNoFit;
  if (sigma != nullptr) *sigma = p[1];
  return static_cast<float>(p[0]);
}

// The fit of one labelled edge (between columns xi and xi + 1, boundary signs `signs`) of row y, from `start`;
// `others` are the row's labelled edges (positions and signs), the edge itself among them or not. NaN when the
// window leaves the image (the steps beyond the border are unknown) or the fit fails (FitStep).
float FitEdge(const cv::Mat& image, ColourSampling sampling, int y, int xi, const int signs[3], float start,
              const std::vector<FitEdgeSigns>& others, double fixed_sigma, double* sigma) {
  if (sigma != nullptr) *sigma = 0;
  if (xi - kFitHalfWidth < 0 || xi + 1 + kFitHalfWidth > image.cols - 1) return std::numeric_limits<float>::quiet_NaN();
  StepSamples data;
  for (int c = 0; c < 3; ++c) data.own_signs[c] = signs[c];
  const int first = std::max(xi - kFitHalfWidth, 0);
  const int last = std::min(xi + 1 + kFitHalfWidth, image.cols - 1);
  for (const FitEdgeSigns& other : others) {
    if (std::abs(other.x - static_cast<double>(start)) < 1.0) continue;  // itself (or a duplicate of it)
    if (other.x < first - 2.0 || other.x > last + 2.0) continue;         // its step does not reach the window
    if (data.num_neighbours < kMaxFitNeighbours) data.neighbours[static_cast<size_t>(data.num_neighbours++)] = other;
  }
  if (sampling == ColourSampling::kLumaChroma422) {
    // The converted image's luma Y at every pixel and chroma U, V per pixel pair (columns 2m, 2m + 1), by the
    // BT.601 matrix (its scale does not matter: the swings are fitted); a pixel with a clipped channel (0 or full
    // scale: the conversion clipped it) gives no sample.
    static const double kToYuv[3][3] = {{0.299, 0.587, 0.114}, {-0.169, -0.331, 0.5}, {0.5, -0.419, -0.081}};
    data.num_groups = 3;
    const auto pixel_yuv = [&](int yy, int x, double yuv[3]) {
      double rgb[3];
      for (int c = 0; c < 3; ++c) {
        const float v = ChannelAt(image, yy, x, c);
        if (v <= 0.0f || v >= 1.0f) return false;
        rgb[c] = static_cast<double>(v);
      }
      for (int k = 0; k < 3; ++k) yuv[k] = kToYuv[k][0] * rgb[0] + kToYuv[k][1] * rgb[1] + kToYuv[k][2] * rgb[2];
      return true;
    };
    for (int yy = std::max(y - kFitRows, 0); yy <= std::min(y + kFitRows, image.rows - 1); ++yy) {
      double yuv[3], pair_a[3], pair_b[3];
      for (int x = first; x <= last; ++x) {
        if (pixel_yuv(yy, x, yuv)) data.Add(x, x, yuv[0], 0, kToYuv[0]);
      }
      for (int x = first + first % 2; x + 1 <= last; x += 2) {  // the pairs inside the window
        const bool has_a = pixel_yuv(yy, x, pair_a), has_b = pixel_yuv(yy, x + 1, pair_b);
        if (!has_a && !has_b) continue;
        for (const int k : {1, 2}) {
          const double chroma = has_a && has_b ? 0.5 * (pair_a[k] + pair_b[k]) : (has_a ? pair_a[k] : pair_b[k]);
          data.Add(x, x + 1, chroma, k, kToYuv[k]);
        }
      }
    }
  } else {
    // Bayer: the native samples of the boundary's changing channels, an offset per channel.
    int group_of_channel[3] = {-1, -1, -1};
    for (int c = 0; c < 3; ++c) {
      if (signs[c] != 0) group_of_channel[c] = data.num_groups++;
    }
    for (int yy = std::max(y - kFitRows, 0); yy <= std::min(y + kFitRows, image.rows - 1); ++yy) {
      for (int x = first; x <= last; ++x) {
        const int c = BayerChannelAt(sampling, yy, x);
        if (group_of_channel[c] < 0) continue;
        double coef[3] = {0, 0, 0};
        coef[c] = 1;
        data.Add(x, x, static_cast<double>(ChannelAt(image, yy, x, c)), group_of_channel[c], coef);
      }
    }
  }
  return FitStep(data, start, fixed_sigma, sigma);
}

// An edge whose sampled fit failed loses its label (remembered as dropped, as by the vertical check).
void DropFittedEdge(ColourEdge* edge) {
  edge->transition = -1;
  edge->u = std::numeric_limits<float>::quiet_NaN();
  edge->score = edge->confidence = 0;
  edge->pass = -std::abs(edge->pass);
}

// The labelled edges of a row as fit neighbours.
std::vector<FitEdgeSigns> LabelledEdgeSigns(const std::vector<ColourEdge>& row, const ColourStripeLayout& layout) {
  std::vector<FitEdgeSigns> out;
  for (const ColourEdge& edge : row) {
    if (edge.transition < 0) continue;
    FitEdgeSigns item;
    item.x = static_cast<double>(edge.x);
    for (int c = 0; c < 3; ++c) item.signs[c] = layout.boundaries[static_cast<size_t>(edge.transition)].signs[c];
    out.push_back(item);
  }
  return out;
}

}  // namespace

ColourSampling ColourSamplingOfPixelFormat(const std::string& fourcc) {
  if (fourcc == "YUYV") return ColourSampling::kLumaChroma422;
  if (fourcc == "RGGB" || fourcc == "RG16") return ColourSampling::kBayerRggb;
  if (fourcc == "BA81" || fourcc == "BYR2") return ColourSampling::kBayerBggr;
  if (fourcc == "GRBG" || fourcc == "GR16") return ColourSampling::kBayerGrbg;
  if (fourcc == "GBRG" || fourcc == "GB16") return ColourSampling::kBayerGbrg;
  return ColourSampling::kFull;
}

const char* ColourSamplingName(ColourSampling sampling) {
  switch (sampling) {
    case ColourSampling::kFull: return "full";
    case ColourSampling::kLumaChroma422: return "luma-chroma-4:2:2";
    case ColourSampling::kBayerRggb: return "bayer-RGGB";
    case ColourSampling::kBayerBggr: return "bayer-BGGR";
    case ColourSampling::kBayerGrbg: return "bayer-GRBG";
    case ColourSampling::kBayerGbrg: return "bayer-GBRG";
  }
  return "unknown";
}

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
  struct DeferredFit {
    int edge;  // index into its row
    int xi;
    bool green;  // fitted already (a green-changing boundary)
  };
  std::vector<std::vector<DeferredFit>> deferred(static_cast<size_t>(height));
  std::vector<std::vector<double>> fitted_sigmas(static_cast<size_t>(height));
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
          const int* signs = layout.boundaries[static_cast<size_t>(j)].signs;
          if (options.sampling == ColourSampling::kFull) {
            edge.x = SubpixelPosition(pixels, edges[i].xi, signs);
          } else {
            // The start of the fits below.
            edge.x = options.sampling == ColourSampling::kLumaChroma422
                         ? WeightedSubpixelPosition(pixels, edges[i].xi, LumaWeights(signs))
                         : SubpixelPosition(pixels, edges[i].xi, signs);
          }
        } else {
          edge.u = std::numeric_limits<float>::quiet_NaN();
          edge.x = static_cast<float>(edges[i].xi) + 0.5f;
        }
      }
      // The sampled fits: green-changing boundaries (full-resolution green or a strong luma step) fit sigma too,
      // with their neighbours at their starts; the others wait for the image's sigma (below).
      if (options.sampling != ColourSampling::kFull) {
        const std::vector<FitEdgeSigns> others = LabelledEdgeSigns(out, layout);
        for (size_t i = 0; i < m; ++i) {
          ColourEdge& edge = out[i];
          if (edge.transition < 0) continue;
          const int* signs = layout.boundaries[static_cast<size_t>(edge.transition)].signs;
          if (signs[1] != 0) {
            double sigma = 0;
            const float x = FitEdge(image, options.sampling, y, edges[i].xi, signs, edge.x, others, 0, &sigma);
            if (!std::isfinite(x)) {
              DropFittedEdge(&edge);
              continue;
            }
            edge.x = x;
            if (sigma > 0) fitted_sigmas[static_cast<size_t>(y)].push_back(sigma);
          }
          deferred[static_cast<size_t>(y)].push_back({static_cast<int>(i), edges[i].xi, signs[1] != 0});
        }
      }
    }
  }

  // The sampled fits of boundaries that keep green: sigma fixed to the median of the green-changing fits (red
  // and blue alone are sampled every other pixel, too coarsely to fit the blur too). Then every labelled edge
  // once more with sigma fixed and its neighbours at their fitted positions (their starts were off by up to
  // half a pixel, and a neighbour's modelled step reaches into the window).
  if (options.sampling != ColourSampling::kFull) {
    std::vector<double> sigmas;
    for (const std::vector<double>& row : fitted_sigmas) sigmas.insert(sigmas.end(), row.begin(), row.end());
    double sigma = 1.0;  // px, when no green-changing fit succeeded
    if (!sigmas.empty()) {
      std::nth_element(sigmas.begin(), sigmas.begin() + static_cast<std::ptrdiff_t>(sigmas.size() / 2), sigmas.end());
      sigma = sigmas[sigmas.size() / 2];
    }
#pragma omp parallel for schedule(dynamic, 8) num_threads(threads)
    for (int y = 0; y < height; ++y) {
      if (deferred[static_cast<size_t>(y)].empty()) continue;
      std::vector<ColourEdge>& row = rows[static_cast<size_t>(y)];
      const std::vector<FitEdgeSigns> others = LabelledEdgeSigns(row, layout);
      for (const DeferredFit& fit : deferred[static_cast<size_t>(y)]) {
        ColourEdge& edge = row[static_cast<size_t>(fit.edge)];
        if (fit.green || edge.transition < 0) continue;
        const float x = FitEdge(image, options.sampling, y, fit.xi,
                                layout.boundaries[static_cast<size_t>(edge.transition)].signs, edge.x, others, sigma,
                                nullptr);
        if (std::isfinite(x)) {
          edge.x = x;
        } else {
          DropFittedEdge(&edge);
        }
      }
      const std::vector<FitEdgeSigns> fitted = LabelledEdgeSigns(row, layout);
      for (const DeferredFit& fit : deferred[static_cast<size_t>(y)]) {
        ColourEdge& edge = row[static_cast<size_t>(fit.edge)];
        if (edge.transition < 0) continue;
        const float x = FitEdge(image, options.sampling, y, fit.xi,
                                layout.boundaries[static_cast<size_t>(edge.transition)].signs, edge.x, fitted, sigma,
                                nullptr);
        if (std::isfinite(x)) {
          edge.x = x;
        } else {
          DropFittedEdge(&edge);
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
  codes.u.setTo(std::numeric_limits<double>::quiet_NaN());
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
