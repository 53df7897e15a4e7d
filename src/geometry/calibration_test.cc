#include "geometry/calibration.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <cctype>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

using testing::HasSubstr;

constexpr double kExact = 1e-12;

RigCalibration SampleCalibration() {
  RigCalibration calibration;
  LensModel& camera = calibration.camera;
  camera.width = 1280;
  camera.height = 1024;
  camera.fx = 3452.3925043820541;
  camera.fy = 3449.9238514145177;
  camera.cx = 587.17293548751081;
  camera.cy = 521.44584351677747;
  camera.dist = {-0.22226262394695023, -0.86643245814333847, -7.2788770530214024e-04, -1.6884096076331776e-03,
                 3.1325279903261229};
  LensModel& projector = calibration.projector;
  projector.width = 1024;
  projector.height = 768;
  projector.fx = 1947.1580358005776;
  projector.fy = 1933.992186825865;
  projector.cx = 448.86352818582651;
  projector.cy = 719.9749149589685;
  projector.dist = {-0.091225544619473811, 1.1448484379457189, -2.2695481204305611e-03, -9.3122930706712719e-03,
                    -7.7979215526213101};
  calibration.projector_from_camera = Rigid3d(AxisAngle(Eigen::Vector3d(0.3, -1, 0.2), 0.0712345678901234),
                                              Eigen::Vector3d(39.06311, -278.2645, -61.9474));
  calibration.rms_camera_px = 0.1234567890123;
  calibration.rms_projector_px = 0.25;
  calibration.rms_stereo_px = 0.42542493326352931;
  calibration.source = "stria simulate: \"bench\" #1 'quoted'";
  return calibration;
}

void ExpectLensEqual(const LensModel& a, const LensModel& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_NEAR(a.fx, b.fx, kExact * a.fx);
  EXPECT_NEAR(a.fy, b.fy, kExact * a.fy);
  EXPECT_NEAR(a.cx, b.cx, kExact * a.fx);
  EXPECT_NEAR(a.cy, b.cy, kExact * a.fy);
  for (size_t i = 0; i < a.dist.size(); ++i) EXPECT_NEAR(a.dist[i], b.dist[i], kExact) << "coefficient " << i;
}

cv::Mat ToMat(const Eigen::MatrixXd& matrix) {
  cv::Mat mat(static_cast<int>(matrix.rows()), static_cast<int>(matrix.cols()), CV_64F);
  for (int r = 0; r < mat.rows; ++r) {
    for (int c = 0; c < mat.cols; ++c) mat.at<double>(r, c) = matrix(r, c);
  }
  return mat;
}

cv::Mat DistRow(const LensModel& lens) {
  return (cv::Mat_<double>(1, 5) << lens.dist[0], lens.dist[1], lens.dist[2], lens.dist[3], lens.dist[4]);
}

// Writes a Stria calibration file (YAML, XML or JSON by the extension) by hand from `calibration`, leaving out `skip_key` and writing `replacement`
// under `replace_key`, so that each reader error can be provoked in isolation.
void WriteRigYaml(const std::string& path, const RigCalibration& calibration, const std::string& skip_key = "",
                  const std::string& replace_key = "", const cv::Mat& replacement = cv::Mat()) {
  cv::FileStorage storage(path, cv::FileStorage::WRITE);  // the format follows the extension
  const std::map<std::string, cv::Mat> matrices = {
      {"camera_K", ToMat(calibration.camera.K())},
      {"camera_dist", DistRow(calibration.camera)},
      {"projector_K", ToMat(calibration.projector.K())},
      {"projector_dist", DistRow(calibration.projector)},
      {"projector_from_camera_R", ToMat(calibration.projector_from_camera.rotation)},
      {"projector_from_camera_t", ToMat(calibration.projector_from_camera.translation)}};
  const std::vector<std::string> order = {"camera_size",
                                          "camera_K",
                                          "camera_dist",
                                          "projector_size",
                                          "projector_K",
                                          "projector_dist",
                                          "projector_from_camera_R",
                                          "projector_from_camera_t"};
  for (const std::string& key : order) {
    if (key == skip_key) continue;
    if (key == replace_key) {
      storage << key << replacement;
    } else if (key == "camera_size") {
      storage << key << "[:" << calibration.camera.width << calibration.camera.height << "]";
    } else if (key == "projector_size") {
      storage << key << "[:" << calibration.projector.width << calibration.projector.height << "]";
    } else {
      storage << key << matrices.at(key);
    }
  }
  storage << "source" << calibration.source;
}

