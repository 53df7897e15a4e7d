#include "geometry/calibration.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <initializer_list>
#include <sstream>
#include <vector>

#include <Eigen/LU>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/file_util.h"
#include "util/logging.h"
#include "util/options.h"
#include "util/time_util.h"

namespace stria {
namespace {

constexpr double kRotationTolerance = 1e-6;  // on det R − 1 and on the entries of RᵀR − I
constexpr size_t kNumStriaDistortion = 5;
constexpr size_t kOpenCvDistortionWithoutK3 = 4;
constexpr size_t kMinOpenCvRationalDistortion = 8;

// ---------------------------------------------------------------------------------------------------------------
// Checks shared by Check(), the reader and the importer.

std::string RotationProblem(const Eigen::Matrix3d& rotation) {
  if (!rotation.allFinite()) return "has non-finite entries";
  const double determinant = rotation.determinant();
  const double orthogonality = (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (std::abs(determinant - 1) > kRotationTolerance || orthogonality > kRotationTolerance) {
    std::ostringstream text;
    text << "is not a rotation: det = " << determinant << ", max |R^T R - I| = " << orthogonality << " (tolerance "
         << kRotationTolerance << ")";
    return text.str();
  }
  return {};
}

std::string Quoted(const std::string& key) { return "'" + key + "'"; }

// The useful part of an OpenCV exception ("(-212:Parsing error) ... line 3 ..."), without the source location.
std::string OpenCvReason(const cv::Exception& exception) {
  std::string message = exception.msg;
  const size_t error = message.find("error: ");
  if (error != std::string::npos) message = message.substr(error + 7);
  while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
  return message;
}

// Opens FileStorage text (XML, YAML or JSON, chosen by the content).
void OpenStorage(const std::string& path, const std::string& text, cv::FileStorage* storage) {
  try {
    storage->open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& exception) {
    ThrowInputError(path, "cannot be parsed as an OpenCV FileStorage file (" + OpenCvReason(exception) + ")",
                    "Check the file's syntax");
  }
  if (!storage->isOpened()) ThrowInputError(path, "cannot be parsed as an OpenCV FileStorage file");
}

// Reads a numeric node: an OpenCV matrix, a flat sequence (one row) or a sequence of equal-length sequences (rows).
// Throws InputError naming the file and the key when the node is anything else.
Eigen::MatrixXd ReadMatrix(const cv::FileNode& node, const std::string& path, const std::string& key) {
  const std::string where_problem = "key " + Quoted(key);
  if (node.isMap()) {
    cv::Mat mat;
    try {
      node >> mat;
    } catch (const cv::Exception& exception) {
      ThrowInputError(path, where_problem + " is not a readable matrix (" + OpenCvReason(exception) + ")");
    }
    if (mat.empty() || mat.channels() != 1 || mat.dims != 2) {
      ThrowInputError(path, where_problem + " is not a single-channel 2-D matrix");
    }
    cv::Mat as_double;
    mat.convertTo(as_double, CV_64F);
    Eigen::MatrixXd matrix(as_double.rows, as_double.cols);
    for (int r = 0; r < as_double.rows; ++r) {
      for (int c = 0; c < as_double.cols; ++c) matrix(r, c) = as_double.at<double>(r, c);
    }
    return matrix;
  }
  if (node.isSeq() && node.size() > 0) {
    const bool nested = node[0].isSeq();
    const int rows = nested ? static_cast<int>(node.size()) : 1;
    const int cols = nested ? static_cast<int>(node[0].size()) : static_cast<int>(node.size());
    Eigen::MatrixXd matrix(rows, cols);
    for (int r = 0; r < rows; ++r) {
      const cv::FileNode row = nested ? node[r] : node;
      if (!row.isSeq() || static_cast<int>(row.size()) != cols) {
        ThrowInputError(path, where_problem + " has rows of different lengths");
      }
      for (int c = 0; c < cols; ++c) {
        if (!row[c].isInt() && !row[c].isReal()) ThrowInputError(path, where_problem + " holds a non-number");
        matrix(r, c) = static_cast<double>(row[c]);
      }
    }
    return matrix;
  }
  ThrowInputError(path, where_problem + " is not a matrix or a sequence of numbers");
}

std::string ShapeText(const Eigen::MatrixXd& matrix) {
  return std::to_string(matrix.rows()) + "x" + std::to_string(matrix.cols());
}

Eigen::MatrixXd RequireMatrix(const cv::FileStorage& storage, const std::string& path, const std::string& key, int rows,
                              int cols) {
  const cv::FileNode node = storage[key];
  if (node.empty()) ThrowInputError(path, "missing key " + Quoted(key), "Add it or recalibrate");
  const Eigen::MatrixXd matrix = ReadMatrix(node, path, key);
  if (matrix.rows() != rows || matrix.cols() != cols) {
    ThrowInputError(path, "key " + Quoted(key) + " is a " + ShapeText(matrix) + " matrix; expected " +
                              std::to_string(rows) + "x" + std::to_string(cols));
  }
  if (!matrix.allFinite()) ThrowInputError(path, "key " + Quoted(key) + " holds non-finite values");
  return matrix;
}

// The elements of a row or column vector, or an error naming the key.
std::vector<double> VectorElements(const Eigen::MatrixXd& matrix, const std::string& path, const std::string& key) {
  if (matrix.rows() != 1 && matrix.cols() != 1) {
    ThrowInputError(path, "key " + Quoted(key) + " is a " + ShapeText(matrix) + " matrix; expected a vector");
  }
  return std::vector<double>(matrix.data(), matrix.data() + matrix.size());
}

// Fills fx fy cx cy from a 3x3 K with no skew and last row (0 0 1).
void SetIntrinsics(const Eigen::MatrixXd& k, const std::string& path, const std::string& key, LensModel* lens) {
  if (k(0, 1) != 0 || k(1, 0) != 0 || k(2, 0) != 0 || k(2, 1) != 0 || k(2, 2) != 1) {
    ThrowInputError(path, "key " + Quoted(key) + " is not of the form [fx 0 cx; 0 fy cy; 0 0 1]",
                    "Skew is not supported");
  }
  lens->fx = k(0, 0);
  lens->fy = k(1, 1);
  lens->cx = k(0, 2);
  lens->cy = k(1, 2);
}

void SetSize(const Eigen::MatrixXd& size, const std::string& path, const std::string& key, LensModel* lens) {
  if (size.size() != 2 || size(0) != std::floor(size(0)) || size(1) != std::floor(size(1)) || !(size(0) > 0) ||
      !(size(1) > 0)) {
    ThrowInputError(path, "key " + Quoted(key) + " must be [width, height] in pixels, two positive integers");
  }
  lens->width = static_cast<int>(size(0));
  lens->height = static_cast<int>(size(1));
}

// `keys` names where the lens came from, for the message.
void CheckLens(const LensModel& lens, const std::string& path, const std::string& what, const std::string& keys) {
  const std::string problem = lens.Check();
  if (!problem.empty()) ThrowInputError(path, "the " + what + " lens from " + keys + " is invalid: " + problem);
}

double ReadOptionalReal(const cv::FileStorage& storage, const std::string& path, const std::string& key,
                        double missing) {
  const cv::FileNode node = storage[key];
  if (node.empty()) return missing;
  if (!node.isReal() && !node.isInt()) ThrowInputError(path, "key " + Quoted(key) + " is not a number");
  return static_cast<double>(node);
}

cv::Mat ToCvMat(const Eigen::MatrixXd& matrix) {
  cv::Mat mat(static_cast<int>(matrix.rows()), static_cast<int>(matrix.cols()), CV_64F);
  for (int r = 0; r < mat.rows; ++r) {
    for (int c = 0; c < mat.cols; ++c) mat.at<double>(r, c) = matrix(r, c);
  }
  return mat;
}

cv::Mat DistortionRow(const LensModel& lens) {
  cv::Mat row(1, static_cast<int>(kNumStriaDistortion), CV_64F);
  for (size_t i = 0; i < kNumStriaDistortion; ++i) row.at<double>(0, static_cast<int>(i)) = lens.dist[i];
  return row;
}

void WriteLens(const std::string& prefix, const LensModel& lens, cv::FileStorage* storage) {
  *storage << prefix + "_size"
           << "[:" << lens.width << lens.height << "]";
  *storage << prefix + "_K" << ToCvMat(lens.K());
  *storage << prefix + "_dist" << DistortionRow(lens);
}

LensModel ReadLens(const cv::FileStorage& storage, const std::string& path, const std::string& prefix) {
  LensModel lens;
  const std::string size_key = prefix + "_size";
  const cv::FileNode size_node = storage[size_key];
  if (size_node.empty()) ThrowInputError(path, "missing key " + Quoted(size_key), "Add it or recalibrate");
  SetSize(ReadMatrix(size_node, path, size_key), path, size_key, &lens);
  SetIntrinsics(RequireMatrix(storage, path, prefix + "_K", 3, 3), path, prefix + "_K", &lens);
  const std::string dist_key = prefix + "_dist";
  const cv::FileNode dist_node = storage[dist_key];
  if (dist_node.empty()) ThrowInputError(path, "missing key " + Quoted(dist_key), "Add it or recalibrate");
  const Eigen::MatrixXd dist_matrix = ReadMatrix(dist_node, path, dist_key);
  const std::vector<double> dist = VectorElements(dist_matrix, path, dist_key);
  if (dist.size() != kNumStriaDistortion || !dist_matrix.allFinite()) {
    ThrowInputError(path, "key " + Quoted(dist_key) + " must hold 5 finite numbers k1 k2 p1 p2 k3; it holds " +
                              std::to_string(dist.size()));
  }
  for (size_t i = 0; i < kNumStriaDistortion; ++i) lens.dist[i] = dist[i];
  CheckLens(lens, path, prefix, Quoted(size_key) + ", " + Quoted(prefix + "_K") + " and " + Quoted(dist_key));
  return lens;
}

// ---------------------------------------------------------------------------------------------------------------
// OpenCV stereo import.

// The first of `keys` present in the file, or "" when none is.
std::string FindKey(const cv::FileStorage& storage, std::initializer_list<const char*> keys) {
  for (const char* key : keys) {
    if (!storage[key].empty()) return key;
  }
  return {};
}

std::string RequireKey(const cv::FileStorage& storage, const std::string& path, const std::string& quantity,
                       std::initializer_list<const char*> keys) {
  const std::string key = FindKey(storage, keys);
  if (key.empty()) {
    std::string names;
    for (const char* candidate : keys) names += (names.empty() ? "" : ", ") + std::string(candidate);
    ThrowInputError(path, "no key for the " + quantity + " (looked for " + names + ")",
                    "Rename the key to one of these");
  }
  return key;
}

// Reads a 4-, 5- or 8+-coefficient OpenCV distortion vector into the five Stria uses; says in `note` what it did.
void ImportDistortion(const cv::FileStorage& storage, const std::string& path, const std::string& key, LensModel* lens,
                      std::string* note) {
  const std::vector<double> coefficients = VectorElements(ReadMatrix(storage[key], path, key), path, key);
  const size_t n = coefficients.size();
  if (n != kOpenCvDistortionWithoutK3 && n != kNumStriaDistortion && n < kMinOpenCvRationalDistortion) {
    ThrowInputError(path, "key " + Quoted(key) + " holds " + std::to_string(n) +
                              " distortion coefficients; expected 4, 5, 8 or more (OpenCV order k1 k2 p1 p2 k3 ...)");
  }
  for (const double value : coefficients) {
    if (!std::isfinite(value)) ThrowInputError(path, "key " + Quoted(key) + " holds non-finite values");
  }
  lens->dist = {0, 0, 0, 0, 0};
  for (size_t i = 0; i < std::min(n, kNumStriaDistortion); ++i) lens->dist[i] = coefficients[i];
  *note = " (" + std::to_string(n) + " coefficients";
  if (n == kOpenCvDistortionWithoutK3) *note += ", k3 = 0";
  size_t dropped = 0;
  for (size_t i = kNumStriaDistortion; i < n; ++i) dropped += coefficients[i] != 0 ? 1 : 0;
  if (dropped > 0) {
    *note += "; " + std::to_string(dropped) +
             " nonzero coefficients beyond k3 were DROPPED: Stria's lens model has k1 k2 p1 p2 k3 only";
    STRIA_LOG(Warning) << path << ": " << key << " has " << dropped
                       << " nonzero coefficients beyond k3 that Stria's lens model cannot represent; dropped";
  }
  *note += ")";
}

}  // namespace

std::string RigCalibration::Check() const {
  const std::string camera_problem = camera.Check();
  if (!camera_problem.empty()) return "camera: " + camera_problem;
  const std::string projector_problem = projector.Check();
  if (!projector_problem.empty()) return "projector: " + projector_problem;
  const std::string rotation_problem = RotationProblem(projector_from_camera.rotation);
  if (!rotation_problem.empty()) return "projector_from_camera rotation " + rotation_problem;
  STRIA_CHECK_OPTION(projector_from_camera.translation.allFinite(), "projector_from_camera translation is not finite");
  return {};
}

std::string OpenCvStereoImportOptions::Check() const {
  STRIA_CHECK_OPTION_GT(camera_width, 0);
  STRIA_CHECK_OPTION_GT(camera_height, 0);
  STRIA_CHECK_OPTION_GT(projector_width, 0);
  STRIA_CHECK_OPTION_GT(projector_height, 0);
  STRIA_CHECK_OPTION(std::isfinite(translation_scale), "translation_scale must be finite");
  STRIA_CHECK_OPTION_GT(translation_scale, 0.0);
  return {};
}

// The optional keys of a calibration run; `run->present` when the file has 'board'.
static void ReadRunInfo(const cv::FileStorage& storage, const std::string& path, CalibrationRunInfo* run) {
  const cv::FileNode board = storage["board"];
  if (board.empty()) return;
  if (!board.isString()) ThrowInputError(path, "key 'board' is not a string", "Recalibrate or fix the file");
  run->present = true;
  run->board = static_cast<std::string>(board);
  const auto read_vector = [&](const char* key, size_t expected, std::vector<double>* out) {
    const cv::FileNode node = storage[key];
    if (node.empty()) return;
    if (!node.isSeq()) ThrowInputError(path, std::string("key '") + key + "' is not a list", "Recalibrate or fix the file");
    node >> *out;
    if (expected > 0 && out->size() != expected) {
      ThrowInputError(path, std::string("key '") + key + "' has " + std::to_string(out->size()) + " values, expected " +
                                std::to_string(expected), "Recalibrate or fix the file");
    }
  };
  std::vector<double> values;
  read_vector("view_rms_px", 0, &run->view_rms_px);
  const cv::FileNode views = storage["view_ids"];
  if (!views.empty() && views.isSeq()) views >> run->views;
  read_vector("camera_sigma", LensModel::kNumParams, &values);
  std::copy(values.begin(), values.end(), run->camera_sigma.begin());
  values.clear();
  read_vector("projector_sigma", LensModel::kNumParams, &values);
  std::copy(values.begin(), values.end(), run->projector_sigma.begin());
  values.clear();
  read_vector("projector_from_camera_R_sigma_deg", 3, &values);
  std::copy(values.begin(), values.end(), run->rotation_sigma_deg.begin());
  values.clear();
  read_vector("projector_from_camera_t_sigma_mm", 3, &values);
  std::copy(values.begin(), values.end(), run->translation_sigma_mm.begin());
  run->heldout_rms_px = ReadOptionalReal(storage, path, "heldout_rms_px", -1);
  run->outliers = static_cast<int>(ReadOptionalReal(storage, path, "outliers", 0));
}

void WriteCalibration(const std::string& path, const RigCalibration& calibration) {
  const std::string problem = calibration.Check();
  STRIA_CHECK(problem.empty()) << "WriteCalibration: invalid calibration: " << problem;
  cv::FileStorage storage(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  WriteLens("camera", calibration.camera, &storage);
  WriteLens("projector", calibration.projector, &storage);
  storage << "projector_from_camera_R" << ToCvMat(calibration.projector_from_camera.rotation);
  storage << "projector_from_camera_t" << ToCvMat(calibration.projector_from_camera.translation);
  if (calibration.rms_camera_px >= 0) storage << "rms_camera_px" << calibration.rms_camera_px;
  if (calibration.rms_projector_px >= 0) storage << "rms_projector_px" << calibration.rms_projector_px;
  if (calibration.rms_stereo_px >= 0) storage << "rms_stereo_px" << calibration.rms_stereo_px;
  const CalibrationRunInfo& run = calibration.run;
  if (run.present) {
    storage << "board" << run.board;
    storage << "view_ids" << run.views;
    storage << "view_rms_px" << run.view_rms_px;
    storage << "camera_sigma" << std::vector<double>(run.camera_sigma.begin(), run.camera_sigma.end());
    storage << "projector_sigma" << std::vector<double>(run.projector_sigma.begin(), run.projector_sigma.end());
    storage << "projector_from_camera_R_sigma_deg"
            << std::vector<double>(run.rotation_sigma_deg.begin(), run.rotation_sigma_deg.end());
    storage << "projector_from_camera_t_sigma_mm"
            << std::vector<double>(run.translation_sigma_mm.begin(), run.translation_sigma_mm.end());
    storage << "heldout_rms_px" << run.heldout_rms_px;
    storage << "outliers" << run.outliers;
  }
  storage << "source" << calibration.source;
  storage << "created" << UtcNowIso8601();
  storage << "stria_version" << STRIA_VERSION;
  WriteFileAtomic(path, storage.releaseAndGetString());
}

RigCalibration ReadCalibration(const std::string& path) {
  std::string text = ReadFile(path);
  // OpenCV recognises YAML only by its "%YAML:1.0" first line; hand-written files may leave it out.
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) ThrowInputError(path, "is empty", "Write or recalibrate the file");
  if (text[first] != '%' && text[first] != '<' && text[first] != '{') text = "%YAML:1.0\n" + text;
  cv::FileStorage storage;
  OpenStorage(path, text, &storage);

  RigCalibration calibration;
  calibration.camera = ReadLens(storage, path, "camera");
  calibration.projector = ReadLens(storage, path, "projector");
  const Eigen::Matrix3d rotation = RequireMatrix(storage, path, "projector_from_camera_R", 3, 3);
  const std::string rotation_problem = RotationProblem(rotation);
  if (!rotation_problem.empty()) {
    ThrowInputError(path, "key 'projector_from_camera_R' " + rotation_problem, "Recalibrate or fix the file");
  }
  calibration.projector_from_camera.rotation = rotation;
  calibration.projector_from_camera.translation = RequireMatrix(storage, path, "projector_from_camera_t", 3, 1);
  calibration.rms_camera_px = ReadOptionalReal(storage, path, "rms_camera_px", -1);
  calibration.rms_projector_px = ReadOptionalReal(storage, path, "rms_projector_px", -1);
  calibration.rms_stereo_px = ReadOptionalReal(storage, path, "rms_stereo_px", -1);
  const cv::FileNode source = storage["source"];
  if (!source.empty()) {
    if (!source.isString()) ThrowInputError(path, "key 'source' is not a string");
    calibration.source = static_cast<std::string>(source);
  }
  ReadRunInfo(storage, path, &calibration.run);
  return calibration;
}

OpenCvStereoImport ImportOpenCvStereo(const std::string& path, const OpenCvStereoImportOptions& options) {
  ThrowIfInvalid(options, "OpenCvStereoImportOptions");
  const std::string text = ReadFile(path);
  cv::FileStorage storage;
  OpenStorage(path, text, &storage);

  OpenCvStereoImport result;
  RigCalibration& calibration = result.calibration;
  std::vector<std::string> lines;
  calibration.camera.width = options.camera_width;
  calibration.camera.height = options.camera_height;
  calibration.projector.width = options.projector_width;
  calibration.projector.height = options.projector_height;
  lines.push_back("camera size " + std::to_string(options.camera_width) + "x" + std::to_string(options.camera_height) +
                  " and projector size " + std::to_string(options.projector_width) + "x" +
                  std::to_string(options.projector_height) + " from the options");

  const std::string camera_k =
      RequireKey(storage, path, "camera K", {"cam_int", "camera_matrix", "cameraMatrix", "K1", "M1", "camera_K"});
  SetIntrinsics(RequireMatrix(storage, path, camera_k, 3, 3), path, camera_k, &calibration.camera);
  lines.push_back("camera K from " + Quoted(camera_k));

  const std::string camera_dist =
      RequireKey(storage, path, "camera distortion", {"cam_dist", "dist_coeffs", "distCoeffs", "D1", "camera_dist"});
  std::string note;
  ImportDistortion(storage, path, camera_dist, &calibration.camera, &note);
  lines.push_back("camera distortion from " + Quoted(camera_dist) + note);

  const std::string projector_k =
      RequireKey(storage, path, "projector K", {"proj_int", "projector_matrix", "K2", "M2", "projector_K"});
  SetIntrinsics(RequireMatrix(storage, path, projector_k, 3, 3), path, projector_k, &calibration.projector);
  lines.push_back("projector K from " + Quoted(projector_k));

  const std::string projector_dist =
      RequireKey(storage, path, "projector distortion", {"proj_dist", "D2", "projector_dist"});
  ImportDistortion(storage, path, projector_dist, &calibration.projector, &note);
  lines.push_back("projector distortion from " + Quoted(projector_dist) + note);

  const std::string rotation_key = RequireKey(storage, path, "rotation R", {"R", "rotation", "roration"});
  const Eigen::MatrixXd rotation_matrix = ReadMatrix(storage[rotation_key], path, rotation_key);
  Eigen::Matrix3d rotation;
  if (rotation_matrix.rows() == 3 && rotation_matrix.cols() == 3) {
    rotation = rotation_matrix;
    lines.push_back("R from " + Quoted(rotation_key) + " (3x3 matrix)");
  } else if (rotation_matrix.size() == 3 && (rotation_matrix.rows() == 1 || rotation_matrix.cols() == 1)) {
    cv::Mat rodrigues = ToCvMat(rotation_matrix);
    cv::Mat rotation_cv;
    cv::Rodrigues(rodrigues.reshape(1, 3), rotation_cv);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) rotation(r, c) = rotation_cv.at<double>(r, c);
    }
    lines.push_back("R from " + Quoted(rotation_key) + " (Rodrigues vector)");
  } else {
    ThrowInputError(path, "key " + Quoted(rotation_key) + " is a " + ShapeText(rotation_matrix) +
                              " matrix; expected a 3x3 rotation or a 3-vector (Rodrigues)");
  }
  const std::string rotation_problem = RotationProblem(rotation);
  if (!rotation_problem.empty()) ThrowInputError(path, "key " + Quoted(rotation_key) + " " + rotation_problem);
  calibration.projector_from_camera.rotation = rotation;

