#include "wizard/wizard.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/options.h"

namespace stria {
namespace {

double FullScale(const cv::Mat& image) { return image.depth() == CV_16U ? 65535.0 : 255.0; }

int FrameIndex(const GrayCodeOptions& code, GrayFrame::Kind kind) {
  const std::vector<GrayFrame> frames = GrayCodeFrames(code);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].kind == kind) return static_cast<int>(i);
  }
  return -1;
}

// valid[k] for the camera (a ChArUco view's unseen corners are not) or, with `projector`, for the projector too.
std::vector<bool> ValidCorners(const ViewObservation& observation, bool projector) {
  std::vector<bool> valid(observation.camera.size());
  for (size_t k = 0; k < valid.size(); ++k) {
    valid[k] = observation.CameraValid(k) && (!projector || observation.projector_valid[k]);
  }
  return valid;
}

// The convex hull of a board's corners in one device (the valid ones when `valid` is not empty).
std::vector<cv::Point2f> Outline(const std::vector<Eigen::Vector2d>& corners, const std::vector<bool>& valid) {
  std::vector<cv::Point2f> points;
  for (size_t k = 0; k < corners.size(); ++k) {
    if (!valid.empty() && !valid[k]) continue;
    points.emplace_back(static_cast<float>(corners[k].x()), static_cast<float>(corners[k].y()));
  }
  std::vector<cv::Point2f> hull;
  if (points.size() >= 3) cv::convexHull(points, hull);
  return hull;
}

void AddCoverage(const std::vector<cv::Point2f>& hull, CoverageGrid* grid) {
  if (hull.size() < 3) return;
  for (int r = 0; r < grid->rows; ++r) {
    for (int c = 0; c < grid->cols; ++c) {
      const cv::Point2f centre(static_cast<float>((c + 0.5) * grid->width / grid->cols - 0.5),
                               static_cast<float>((r + 0.5) * grid->height / grid->rows - 0.5));
      if (cv::pointPolygonTest(hull, centre, false) >= 0) ++grid->count[r * grid->cols + c];
    }
  }
}

CoverageGrid EmptyGrid(int cols, int rows, int width, int height) {
  CoverageGrid grid;
  grid.cols = cols;
  grid.rows = rows;
  grid.width = width;
  grid.height = height;
  grid.count.assign(static_cast<size_t>(cols * rows), 0);
  return grid;
}

// A board-plane homography fitted to the detected camera corners (detection.ids name their board corners, so a
// ChArUco board in partial view works too): its RMS (pixels, 2-D residual lengths; -1 without a fit) and the
// board's four outer inner corners in the image (top left, top right, bottom right, bottom left). Those are the
// detected corners when all were seen, else the homography's images of them (a partial view lacks them).
struct BoardHomography {
  double rms_px = -1;
  std::array<Eigen::Vector2d, 4> outer;
};

BoardHomography FitBoardHomography(const ChessboardSpec& board, const BoardDetection& detection) {
  BoardHomography out;
  const std::vector<Eigen::Vector3d> points = board.Corners();
  std::vector<cv::Point2d> plane, image;
  for (size_t k = 0; k < detection.corners.size() && k < detection.ids.size(); ++k) {
    const int id = detection.ids[k];
    STRIA_CHECK(id >= 0 && id < board.NumCorners()) << "corner id " << id;
    plane.emplace_back(points[static_cast<size_t>(id)].x(), points[static_cast<size_t>(id)].y());
    image.emplace_back(detection.corners[k].x(), detection.corners[k].y());
  }
  if (plane.size() < 4) return out;
  const cv::Mat h = cv::findHomography(plane, image, 0);
  if (h.empty()) return out;
  std::vector<cv::Point2d> mapped;
  cv::perspectiveTransform(plane, mapped, h);
  double sum = 0;
  for (size_t k = 0; k < image.size(); ++k) {
    const cv::Point2d d = mapped[k] - image[k];
    sum += d.dot(d);
  }
  out.rms_px = std::sqrt(sum / static_cast<double>(image.size()));
  const int cols = board.cols, rows = board.rows;
  const std::array<int, 4> outer_ids = {0, cols - 1, rows * cols - 1, (rows - 1) * cols};
  const bool all_seen = static_cast<int>(detection.corners.size()) == board.NumCorners();
  std::vector<cv::Point2d> outer_plane, outer_image;
  for (const int id : outer_ids) {
    outer_plane.emplace_back(points[static_cast<size_t>(id)].x(), points[static_cast<size_t>(id)].y());
  }
  cv::perspectiveTransform(outer_plane, outer_image, h);
  for (size_t i = 0; i < 4; ++i) {
    out.outer[i] = all_seen ? detection.corners[static_cast<size_t>(outer_ids[i])]
                            : Eigen::Vector2d(outer_image[i].x, outer_image[i].y);
  }
  return out;
}