std::string ReadCreated(const std::string& path) {
  cv::FileStorage storage(path, cv::FileStorage::READ);
  return static_cast<std::string>(storage["created"]);
}

// "YYYY-MM-DDTHH:MM:SSZ".
bool IsUtcIsoTimestamp(const std::string& text) {
  const std::string pattern = "dddd-dd-ddTdd:dd:ddZ";
  if (text.size() != pattern.size()) return false;
  for (size_t i = 0; i < text.size(); ++i) {
    const bool digit = std::isdigit(static_cast<unsigned char>(text[i])) != 0;
    if (pattern[i] == 'd' ? !digit : text[i] != pattern[i]) return false;
  }
  return true;
}

std::string InputErrorMessage(const std::function<void()>& action) {
  try {
    action();
  } catch (const InputError& error) {
    return error.what();
  }
  ADD_FAILURE() << "no InputError";
  return {};
}

// ---------------------------------------------------------------------------------------------------------------
// RigCalibration::Check

TEST(RigCalibrationTest, CheckAcceptsValidAndNamesTheProblem) {
  const RigCalibration valid = SampleCalibration();
  EXPECT_EQ(valid.Check(), "");
  RigCalibration calibration = valid;
  calibration.camera.fx = -1;
  EXPECT_THAT(calibration.Check(), HasSubstr("camera: fx"));
  calibration = valid;
  calibration.projector.height = 0;
  EXPECT_THAT(calibration.Check(), HasSubstr("projector: height"));
  calibration = valid;
  calibration.projector_from_camera.rotation *= 1.001;
  EXPECT_THAT(calibration.Check(), HasSubstr("rotation"));
  calibration = valid;
  calibration.projector_from_camera.translation.x() = std::nan("");
  EXPECT_THAT(calibration.Check(), HasSubstr("translation"));
}

// ---------------------------------------------------------------------------------------------------------------
// WriteCalibration / ReadCalibration

TEST(CalibrationFileTest, RoundTripIsExact) {
  const std::string path = MakeTestFolder() + "/rig.yaml";
  const RigCalibration written = SampleCalibration();
  WriteCalibration(path, written);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  const RigCalibration read = ReadCalibration(path);
  ExpectLensEqual(read.camera, written.camera);
  ExpectLensEqual(read.projector, written.projector);
  EXPECT_LT((read.projector_from_camera.rotation - written.projector_from_camera.rotation).cwiseAbs().maxCoeff(),
            kExact);
  EXPECT_LT((read.projector_from_camera.translation - written.projector_from_camera.translation).norm(), kExact);
  EXPECT_NEAR(read.rms_camera_px, written.rms_camera_px, kExact);
  EXPECT_NEAR(read.rms_projector_px, written.rms_projector_px, kExact);
  EXPECT_NEAR(read.rms_stereo_px, written.rms_stereo_px, kExact);
  EXPECT_EQ(read.source, written.source);

  const std::string text = ReadFile(path);
  EXPECT_THAT(text, HasSubstr("stria_version: \"0.1.0\""));
  EXPECT_TRUE(IsUtcIsoTimestamp(ReadCreated(path))) << text;
  EXPECT_THAT(text, HasSubstr("camera_size: [ 1280, 1024 ]"));
  EXPECT_THAT(text, HasSubstr("projector_size: [ 1024, 768 ]"));
  // Every key the header promises, in a file that OpenCV itself can read back.
  cv::FileStorage storage(path, cv::FileStorage::READ);
  for (const char* key : {"camera_size", "camera_K", "camera_dist", "projector_size", "projector_K", "projector_dist",
                          "projector_from_camera_R", "projector_from_camera_t", "rms_camera_px", "rms_projector_px",
                          "rms_stereo_px", "source", "created", "stria_version"}) {
    EXPECT_FALSE(storage[key].empty()) << key;
  }
  cv::Mat dist;
  storage["camera_dist"] >> dist;
  EXPECT_EQ(dist.rows, 1);
  EXPECT_EQ(dist.cols, 5);
  cv::Mat t;
  storage["projector_from_camera_t"] >> t;
  EXPECT_EQ(t.rows, 3);
  EXPECT_EQ(t.cols, 1);
}

