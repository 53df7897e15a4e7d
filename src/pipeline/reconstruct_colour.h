// The colour-stripe branch of Reconstruct (pipeline/reconstruct.h): one view of a "colour-stripes" session
// (pattern/colour_stripes.h) decoded by decode/colour_stripe_decode.h and triangulated at its sub-pixel edges
// (triangulate/colour_edges.h), or densely (ReconstructOptions::colour.dense) through Triangulate on the
// interpolated CodeMap. Private to src/pipeline: Reconstruct dispatches here on the session's pattern family.
#pragma once

#include <string>

#include "capture/session.h"
#include "pipeline/reconstruct.h"

namespace stria {
namespace internal {

using ReportWriter = void (*)(const std::string& path, const ReconstructSummary& summary);

// Reconstructs options.view of the colour-stripe session `session` with `calibration` into out_folder (cloud.ply,
// depth.tiff, gap.tiff, u.tiff, confidence.tiff, previews, report.json written by `write_report`). Frame 0 is the
// stripe frame; with the pattern's calibration_frames, frames 2..5 (black, red, green, blue) give the camera's
// colour response. Throws InputError for grey frames, frames of the wrong size, or a calibration whose projector
// differs from the pattern's.
ReconstructSummary ReconstructColourStripes(const Session& session, const RigCalibration& calibration,
                                            const std::string& out_folder, const ReconstructOptions& options,
                                            ReportWriter write_report);

}  // namespace internal
}  // namespace stria