  const std::string translation_key = RequireKey(storage, path, "translation T", {"T", "translation"});
  const std::vector<double> translation =
      VectorElements(ReadMatrix(storage[translation_key], path, translation_key), path, translation_key);
  if (translation.size() != 3) {
    ThrowInputError(path, "key " + Quoted(translation_key) + " holds " + std::to_string(translation.size()) +
                              " numbers; expected a 3-vector");
  }
  calibration.projector_from_camera.translation =
      options.translation_scale * Eigen::Vector3d(translation[0], translation[1], translation[2]);
  std::ostringstream scale_text;
  scale_text << options.translation_scale;
  lines.push_back("T from " + Quoted(translation_key) + " (times translation_scale " + scale_text.str() + ")");

  const std::string rms_key = FindKey(storage, {"rms"});
  if (!rms_key.empty()) {
    calibration.rms_stereo_px = ReadOptionalReal(storage, path, rms_key, -1);
    lines.push_back("stereo RMS from " + Quoted(rms_key));
  }
  calibration.source = "imported from " + path;

  CheckLens(calibration.camera, path, "camera", Quoted(camera_k) + ", " + Quoted(camera_dist) + " and the options");
  CheckLens(calibration.projector, path, "projector",
            Quoted(projector_k) + ", " + Quoted(projector_dist) + " and the options");
  const std::string problem = calibration.Check();
  if (!problem.empty()) ThrowInputError(path, "the imported calibration is invalid: " + problem);

  for (const std::string& line : lines) result.keys_used += line + "\n";
  return result;
}

}  // namespace stria