TEST(CalibrationFileTest, CalibrationRunInfoRoundTripsAndIsOptional) {
  const std::string path = MakeTestFolder() + "/rig.yaml";
  RigCalibration calibration = SampleCalibration();
  CalibrationRunInfo& run = calibration.run;
  run.present = true;
  run.board = "chessboard 9x7 inner corners, 32.75 mm squares";
  run.views = {0, 2, 3};
  run.view_rms_px = {0.11, 0.12, 0.13};
  for (int i = 0; i < LensModel::kNumParams; ++i) {
    run.camera_sigma[i] = 0.1 * (i + 1);
    run.projector_sigma[i] = 0.2 * (i + 1);
  }
  run.rotation_sigma_deg = {0.01, 0.02, 0.03};
  run.translation_sigma_mm = {0.04, 0.05, 0.06};
  run.heldout_rms_px = 0.14;
  run.outliers = 3;
  WriteCalibration(path, calibration);
  const RigCalibration read = ReadCalibration(path);
  ASSERT_TRUE(read.run.present);
  EXPECT_EQ(read.run.board, run.board);
  EXPECT_EQ(read.run.views, run.views);
  EXPECT_EQ(read.run.view_rms_px, run.view_rms_px);
  EXPECT_EQ(read.run.camera_sigma, run.camera_sigma);
  EXPECT_EQ(read.run.projector_sigma, run.projector_sigma);
  EXPECT_EQ(read.run.rotation_sigma_deg, run.rotation_sigma_deg);
  EXPECT_EQ(read.run.translation_sigma_mm, run.translation_sigma_mm);
  EXPECT_EQ(read.run.heldout_rms_px, 0.14);
  EXPECT_EQ(read.run.outliers, 3);
  // Without a run the keys are absent and read back as absent.
  WriteCalibration(path, SampleCalibration());
  EXPECT_EQ(ReadFile(path).find("camera_sigma"), std::string::npos);
  EXPECT_FALSE(ReadCalibration(path).run.present);
}

TEST(CalibrationFileTest, UnknownRmsValuesAreNotWritten) {
  const std::string path = MakeTestFolder() + "/rig.yaml";
  RigCalibration calibration = SampleCalibration();
  calibration.rms_camera_px = -1;
  calibration.rms_stereo_px = -1;
  WriteCalibration(path, calibration);
  const std::string text = ReadFile(path);
  EXPECT_THAT(text, testing::Not(HasSubstr("rms_camera_px")));
  EXPECT_THAT(text, testing::Not(HasSubstr("rms_stereo_px")));
  EXPECT_THAT(text, HasSubstr("rms_projector_px"));
  const RigCalibration read = ReadCalibration(path);
  EXPECT_EQ(read.rms_camera_px, -1);
  EXPECT_EQ(read.rms_stereo_px, -1);
  EXPECT_EQ(read.rms_projector_px, 0.25);
}