cv::Mat CoverageImage(const CoverageGrid& grid, const std::vector<std::vector<cv::Point2f>>& outlines) {
  const int scale = std::max(1, 640 / std::max(1, grid.width));
  const int w = std::max(grid.width * scale, 1), h = std::max(grid.height * scale, 1);
  cv::Mat image(h, w, CV_8UC3, cv::Scalar(40, 40, 40));
  int most = 1;
  for (const int n : grid.count) most = std::max(most, n);
  for (int r = 0; r < grid.rows; ++r) {
    for (int c = 0; c < grid.cols; ++c) {
      const int n = grid.count[r * grid.cols + c];
      const cv::Rect cell(c * w / grid.cols, r * h / grid.rows, w / grid.cols, h / grid.rows);
      const cv::Scalar colour = n == 0 ? cv::Scalar(40, 40, 160) : cv::Scalar(40, 60 + 195 * n / most, 40);
      cv::rectangle(image, cell, colour, cv::FILLED);
      cv::rectangle(image, cell, cv::Scalar(90, 90, 90), 1);
      cv::putText(image, std::to_string(n), cv::Point(cell.x + 4, cell.y + 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                  cv::Scalar(255, 255, 255), 1);
    }
  }
  for (const std::vector<cv::Point2f>& outline : outlines) {
    std::vector<cv::Point> poly;
    for (const cv::Point2f& p : outline) poly.emplace_back(static_cast<int>(p.x * scale), static_cast<int>(p.y * scale));
    if (poly.size() >= 3) cv::polylines(image, poly, true, cv::Scalar(255, 255, 0), 1);
  }
  return image;
}

// Residual vectors scattered about the centre, the circle of 1 px drawn.
cv::Mat ResidualPlot(const std::vector<Eigen::Vector2d>& residuals, const std::string& title) {
  const int size = 480;
  cv::Mat image(size, size, CV_8UC3, cv::Scalar(255, 255, 255));
  double extent = 1.0;
  for (const Eigen::Vector2d& r : residuals) extent = std::max(extent, r.cwiseAbs().maxCoeff());
  extent *= 1.1;
  const double px_per_unit = (size / 2 - 20) / extent;
  const cv::Point centre(size / 2, size / 2);
  cv::line(image, {20, size / 2}, {size - 20, size / 2}, cv::Scalar(180, 180, 180));
  cv::line(image, {size / 2, 20}, {size / 2, size - 20}, cv::Scalar(180, 180, 180));
  cv::circle(image, centre, static_cast<int>(px_per_unit), cv::Scalar(0, 160, 0), 1);
  for (const Eigen::Vector2d& r : residuals) {
    const cv::Point p(centre.x + static_cast<int>(std::lround(r.x() * px_per_unit)),
                      centre.y + static_cast<int>(std::lround(r.y() * px_per_unit)));
    cv::circle(image, p, 1, cv::Scalar(200, 0, 0), cv::FILLED);
  }
  std::ostringstream label;
  label << title << " (" << residuals.size() << " residuals; green circle 1 px; half-width " << std::setprecision(3)
        << extent << " px)";
  cv::putText(image, label.str(), {8, 14}, cv::FONT_HERSHEY_SIMPLEX, 0.38, cv::Scalar(0, 0, 0), 1);
  return image;
}

}  // namespace

