#include <cstdio>
#include <cstring>

#include "commands.h"
#include "flags.h"
#include "geometry/calibration.h"
#include "util/error.h"
#include "util/logging.h"

namespace stria {
namespace {

int RunCalibrationImport(int argc, char** argv) {
  OpenCvStereoImportOptions options;
  std::string file;
  std::string format;
  std::string out;
  FlagParser flags("calibration import",
                   "stria calibration import: convert an OpenCV stereo calibration into a Stria calibration file.\n\n"
                   "Example:\n"
                   "  stria calibration import calibration_result.xml --format opencv-stereo \\\n"
                   "      --camera-size 1280x1024 --projector-size 1024x768 --out rig.yaml\n\n"
                   "The file holds camera and projector K and distortion, and R, T with X_proj = R X_cam + T\n"
                   "(cv::stereoCalibrate with the camera first). Common key names are accepted; the command\n"
                   "says which it used. T keeps the file's units; --translation-scale converts (to mm).");
  flags.AddPositional("FILE", &file, "OpenCV FileStorage file (XML, YAML or JSON)");
  flags.AddString("format", &format, "opencv-stereo");
  flags.AddSize("camera-size", &options.camera_width, &options.camera_height, "camera image size WxH");
  flags.AddSize("projector-size", &options.projector_width, &options.projector_height, "projector size WxH");
  flags.AddDouble("translation-scale", &options.translation_scale, "multiplies T (e.g. 1000 for metres)");
  flags.AddString("out", &out, "Stria calibration file to write (.yaml)");
  flags.Require("format");
  flags.Require("camera-size");
  flags.Require("projector-size");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 3)) return 0;
  if (format != "opencv-stereo") {
    ThrowInputError("stria calibration import --format", "'" + format + "' is not a format Stria imports",
                    "Use --format opencv-stereo");
  }
  const OpenCvStereoImport imported = ImportOpenCvStereo(file, options);
  WriteCalibration(out, imported.calibration);
  std::printf("%s\nwritten to %s\n", imported.keys_used.c_str(), out.c_str());
  return 0;
}

}  // namespace

int RunCalibration(int argc, char** argv) {
  if (argc >= 3 && std::strcmp(argv[2], "import") == 0) return RunCalibrationImport(argc, argv);
  std::printf(
      "stria calibration: calibration files.\n\n"
      "Example:\n"
      "  stria calibration import calibration_result.xml --format opencv-stereo \\\n"
      "      --camera-size 1280x1024 --projector-size 1024x768 --out rig.yaml\n\n"
      "Subcommands:\n"
      "  import   convert an OpenCV stereo calibration file\n");
  if (argc >= 3 && std::strcmp(argv[2], "--help") != 0) {
    ThrowInputError("stria calibration", std::string("unknown subcommand '") + argv[2] + "'");
  }
  return argc >= 3 ? 0 : 1;
}

}  // namespace stria