TEST(CalibrationFileTest, WritingAnInvalidCalibrationIsABug) {
  RigCalibration calibration = SampleCalibration();
  calibration.camera.width = 0;
  EXPECT_THROW(WriteCalibration(MakeTestFolder() + "/rig.yaml", calibration), InternalError);
}

TEST(CalibrationFileTest, ReadsAHandWrittenFile) {
  // No "%YAML:1.0" line, plain sequences instead of opencv-matrix nodes.
  const std::string path = MakeTestFolder() + "/by_hand.yaml";
  std::ofstream(path) << "camera_size: [640, 480]\n"
                         "camera_K: [[600, 0, 319.5], [0, 601, 239.5], [0, 0, 1]]\n"
                         "camera_dist: [0.1, -0.2, 0, 0, 0]\n"
                         "projector_size: [1024, 768]\n"
                         "projector_K: [[1500, 0, 511.5], [0, 1500, 700], [0, 0, 1]]\n"
                         "projector_dist: [0, 0, 0, 0, 0]\n"
                         "projector_from_camera_R: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n"
                         "projector_from_camera_t: [[-200], [0], [10]]\n";
  const RigCalibration read = ReadCalibration(path);
  EXPECT_EQ(read.camera.width, 640);
  EXPECT_EQ(read.camera.fy, 601);
  EXPECT_EQ(read.camera.cx, 319.5);
  EXPECT_EQ(read.camera.dist[1], -0.2);
  EXPECT_EQ(read.projector.cy, 700);
  EXPECT_EQ(read.projector_from_camera.translation, Eigen::Vector3d(-200, 0, 10));
  EXPECT_EQ(read.rms_stereo_px, -1);
  EXPECT_EQ(read.source, "");
}

TEST(CalibrationFileTest, ReadsXmlAndJsonForms) {
  const std::string folder = MakeTestFolder();
  const RigCalibration written = SampleCalibration();
  for (const std::string name : {"rig.xml", "rig.json"}) {
    const std::string path = folder + "/" + name;
    WriteRigYaml(path, written);
    const RigCalibration read = ReadCalibration(path);
    ExpectLensEqual(read.camera, written.camera);
    ExpectLensEqual(read.projector, written.projector);
    EXPECT_LT((read.projector_from_camera.translation - written.projector_from_camera.translation).norm(), kExact);
    EXPECT_EQ(read.source, written.source);
  }
}

TEST(CalibrationFileTest, MissingOrUnparseableFileNamesTheFile) {
  const std::string folder = MakeTestFolder();
  const std::string missing = folder + "/none.yaml";
  EXPECT_THAT(InputErrorMessage([&] { ReadCalibration(missing); }), HasSubstr(missing));
  const std::string garbage = folder + "/garbage.yaml";
  std::ofstream(garbage) << "%YAML:1.0\ncamera_K: [1, 2,\n  foo: : : 3\n - x\n{";
  EXPECT_THAT(InputErrorMessage([&] { ReadCalibration(garbage); }), HasSubstr(garbage));
  const std::string empty = folder + "/empty.yaml";
  std::ofstream(empty) << "";
  EXPECT_THAT(InputErrorMessage([&] { ReadCalibration(empty); }), HasSubstr(empty));
}

TEST(CalibrationFileTest, EachMissingKeyIsNamed) {
  const std::string folder = MakeTestFolder();
  for (const std::string key : {"camera_size", "camera_K", "camera_dist", "projector_size", "projector_K",
                                "projector_dist", "projector_from_camera_R", "projector_from_camera_t"}) {
    const std::string path = folder + "/without_" + key + ".yaml";
    WriteRigYaml(path, SampleCalibration(), key);
    const std::string message = InputErrorMessage([&] { ReadCalibration(path); });
    EXPECT_THAT(message, HasSubstr(path));
    EXPECT_THAT(message, HasSubstr("missing key '" + key + "'"));
  }
}