std::string ExposureOptions::Check() const {
  STRIA_CHECK_OPTION_GT(clip_level, 0.0);
  STRIA_CHECK_OPTION_LE(clip_level, 1.0);
  STRIA_CHECK_OPTION_GE(max_clipped_fraction, 0.0);
  STRIA_CHECK_OPTION_GT(min_contrast, 0.0);
  STRIA_CHECK_OPTION_GT(min_lit, 0.0);
  STRIA_CHECK_OPTION_GT(max_black_level, 0.0);
  return {};
}

ExposureCheck CheckExposure(const cv::Mat& white, const cv::Mat& black, const ExposureOptions& options) {
  ThrowIfInvalid(options, "ExposureOptions");
  STRIA_CHECK(!white.empty() && white.size() == black.size() && white.type() == black.type() &&
              white.channels() == 1);
  const double full = FullScale(white);
  cv::Mat w, b;
  white.convertTo(w, CV_32F, 1.0 / full);
  black.convertTo(b, CV_32F, 1.0 / full);
  std::vector<float> diff, blacks;
  const float min_lit = static_cast<float>(options.min_lit), clip = static_cast<float>(options.clip_level);
  int clipped = 0, lit = 0;
  for (int y = 0; y < w.rows; ++y) {
    const float* wr = w.ptr<float>(y);
    const float* br = b.ptr<float>(y);
    for (int x = 0; x < w.cols; ++x) {
      const float d = wr[x] - br[x];
      if (d < min_lit && wr[x] < clip) continue;
      ++lit;
      diff.push_back(d);
      blacks.push_back(br[x]);
      if (wr[x] >= clip) ++clipped;
    }
  }
  ExposureCheck check;
  check.lit_fraction = static_cast<double>(lit) / static_cast<double>(w.total());
  if (lit == 0) {
    check.advice = "the projector's light does not reach the camera: aim the projector at the board, switch it on, "
                   "or raise the exposure";
    return check;
  }
  check.clipped_fraction = static_cast<double>(clipped) / lit;
  auto percentile = [](std::vector<float>& v, double q) {
    const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    return static_cast<double>(v[k]);
  };
  check.contrast = percentile(diff, 0.9);
  check.black_level = percentile(blacks, 0.5);
  std::vector<std::string> advice;
  if (check.clipped_fraction > options.max_clipped_fraction) {
    std::ostringstream line;
    line << std::fixed << std::setprecision(1) << 100 * check.clipped_fraction
         << " % of the lit pixels are clipped in the white frame: lower the camera's exposure or gain, or the "
            "projector's brightness";
    advice.push_back(line.str());
  }
  if (check.contrast < options.min_contrast) {
    std::ostringstream line;
    line << std::fixed << std::setprecision(1) << "white - black contrast only " << 100 * check.contrast
         << " % of full scale (need " << 100 * options.min_contrast
         << " %): raise the exposure or gain, dim the room light, or bring the projector closer";
    advice.push_back(line.str());
  }
  if (check.black_level > options.max_black_level) {
    advice.push_back("the black frame is bright: too much ambient light; dim the room");
  }
  check.ok = advice.empty();
  for (size_t i = 0; i < advice.size(); ++i) check.advice += (i ? "; " : "") + advice[i];
  return check;
}

int CoverageGrid::CoveredCells() const {
  return static_cast<int>(std::count_if(count.begin(), count.end(), [](int n) { return n > 0; }));
}

std::string CoverageGrid::Text() const {
  std::string out;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const int n = count[r * cols + c];
      out += n == 0 ? '.' : n >= 10 ? '#' : static_cast<char>('0' + n);
    }
    out += '\n';
  }
  return out;
}

