#include "commands.h"
#include "flags.h"
#include "pipeline/import.h"
#include "util/error.h"

namespace stria {

int RunImport(int argc, char** argv) {
  OpenCvGrayCodeImportOptions options;
  std::string from;
  std::string out;
  FlagParser flags("import",
                   "stria import: make a session from another tool's captured images, referenced in place.\n\n"
                   "Example (the kamino410/procam-calibration sample, 1024x768 projector):\n"
                   "  stria import --from opencv-graycode --images capture_0 --projector 1024x768 \\\n"
                   "      --calibration rig.yaml --out sessions/pose0\n"
                   "  stria reconstruct sessions/pose0 --out sessions/pose0/reconstruction --fit-plane\n\n"
                   "opencv-graycode: the images, in sorted name order, are OpenCV GrayCodePattern's sequence:\n"
                   "columns then rows, most significant bit first, each pattern then its inverse, then white,\n"
                   "then black.");
  flags.AddString("from", &from, "the capture's layout: opencv-graycode");
  flags.AddString("images", &options.images, "folder of captured images");
  flags.AddSize("projector", &options.projector_width, &options.projector_height, "projector size WxH");
  flags.AddString("out", &out, "session folder to write (only its manifest is written)");
  flags.AddString("calibration", &options.calibration, "Stria calibration file to record with the session");
  flags.AddString("camera-id", &options.camera_id, "camera name to record");
  flags.AddBool("overwrite", &options.overwrite, "replace an existing manifest in --out");
  flags.Require("from");
  flags.Require("images");
  flags.Require("projector");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  if (from != "opencv-graycode") {
    ThrowInputError("stria import --from", "'" + from + "' is not a layout Stria imports",
                    "Use --from opencv-graycode");
  }
  ImportOpenCvGrayCode(options, out);
  return 0;
}

}  // namespace stria