TEST(CalibrationFileTest, WrongShapesAndValuesNameTheKey) {
  const std::string folder = MakeTestFolder();
  const RigCalibration calibration = SampleCalibration();
  struct Case {
    std::string key;
    cv::Mat value;
    std::string expected;
  };
  const Eigen::Matrix3d rotation = calibration.projector_from_camera.rotation;
  Eigen::Matrix3d shear = Eigen::Matrix3d::Identity();
  shear(0, 1) = 0.01;  // det = 1 but not orthonormal
  Eigen::Matrix3d skewed_k = calibration.camera.K();
  skewed_k(0, 1) = 0.5;
  const std::vector<Case> cases = {
      {"camera_K", cv::Mat::eye(2, 3, CV_64F), "is a 2x3 matrix; expected 3x3"},
      {"projector_K", ToMat(skewed_k), "is not of the form"},
      {"camera_dist", (cv::Mat_<double>(1, 4) << 0.1, 0, 0, 0), "must hold 5"},
      {"projector_from_camera_R", ToMat(1.01 * rotation), "is not a rotation"},
      {"projector_from_camera_R", ToMat(shear), "is not a rotation"},
      {"projector_from_camera_R", cv::Mat::eye(3, 1, CV_64F), "expected 3x3"},
      {"projector_from_camera_t", cv::Mat::zeros(1, 3, CV_64F), "expected 3x1"},
      {"camera_K", (cv::Mat_<double>(3, 3) << -5, 0, 300, 0, 5, 200, 0, 0, 1), "is invalid: fx = -5"},
  };
  int index = 0;
  for (const Case& c : cases) {
    const std::string path = folder + "/case" + std::to_string(index++) + ".yaml";
    WriteRigYaml(path, calibration, "", c.key, c.value);
    const std::string message = InputErrorMessage([&] { ReadCalibration(path); });
    EXPECT_THAT(message, HasSubstr(path));
    EXPECT_THAT(message, HasSubstr(c.expected));
    EXPECT_THAT(message, HasSubstr("'" + c.key + "'"));
  }
  // A size that is not two positive integers.
  const std::string path = folder + "/bad_size.yaml";
  WriteRigYaml(path, calibration, "", "camera_size", (cv::Mat_<double>(1, 2) << 1280.5, 1024));
  EXPECT_THAT(InputErrorMessage([&] { ReadCalibration(path); }), HasSubstr("'camera_size'"));
}

// ---------------------------------------------------------------------------------------------------------------
// ImportOpenCvStereo

OpenCvStereoImportOptions Sizes() {
  OpenCvStereoImportOptions options;
  options.camera_width = 1280;
  options.camera_height = 1024;
  options.projector_width = 1024;
  options.projector_height = 768;
  return options;
}