std::vector<std::string> CoverageGrid::MissingRegions() const {
  static const char* kRow[] = {"top", "middle", "bottom"};
  static const char* kCol[] = {"left", "centre", "right"};
  std::vector<std::string> missing;
  for (int rr = 0; rr < 3; ++rr) {
    for (int cc = 0; cc < 3; ++cc) {
      int cells = 0, covered = 0;
      for (int r = rr * rows / 3; r < (rr + 1) * rows / 3; ++r) {
        for (int c = cc * cols / 3; c < (cc + 1) * cols / 3; ++c) {
          ++cells;
          if (count[r * cols + c] > 0) ++covered;
        }
      }
      if (cells > 0 && 2 * covered < cells) {
        missing.push_back(rr == 1 && cc == 1 ? std::string("centre") : std::string(kRow[rr]) + " " + kCol[cc]);
      }
    }
  }
  return missing;
}

const char* TiltName(Tilt tilt) {
  switch (tilt) {
    case Tilt::kFlat: return "facing the camera";
    case Tilt::kLeft: return "turned left (left edge nearer)";
    case Tilt::kRight: return "turned right (right edge nearer)";
    case Tilt::kUp: return "tilted up (top edge nearer)";
    case Tilt::kDown: return "tilted down (bottom edge nearer)";
  }
  return "?";
}

std::string PoseFeedback::Text() const {
  std::ostringstream out;
  out << std::fixed << std::setprecision(3);
  out << label << ": ";
  if (check.detection.status != BoardStatus::kFound) {
    out << "board NOT usable (" << BoardStatusName(check.detection.status) << "): " << check.reason << "\n";
  } else {
    out << "board found, " << check.projector_corners << " of " << check.detection.corners.size()
        << " corners with a projector position";
    if (board_corners > static_cast<int>(check.detection.corners.size())) {
      out << " (" << check.detection.corners.size() << " of the board's " << board_corners
          << " in view: a partial view)";
    }
    out << "\n";
    out << "  residuals: camera homography RMS " << camera_homography_rms_px << " px, projector local fit RMS "
        << check.mean_homography_rms_px << " px\n";
    out << "  tilt:";
    for (const Tilt tilt : tilts) out << " " << TiltName(tilt) << ";";
    out << " (left/right " << turn_lr << ", up/down " << turn_ud << ")\n";
    if (!check.usable) out << "  NOT usable: " << check.reason << "\n";
  }
  out << "  exposure: " << (exposure.ok ? "ok" : "NEEDS WORK") << " (contrast " << std::setprecision(1)
      << 100 * exposure.contrast << " %, clipped " << 100 * exposure.clipped_fraction << " %, black "
      << 100 * exposure.black_level << " %)";
  if (!exposure.ok) out << ": " << exposure.advice;
  out << "\n";
  return out.str();
}

std::string WizardOptions::Check() const {
  std::string violation = board.Check();
  if (!violation.empty()) return "board." + violation;
  violation = calibration.Check();
  if (!violation.empty()) return "calibration." + violation;
  violation = exposure.Check();
  if (!violation.empty()) return "exposure." + violation;
  STRIA_CHECK_OPTION_GE(grid_cols, 3);
  STRIA_CHECK_OPTION_GE(grid_rows, 3);
  STRIA_CHECK_OPTION_GT(min_foreshortening, 0.0);
  STRIA_CHECK_OPTION_GE(recommended_poses, 1);
  return {};
}

CalibrationWizard::CalibrationWizard(const WizardOptions& options, PoseSource* source)
    : options_(options), source_(source) {
  ThrowIfInvalid(options, "WizardOptions");
  STRIA_CHECK(source != nullptr);
}

void CalibrationWizard::EnsureData() {
  if (data_) return;
  const GrayCodeOptions code = source_->Code();
  data_ = std::make_unique<CalibrationData>(options_.board, source_->CameraWidth(), source_->CameraHeight(),
                                            code.projector_width, code.projector_height);
  camera_coverage_ = EmptyGrid(options_.grid_cols, options_.grid_rows, source_->CameraWidth(),
                               source_->CameraHeight());
  projector_coverage_ =
      EmptyGrid(options_.grid_cols, options_.grid_rows, code.projector_width, code.projector_height);
}

