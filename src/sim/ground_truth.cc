#include "sim/ground_truth.h"

#include <vector>

#include <opencv2/core.hpp>
#include <yaml-cpp/yaml.h>

#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"

namespace stria {
namespace {

constexpr int kYamlDoublePrecision = 17;  // round-trips every double
constexpr int kMaxLabel = static_cast<int>(TruthLabel::kLit);

std::string Join(const std::string& folder, const char* name) { return folder + "/" + name; }

void EmitVector(YAML::Emitter& out, const char* key, const Eigen::Vector3d& value) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq << value.x() << value.y() << value.z()
      << YAML::EndSeq;
}

std::string SceneYaml(const GroundTruth& truth) {
  YAML::Emitter out;
  out.SetDoublePrecision(kYamlDoublePrecision);
  out << YAML::BeginMap;
  out << YAML::Key << "scene" << YAML::Value << truth.scene;
  out << YAML::Key << "primitives" << YAML::Value << YAML::BeginSeq;
  for (const ScenePrimitive& primitive : truth.primitives) {
    out << YAML::BeginMap;
    out << YAML::Key << "kind" << YAML::Value << primitive.kind;
    out << YAML::Key << "surface_id" << YAML::Value << primitive.surface_id;
    if (primitive.kind == "sphere") {
      EmitVector(out, "center", primitive.center);
      out << YAML::Key << "radius" << YAML::Value << primitive.radius;
    } else {
      EmitVector(out, "normal", primitive.normal);
      out << YAML::Key << "offset" << YAML::Value << primitive.offset;
    }
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

template <typename T>
T Required(const YAML::Node& node, const char* key, const std::string& path, const std::string& where) {
  const YAML::Node value = node[key];
  if (!value) ThrowInputError(path, where + " has no key '" + key + "'", "Re-run the simulation");
  try {
    return value.as<T>();
  } catch (const YAML::Exception&) {
    ThrowInputError(path, where + ": key '" + key + "' is malformed", "Re-run the simulation");
  }
}

Eigen::Vector3d RequiredVector(const YAML::Node& node, const char* key, const std::string& path,
                               const std::string& where) {
  const std::vector<double> values = Required<std::vector<double>>(node, key, path, where);
  if (values.size() != 3) ThrowInputError(path, where + ": key '" + key + "' must hold 3 numbers");
  return Eigen::Vector3d(values[0], values[1], values[2]);
}

void ReadSceneYaml(const std::string& path, GroundTruth* truth) {
  YAML::Node root;
  try {
    root = YAML::Load(ReadFile(path));
  } catch (const YAML::Exception& e) {
    ThrowInputError(path, "is not valid YAML (line " + std::to_string(e.mark.line + 1) + ")", "Re-run the simulation");
  }
  if (!root.IsMap()) ThrowInputError(path, "is not a YAML map", "Re-run the simulation");
  truth->scene = Required<std::string>(root, "scene", path, "the file");
  const YAML::Node primitives = root["primitives"];
  if (!primitives) ThrowInputError(path, "the file has no key 'primitives'", "Re-run the simulation");
  if (!primitives.IsSequence()) ThrowInputError(path, "key 'primitives' is not a list", "Re-run the simulation");
  truth->primitives.clear();
  for (size_t i = 0; i < primitives.size(); ++i) {
    const YAML::Node node = primitives[i];
    const std::string where = "primitive " + std::to_string(i);
    ScenePrimitive primitive;
    primitive.kind = Required<std::string>(node, "kind", path, where);
    primitive.surface_id = Required<int>(node, "surface_id", path, where);
    if (primitive.kind == "sphere") {
      primitive.center = RequiredVector(node, "center", path, where);
      primitive.radius = Required<double>(node, "radius", path, where);
    } else if (primitive.kind == "plane") {
      primitive.normal = RequiredVector(node, "normal", path, where);
      primitive.offset = Required<double>(node, "offset", path, where);
    } else {
      ThrowInputError(path, where + " has kind '" + primitive.kind + "'; expected plane or sphere");
    }
    truth->primitives.push_back(primitive);
  }
}

cv::Mat ReadMap(const std::string& path, int type, const cv::Size& size, const char* what) {
  const cv::Mat image = ReadImage(path);
  if (image.type() != type) ThrowInputError(path, std::string("is not ") + what, "Re-run the simulation");
  if (!size.empty() && image.size() != size) {
    ThrowInputError(path,
                    "is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ", expected " +
                        std::to_string(size.width) + "x" + std::to_string(size.height) + " like u.tiff",
                    "Re-run the simulation");
  }
  return image;
}

}  // namespace

void WriteGroundTruth(const std::string& folder, const GroundTruth& truth) {
  const cv::Size size = truth.u.size();
  STRIA_CHECK(!size.empty());
  STRIA_CHECK(truth.u.type() == CV_32FC1 && truth.v.type() == CV_32FC1 && truth.depth.type() == CV_32FC1);
  STRIA_CHECK_EQ(truth.normal.type(), CV_32FC3);
  STRIA_CHECK_EQ(truth.label.type(), CV_8UC1);
  STRIA_CHECK_EQ(truth.surface_id.type(), CV_16UC1);
  STRIA_CHECK_EQ(truth.mixed.type(), CV_8UC1);
  STRIA_CHECK(truth.v.size() == size && truth.depth.size() == size && truth.normal.size() == size &&
              truth.label.size() == size && truth.surface_id.size() == size && truth.mixed.size() == size);
  MakeDirectories(folder);
  WriteFloatTiff(Join(folder, "u.tiff"), truth.u);
  WriteFloatTiff(Join(folder, "v.tiff"), truth.v);
  WriteFloatTiff(Join(folder, "depth.tiff"), truth.depth);
  WriteFloatTiff(Join(folder, "normal.tiff"), truth.normal);
  WritePng(Join(folder, "label.png"), truth.label);
  WritePng(Join(folder, "surface_id.png"), truth.surface_id);
  WritePng(Join(folder, "mixed.png"), truth.mixed);
  WriteFileAtomic(Join(folder, "scene.yaml"), SceneYaml(truth));
  WriteCalibration(Join(folder, "calibration.yaml"), truth.calibration);
}

GroundTruth ReadGroundTruth(const std::string& folder) {
  GroundTruth truth;
  truth.u = ReadMap(Join(folder, "u.tiff"), CV_32FC1, cv::Size(), "a single-channel float32 TIFF");
  const cv::Size size = truth.u.size();
  truth.v = ReadMap(Join(folder, "v.tiff"), CV_32FC1, size, "a single-channel float32 TIFF");
  truth.depth = ReadMap(Join(folder, "depth.tiff"), CV_32FC1, size, "a single-channel float32 TIFF");
  truth.normal = ReadMap(Join(folder, "normal.tiff"), CV_32FC3, size, "a 3-channel float32 TIFF");
  truth.label = ReadMap(Join(folder, "label.png"), CV_8UC1, size, "an 8-bit grey PNG");
  double max_label = 0;
  cv::minMaxLoc(truth.label, nullptr, &max_label);
  if (max_label > kMaxLabel) {
    ThrowInputError(Join(folder, "label.png"), "holds label " + std::to_string(static_cast<int>(max_label)) +
                                                   "; labels are 0 (background), 1 (shadow) and 2 (lit)");
  }
  truth.surface_id = ReadMap(Join(folder, "surface_id.png"), CV_16UC1, size, "a 16-bit grey PNG");
  truth.mixed = ReadMap(Join(folder, "mixed.png"), CV_8UC1, size, "an 8-bit grey PNG");
  ReadSceneYaml(Join(folder, "scene.yaml"), &truth);
  const std::string calibration_path = Join(folder, "calibration.yaml");
  truth.calibration = ReadCalibration(calibration_path);
  if (truth.calibration.camera.width != size.width || truth.calibration.camera.height != size.height) {
    ThrowInputError(calibration_path,
                    "its camera is " + std::to_string(truth.calibration.camera.width) + "x" +
                        std::to_string(truth.calibration.camera.height) + " but the truth maps are " +
                        std::to_string(size.width) + "x" + std::to_string(size.height),
                    "Re-run the simulation");
  }
  return truth;
}

}  // namespace stria