TEST(ImportOpenCvStereoTest, KaminoStyleXml) {
  const std::string path = MakeTestFolder() + "/calibration_result.xml";
  const RigCalibration truth = SampleCalibration();
  {
    cv::FileStorage storage(path, cv::FileStorage::WRITE);
    storage << "img_shape" << (cv::Mat_<double>(2, 1) << 1024, 1280);
    storage << "rms" << 0.42542493326352931;
    storage << "cam_int" << ToMat(truth.camera.K()) << "cam_dist" << DistRow(truth.camera);
    storage << "proj_int" << ToMat(truth.projector.K()) << "proj_dist" << DistRow(truth.projector);
    storage << "roration" << ToMat(truth.projector_from_camera.rotation);
    storage << "translation" << ToMat(truth.projector_from_camera.translation);
  }
  const OpenCvStereoImport imported = ImportOpenCvStereo(path, Sizes());
  const RigCalibration& calibration = imported.calibration;
  ExpectLensEqual(calibration.camera, truth.camera);
  ExpectLensEqual(calibration.projector, truth.projector);
  EXPECT_LT((calibration.projector_from_camera.rotation - truth.projector_from_camera.rotation).norm(), kExact);
  EXPECT_LT((calibration.projector_from_camera.translation - truth.projector_from_camera.translation).norm(), kExact);
  EXPECT_NEAR(calibration.rms_stereo_px, 0.42542493326352931, kExact);
  EXPECT_EQ(calibration.rms_camera_px, -1);
  EXPECT_EQ(calibration.source, "imported from " + path);
  EXPECT_THAT(imported.keys_used, HasSubstr("camera K from 'cam_int'"));
  EXPECT_THAT(imported.keys_used, HasSubstr("camera distortion from 'cam_dist' (5 coefficients)"));
  EXPECT_THAT(imported.keys_used, HasSubstr("projector K from 'proj_int'"));
  EXPECT_THAT(imported.keys_used, HasSubstr("projector distortion from 'proj_dist'"));
  EXPECT_THAT(imported.keys_used, HasSubstr("R from 'roration' (3x3 matrix)"));
  EXPECT_THAT(imported.keys_used, HasSubstr("T from 'translation'"));
  EXPECT_THAT(imported.keys_used, HasSubstr("stereo RMS from 'rms'"));
  EXPECT_THAT(imported.keys_used, testing::Not(HasSubstr("DROPPED")));
}

TEST(ImportOpenCvStereoTest, YamlWithRodriguesShortAndLongDistortionAndScale) {
  const std::string path = MakeTestFolder() + "/stereo.yml";
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 0.9, -0.1).normalized();
  const double angle = 0.15;
  const Eigen::Vector3d t_metres(0.12, -0.01, 0.03);
  {
    cv::FileStorage storage(path, cv::FileStorage::WRITE);
    storage << "cameraMatrix" << (cv::Mat_<double>(3, 3) << 1400, 0, 640, 0, 1401, 512, 0, 0, 1);
    storage << "distCoeffs" << (cv::Mat_<double>(1, 4) << -0.1, 0.05, 0.001, -0.002);
    storage << "K2" << (cv::Mat_<double>(3, 3) << 1900, 0, 500, 0, 1899, 700, 0, 0, 1);
    storage << "D2" << (cv::Mat_<double>(8, 1) << 0.01, 0.02, 0.003, 0.004, 0.05, 0.6, 0, 0.7);
    storage << "R" << (cv::Mat_<double>(3, 1) << angle * axis.x(), angle * axis.y(), angle * axis.z());
    storage << "T" << (cv::Mat_<double>(1, 3) << t_metres.x(), t_metres.y(), t_metres.z());
  }
  OpenCvStereoImportOptions options = Sizes();
  options.translation_scale = 1000;  // metres to mm
  const OpenCvStereoImport imported = ImportOpenCvStereo(path, options);
  const RigCalibration& calibration = imported.calibration;
  EXPECT_EQ(calibration.camera.fy, 1401);
  EXPECT_EQ(calibration.camera.dist, (std::array<double, 5>{-0.1, 0.05, 0.001, -0.002, 0}));
  EXPECT_EQ(calibration.projector.cx, 500);
  EXPECT_EQ(calibration.projector.dist, (std::array<double, 5>{0.01, 0.02, 0.003, 0.004, 0.05}));
  EXPECT_LT((calibration.projector_from_camera.rotation - AxisAngle(axis, angle)).cwiseAbs().maxCoeff(), kExact);
  EXPECT_LT((calibration.projector_from_camera.translation - 1000 * t_metres).norm(), kExact);
  EXPECT_EQ(calibration.camera.width, 1280);
  EXPECT_EQ(calibration.projector.height, 768);
  EXPECT_EQ(calibration.rms_stereo_px, -1);
  EXPECT_THAT(imported.keys_used, HasSubstr("camera K from 'cameraMatrix'"));
  EXPECT_THAT(imported.keys_used, HasSubstr("'distCoeffs' (4 coefficients, k3 = 0)"));
  EXPECT_THAT(imported.keys_used, HasSubstr("'D2' (8 coefficients; 2 nonzero coefficients beyond k3 were DROPPED"));
  EXPECT_THAT(imported.keys_used, HasSubstr("R from 'R' (Rodrigues vector)"));
  EXPECT_THAT(imported.keys_used, HasSubstr("times translation_scale 1000"));
}