void CalibrationWizard::Check(const CapturedPose& pose, PoseFeedback* feedback) {
  EnsureData();
  const GrayCodeOptions code = source_->Code();
  PoseFeedback out;
  out.view = pose.view;
  out.label = pose.label;
  out.board_corners = options_.board.NumCorners();
  const int white = FrameIndex(code, GrayFrame::Kind::kWhite);
  const int black = FrameIndex(code, GrayFrame::Kind::kBlack);
  STRIA_CHECK(white >= 0 && black >= 0 && static_cast<int>(pose.frames.size()) > std::max(white, black));
  out.exposure = CheckExposure(pose.frames[static_cast<size_t>(white)], pose.frames[static_cast<size_t>(black)],
                               options_.exposure);
  out.check = ObservePose(pose.frames, code, options_.board, options_.calibration, pose.view, source_->Name());
  if (out.check.detection.status == BoardStatus::kFound) {
    const BoardHomography fit = FitBoardHomography(options_.board, out.check.detection);
    out.camera_homography_rms_px = fit.rms_px;
    const std::array<Eigen::Vector2d, 4>& c = fit.outer;  // top left, top right, bottom right, bottom left
    const double left = (c[0] - c[3]).norm(), right = (c[1] - c[2]).norm();
    const double top = (c[0] - c[1]).norm(), bottom = (c[3] - c[2]).norm();
    out.turn_lr = (left - right) / (0.5 * (left + right));
    out.turn_ud = (top - bottom) / (0.5 * (top + bottom));
    const double t = options_.min_foreshortening;
    if (out.turn_lr > t) out.tilts.push_back(Tilt::kLeft);
    if (out.turn_lr < -t) out.tilts.push_back(Tilt::kRight);
    if (out.turn_ud > t) out.tilts.push_back(Tilt::kUp);
    if (out.turn_ud < -t) out.tilts.push_back(Tilt::kDown);
    if (out.tilts.empty()) out.tilts.push_back(Tilt::kFlat);
  }
  *feedback = out;
  pending_ = std::move(out);
  has_pending_ = true;
}

bool CalibrationWizard::Capture(PoseFeedback* feedback) {
  CapturedPose pose;
  if (!source_->Next(&pose)) return false;
  Check(pose, feedback);
  return true;
}

bool CalibrationWizard::Redo(PoseFeedback* feedback) {
  CapturedPose pose;
  if (!source_->Retake(&pose)) return false;
  Check(pose, feedback);
  return true;
}

bool CalibrationWizard::Accept() {
  STRIA_CHECK(has_pending_) << "no pose to accept";
  if (!pending_.check.usable) return false;
  data_->AddView(pending_.check.observation);
  const ViewObservation& observation = pending_.check.observation;
  AddCoverage(Outline(observation.camera, ValidCorners(observation, false)), &camera_coverage_);
  AddCoverage(Outline(observation.projector, ValidCorners(observation, true)), &projector_coverage_);
  for (const Tilt tilt : pending_.tilts) ++tilt_counts_[static_cast<size_t>(tilt)];
  accepted_.push_back(std::move(pending_));
  pending_ = PoseFeedback();
  has_pending_ = false;
  solved_ = false;
  return true;
}

void CalibrationWizard::Reject() {
  STRIA_CHECK(has_pending_) << "no pose to reject";
  pending_ = PoseFeedback();
  has_pending_ = false;
  ++rejected_;
}

