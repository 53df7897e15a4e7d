// Triangulation of colour-stripe edges (decode/colour_stripe_decode.h) at their sub-pixel camera positions: the
// camera ray through (x, row) (camera distortion inverted, LensModel::Unproject) against the projector's column
// surface u_j (PointTriangulator::ColumnPlane: Newton on the distorted projection, so a distorted projector's
// curved columns are handled). The organised output puts each point at the pixel nearest its edge (keeping the
// most confident edge when two round to one pixel), so it has the layout of the Gray-code path's DepthResult.
#pragma once

#include "decode/colour_stripe_decode.h"
#include "triangulate/triangulate.h"

namespace stria {

// Triangulates every labelled edge of `decoded` whose confidence is >= options.min_confidence and whose point
// passes the options' filters (options.method is ignored: always the column plane). Throws InputError when the
// calibration's camera size differs from the decoded image's or the options are invalid.
DepthResult TriangulateColourEdges(const RigCalibration& calibration, const ColourStripeDecodeResult& decoded,
                                   const TriangulateOptions& options = {});

}  // namespace stria