TEST(ImportOpenCvStereoTest, JsonWithZeroRationalTerms) {
  const std::string path = MakeTestFolder() + "/stereo.json";
  {
    cv::FileStorage storage(path, cv::FileStorage::WRITE);
    storage << "M1" << (cv::Mat_<double>(3, 3) << 1400, 0, 640, 0, 1401, 512, 0, 0, 1);
    storage << "D1" << (cv::Mat_<double>(1, 5) << -0.1, 0.05, 0.001, -0.002, 0.3);
    storage << "M2" << (cv::Mat_<double>(3, 3) << 1900, 0, 500, 0, 1899, 700, 0, 0, 1);
    cv::Mat d2 = cv::Mat::zeros(1, 14, CV_64F);
    d2.at<double>(0, 0) = 0.02;
    storage << "D2" << d2;
    storage << "R" << (cv::Mat_<double>(1, 3) << 0, 0, 0);
    storage << "T" << (cv::Mat_<double>(3, 1) << -150, 0, 5);
  }
  const OpenCvStereoImport imported = ImportOpenCvStereo(path, Sizes());
  EXPECT_EQ(imported.calibration.camera.dist[4], 0.3);
  EXPECT_EQ(imported.calibration.projector.dist[0], 0.02);
  EXPECT_LT((imported.calibration.projector_from_camera.rotation - Eigen::Matrix3d::Identity()).norm(), kExact);
  EXPECT_EQ(imported.calibration.projector_from_camera.translation, Eigen::Vector3d(-150, 0, 5));
  EXPECT_THAT(imported.keys_used, HasSubstr("'D2' (14 coefficients)"));
  EXPECT_THAT(imported.keys_used, testing::Not(HasSubstr("DROPPED")));
}

TEST(ImportOpenCvStereoTest, ErrorsNameTheFileAndTheQuantity) {
  const std::string folder = MakeTestFolder();
  const std::string no_projector = folder + "/no_projector.yml";
  {
    cv::FileStorage storage(no_projector, cv::FileStorage::WRITE);
    storage << "K1" << cv::Mat::eye(3, 3, CV_64F) << "D1" << cv::Mat::zeros(1, 5, CV_64F);
    storage << "D2" << cv::Mat::zeros(1, 5, CV_64F) << "R" << cv::Mat::eye(3, 3, CV_64F);
    storage << "T" << cv::Mat::zeros(3, 1, CV_64F);
  }
  std::string message = InputErrorMessage([&] { ImportOpenCvStereo(no_projector, Sizes()); });
  EXPECT_THAT(message, HasSubstr(no_projector));
  EXPECT_THAT(message, HasSubstr("projector K"));

  const std::string three_coefficients = folder + "/three.yml";
  {
    cv::FileStorage storage(three_coefficients, cv::FileStorage::WRITE);
    storage << "K1" << cv::Mat::eye(3, 3, CV_64F) << "D1" << cv::Mat::zeros(1, 3, CV_64F);
    storage << "K2" << cv::Mat::eye(3, 3, CV_64F) << "D2" << cv::Mat::zeros(1, 5, CV_64F);
    storage << "R" << cv::Mat::eye(3, 3, CV_64F) << "T" << cv::Mat::zeros(3, 1, CV_64F);
  }
  message = InputErrorMessage([&] { ImportOpenCvStereo(three_coefficients, Sizes()); });
  EXPECT_THAT(message, HasSubstr(three_coefficients));
  EXPECT_THAT(message, HasSubstr("'D1' holds 3 distortion coefficients"));

  const std::string not_rotation = folder + "/not_rotation.yml";
  {
    cv::FileStorage storage(not_rotation, cv::FileStorage::WRITE);
    storage << "K1" << cv::Mat::eye(3, 3, CV_64F) << "D1" << cv::Mat::zeros(1, 5, CV_64F);
    storage << "K2" << cv::Mat::eye(3, 3, CV_64F) << "D2" << cv::Mat::zeros(1, 5, CV_64F);
    storage << "rotation" << 2 * cv::Mat::eye(3, 3, CV_64F) << "translation" << cv::Mat::zeros(2, 1, CV_64F);
  }
  message = InputErrorMessage([&] { ImportOpenCvStereo(not_rotation, Sizes()); });
  EXPECT_THAT(message, HasSubstr("'rotation' is not a rotation"));

  const std::string missing = folder + "/missing.xml";
  EXPECT_THAT(InputErrorMessage([&] { ImportOpenCvStereo(missing, Sizes()); }), HasSubstr(missing));

  OpenCvStereoImportOptions no_size;
  EXPECT_THAT(InputErrorMessage([&] { ImportOpenCvStereo(no_projector, no_size); }), HasSubstr("camera_width"));
  OpenCvStereoImportOptions bad_scale = Sizes();
  bad_scale.translation_scale = 0;
  EXPECT_THAT(InputErrorMessage([&] { ImportOpenCvStereo(no_projector, bad_scale); }), HasSubstr("translation_scale"));
}