std::string CalibrationWizard::CoverageText() const {
  std::ostringstream out;
  if (camera_coverage_.count.empty()) return "coverage: no poses yet\n";
  out << "coverage (poses per cell; '.' = none)\n";
  out << "  camera " << camera_coverage_.CoveredCells() << "/" << camera_coverage_.count.size();
  out << std::string(static_cast<size_t>(std::max(1, camera_coverage_.cols + 3 - 9)), ' ');
  out << "projector " << projector_coverage_.CoveredCells() << "/" << projector_coverage_.count.size() << "\n";
  std::istringstream cam(camera_coverage_.Text()), proj(projector_coverage_.Text());
  std::string a, b;
  while (std::getline(cam, a) && std::getline(proj, b)) {
    out << "  " << a << std::string(static_cast<size_t>(std::max(3, 12 - camera_coverage_.cols)), ' ') << b
        << "\n";
  }
  out << "  tilts:";
  for (int t = 0; t < kNumTilts; ++t) out << " " << TiltName(static_cast<Tilt>(t)) << " " << tilt_counts_[t] << ";";
  out << "\n";
  return out.str();
}

std::vector<std::string> CalibrationWizard::Missing() const {
  std::vector<std::string> missing;
  if (camera_coverage_.count.empty()) return {"no poses accepted yet"};
  const std::vector<std::string> cam = camera_coverage_.MissingRegions();
  const std::vector<std::string> proj = projector_coverage_.MissingRegions();
  auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
    return s;
  };
  if (!cam.empty()) missing.push_back("camera image regions without the board: " + join(cam));
  if (!proj.empty()) missing.push_back("projector image regions without the board: " + join(proj));
  std::vector<std::string> tilts;
  for (int t = 1; t < kNumTilts; ++t) {
    if (tilt_counts_[t] == 0) tilts.push_back(TiltName(static_cast<Tilt>(t)));
  }
  if (!tilts.empty()) missing.push_back("tilts not yet seen: " + join(tilts));
  if (Accepted() < options_.calibration.calibrate.min_views) {
    missing.push_back("at least " + std::to_string(options_.calibration.calibrate.min_views) +
                      " poses are needed to solve (" + std::to_string(Accepted()) + " accepted)");
  } else if (Accepted() < options_.recommended_poses) {
    missing.push_back(std::to_string(options_.recommended_poses) + " or more poses are recommended (" +
                      std::to_string(Accepted()) + " accepted)");
  }
  return missing;
}

const CalibrationResult& CalibrationWizard::Solve() {
  if (!data_ || Accepted() < options_.calibration.calibrate.min_views) {
    ThrowInputError(source_->Name(),
                    "only " + std::to_string(Accepted()) + " poses accepted, a calibration needs at least " +
                        std::to_string(options_.calibration.calibrate.min_views),
                    "Capture and accept more board poses (about 10 to 20, tilted in different directions, covering "
                    "the whole image of both devices)");
  }
  result_ = data_->Solve(options_.calibration.calibrate, source_->Name());
  solved_ = true;
  return result_;
}

std::string CalibrationWizard::BriefReport() const {
  STRIA_CHECK(solved_) << "BriefReport before Solve";
  std::string out = CalibrationReport(result_);
  const std::vector<std::string> missing = Missing();
  if (!missing.empty()) {
    out += "  coverage still missing:\n";
    for (const std::string& line : missing) out += "    - " + line + "\n";
  }
  return out;
}

