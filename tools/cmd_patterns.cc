#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "flags.h"
#include "pattern/gray_code.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/logging.h"

namespace stria {

int RunPatterns(int argc, char** argv) {
  GrayCodeOptions code;
  std::string out;
  std::string order = "stria";
  bool columns_only = false;
  FlagParser flags("patterns",
                   "stria patterns: write the projector images of a Gray-code sequence as PNG files.\n\n"
                   "Example:\n"
                   "  stria patterns --projector 912x1140 --out patterns/\n\n"
                   "Files are named NN_<pattern>.png in projection order (00_white.png, 01_black.png,\n"
                   "02_col_b9.png, ...); --order opencv gives OpenCV GrayCodePattern's order instead.");
  flags.AddSize("projector", &code.projector_width, &code.projector_height, "projector size WxH in pixels");
  flags.AddString("out", &out, "folder to write");
  flags.AddString("order", &order, "stria (white, black, columns, rows) or opencv (columns, rows, white, black)");
  flags.AddBool("columns-only", &columns_only, "column codes only");
  flags.AddInt("lowest-bit", &code.lowest_bit, "lowest projected bit (0 = all)");
  flags.AddBool("inverses", &code.inverses, "each bit followed by its inverse");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  if (order == "opencv") {
    const GrayCodeOptions opencv = OpenCvGrayCodeOrder(code.projector_width, code.projector_height);
    code.white_black = opencv.white_black;
  } else if (order != "stria") {
    ThrowInputError("stria patterns --order", "'" + order + "' is not stria or opencv");
  }
  if (columns_only) code.rows = false;
  const std::vector<GrayFrame> frames = GrayCodeFrames(code);
  MakeDirectories(out);
  for (size_t i = 0; i < frames.size(); ++i) {
    char prefix[32];
    std::snprintf(prefix, sizeof(prefix), "%02zu_", i);
    const std::string name = prefix + GrayFrameName(frames[i]) + ".png";
    WritePng((std::filesystem::path(out) / name).string(), RenderGrayFrame(code, frames[i]));
  }
  STRIA_LOG(Info) << frames.size() << " patterns of " << code.projector_width << "x" << code.projector_height
                  << " written to " << out;
  return 0;
}

}  // namespace stria