TEST(ImportOpenCvStereoTest, RealKaminoFirstCommitCalibration) {
  const std::string datasets = SharedDatasetsDir();
  if (datasets.empty()) GTEST_SKIP() << "../shared/datasets is absent (a clone outside the development machines)";
  const std::string path = datasets + "/kamino-procam-graycode/calibration_result.first_commit_ccf1cd8.xml";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is absent";
  const OpenCvStereoImport imported = ImportOpenCvStereo(path, Sizes());
  const RigCalibration& calibration = imported.calibration;
  std::printf("%s", imported.keys_used.c_str());
  // The values SOURCE.md states for this file.
  EXPECT_NEAR(calibration.camera.fx, 3452.4, 0.05);
  EXPECT_NEAR(calibration.camera.fy, 3449.9, 0.05);
  EXPECT_NEAR(calibration.camera.cx, 587.2, 0.05);
  EXPECT_NEAR(calibration.camera.cy, 521.4, 0.05);
  EXPECT_NEAR(calibration.projector.fx, 1947, 0.5);
  EXPECT_NEAR(calibration.projector.fy, 1934, 0.5);
  EXPECT_NEAR(calibration.projector.cx, 449, 0.5);
  EXPECT_NEAR(calibration.projector.cy, 720, 0.5);
  EXPECT_NEAR(calibration.projector_from_camera.translation.x(), 39.1, 0.05);
  EXPECT_NEAR(calibration.projector_from_camera.translation.y(), -278.3, 0.05);
  EXPECT_NEAR(calibration.projector_from_camera.translation.z(), -61.9, 0.05);
  EXPECT_NEAR(calibration.rms_stereo_px, 0.425, 0.001);
  EXPECT_EQ(calibration.camera.width, 1280);
  EXPECT_EQ(calibration.projector.width, 1024);
  EXPECT_THAT(imported.keys_used, HasSubstr("R from 'roration'"));
  EXPECT_EQ(calibration.Check(), "");
  // The import writes and reads back as a Stria calibration.
  const std::string copy = MakeTestFolder() + "/kamino.yaml";
  WriteCalibration(copy, calibration);
  const RigCalibration read = ReadCalibration(copy);
  ExpectLensEqual(read.camera, calibration.camera);
  ExpectLensEqual(read.projector, calibration.projector);
  EXPECT_EQ(read.source, calibration.source);
}

}  // namespace
}  // namespace stria