void CalibrationWizard::WriteFullReport(const std::string& folder) const {
  STRIA_CHECK(solved_) << "WriteFullReport before Solve";
  MakeDirectories(folder);
  const RigCalibration& c = result_.calibration;
  const std::vector<Eigen::Vector3d> board = options_.board.Corners();
  std::vector<Eigen::Vector2d> camera_residuals, projector_residuals;
  std::ostringstream table;
  table << "view,label,used,reason,camera_points,projector_points,camera_outliers,projector_outliers,"
           "rms_camera_px,rms_projector_px,rms_px,heldout_rms_px,homography_rms_px,tilt_lr,tilt_ud\n";
  std::ostringstream residual_table;
  residual_table << std::setprecision(9)
                 << "view,corner,device,observed_x_px,observed_y_px,residual_x_px,residual_y_px\n";
  const auto add_residual = [&](int view, size_t corner, const char* device, const Eigen::Vector2d& observed,
                                const Eigen::Vector2d& residual) {
    residual_table << view << "," << corner << "," << device << "," << observed.x() << "," << observed.y() << ","
                   << residual.x() << "," << residual.y() << "\n";
  };
  std::vector<std::vector<cv::Point2f>> camera_outlines, projector_outlines;
  for (size_t i = 0; i < result_.views.size() && i < accepted_.size(); ++i) {
    const ViewReport& view = result_.views[i];
    const PoseFeedback& pose = accepted_[i];
    const ViewObservation& obs = pose.check.observation;
    table << view.view << ",\"" << pose.label << "\"," << (view.used ? 1 : 0) << ",\"" << view.reason << "\","
          << view.camera_points << "," << view.projector_points << "," << view.camera_outliers << ","
          << view.projector_outliers << "," << view.rms_camera_px << "," << view.rms_projector_px << ","
          << view.rms_px << "," << view.heldout_rms_px << "," << pose.camera_homography_rms_px << ","
          << pose.turn_lr << "," << pose.turn_ud << "\n";
    camera_outlines.push_back(Outline(obs.camera, ValidCorners(obs, false)));
    projector_outlines.push_back(Outline(obs.projector, ValidCorners(obs, true)));
    if (!view.used || !result_.ok) continue;
    const Rigid3d& camera_from_board = result_.camera_from_board[i];
    for (size_t k = 0; k < board.size(); ++k) {
      const Eigen::Vector3d in_camera = camera_from_board * board[k];
      Eigen::Vector2d q;
      if (!obs.CameraValid(k)) continue;
      if (c.camera.Project(in_camera, &q)) {
        camera_residuals.push_back(q - obs.camera[k]);
        add_residual(view.view, k, "camera", obs.camera[k], camera_residuals.back());
      }
      if (obs.projector_valid[k] && c.projector.Project(c.projector_from_camera * in_camera, &q)) {
        projector_residuals.push_back(q - obs.projector[k]);
        add_residual(view.view, k, "projector", obs.projector[k], projector_residuals.back());
      }
    }
  }
  WriteFileAtomic(folder + "/views.csv", table.str());
  WriteFileAtomic(folder + "/residuals.csv", residual_table.str());
  WriteFileAtomic(folder + "/report.txt", BriefReport() + "\n" + CoverageText() + "\nper view (views.csv):\n" +
                                              table.str());
  WritePng(folder + "/camera_coverage.png", CoverageImage(camera_coverage_, camera_outlines));
  WritePng(folder + "/projector_coverage.png", CoverageImage(projector_coverage_, projector_outlines));
  WritePng(folder + "/camera_residuals.png", ResidualPlot(camera_residuals, "camera residuals"));
  WritePng(folder + "/projector_residuals.png", ResidualPlot(projector_residuals, "projector residuals"));
}

void CalibrationWizard::WriteCalibrationFile(const std::string& path) const {
  STRIA_CHECK(solved_) << "WriteCalibrationFile before Solve";
  if (!result_.ok) {
    ThrowInputError(path, "not written: the calibration failed (" + result_.failure + ")",
                    "Follow the report's advice, capture more poses and solve again");
  }
  RigCalibration calibration = result_.calibration;
  if (!calibration.run.present) {
    CalibrationRunInfo& run = calibration.run;
    run.present = true;
    run.board = options_.board.Describe();
    for (const ViewReport& view : result_.views) {
      if (!view.used) continue;
      run.views.push_back(view.view);
      run.view_rms_px.push_back(view.rms_px);
    }
    run.camera_sigma = result_.camera_sigma;
    run.projector_sigma = result_.projector_sigma;
    for (int a = 0; a < 3; ++a) {
      run.rotation_sigma_deg[static_cast<size_t>(a)] = result_.rotation_sigma_deg[a];
      run.translation_sigma_mm[static_cast<size_t>(a)] = result_.translation_sigma_mm[a];
    }
    run.heldout_rms_px = result_.heldout_rms_px;
    run.outliers = result_.outliers;
  }
  WriteCalibration(path, calibration);
}

}  // namespace stria
