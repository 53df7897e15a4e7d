#include <cstdio>
#include <string>
#include <vector>

#include "capture/session.h"
#include "commands.h"
#include "flags.h"
#include "pipeline/reconstruct.h"

namespace stria {

int RunReconstruct(int argc, char** argv) {
  ReconstructOptions options;
  std::string session;
  std::string out;
  bool subpixel = options.decode.subpixel;
  FlagParser flags("reconstruct",
                   "stria reconstruct: decode a Gray-code session and triangulate it into a point cloud.\n\n"
                   "Example:\n"
                   "  stria simulate --scene plane --out scan1\n"
                   "  stria reconstruct scan1 --out scan1/reconstruction\n\n"
                   "A multi-view session (stria simulate --views 12) is reconstructed view by view into\n"
                   "OUT/view_<k>/ unless --view picks one.\n"
                   "Writes cloud.ply (x y z mm, colour, confidence), depth.tiff (float mm, NaN = no point),\n"
                   "u/v/confidence maps and previews, and report.json (accuracy against the truth when the\n"
                   "session has ground truth).");
  flags.AddPositional("SESSION", &session, "session folder (stria simulate, stria import, or a recording)");
  flags.AddString("out", &out, "output folder");
  flags.AddString("calibration", &options.calibration_path,
                  "calibration file; default: the one recorded with the session");
  int view = -1;
  flags.AddInt("view", &view, "which view of the session; default: every view (into OUT/view_<k>/ when several)");
  flags.AddDouble("min-contrast", &options.decode.min_contrast, "white - black threshold, fraction of full scale");
  flags.AddDouble("min-bit-margin", &options.decode.min_bit_margin,
                  "|pattern - inverse| threshold, fraction of full scale");
  flags.AddBool("subpixel", &subpixel, "sub-pixel projector coordinates from stripe edges");
  flags.AddBool("robust-bits", &options.decode.robust_bits,
                "classify bits robustly under indirect light (Xu & Aliaga 2007)");
  bool filter = !options.skip_filter;
  flags.AddBool("filter", &filter, "remove pixels that disagree with their neighbours (mixed pixels at edges)");
  flags.AddDouble("filter-max-deviation", &options.filter.max_deviation_px,
                  "filter: largest disagreement kept, projector px");
  flags.AddDouble("max-gap", &options.triangulate.max_gap_mm, "ray-ray: drop points whose rays miss by more, mm");
  flags.AddDouble("min-depth", &options.triangulate.min_depth_mm, "nearest depth kept, mm");
  flags.AddDouble("max-depth", &options.triangulate.max_depth_mm, "farthest depth kept, mm");
  flags.AddBool("fit-plane", &options.fit_plane, "fit a plane to all points and report its RMS (flat targets)");
  flags.AddBool("previews", &options.write_previews, "write false-colour PNG previews");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  options.decode.subpixel = subpixel;
  options.skip_filter = !filter;
  if (view >= 0) {
    options.view = view;
    const ReconstructSummary summary = Reconstruct(session, out, options);
    std::printf("%s\n", summary.BriefReport().c_str());
    return 0;
  }
  const std::vector<int> views = Session::Open(session).Views();
  if (views.size() <= 1) {
    options.view = views.empty() ? 0 : views[0];
    const ReconstructSummary summary = Reconstruct(session, out, options);
    std::printf("%s\n", summary.BriefReport().c_str());
    return 0;
  }
  for (const int k : views) {
    options.view = k;
    const ReconstructSummary summary = Reconstruct(session, out + "/view_" + std::to_string(k), options);
    std::printf("%s\n", summary.BriefReport().c_str());
  }
  return 0;
}

}  // namespace stria
