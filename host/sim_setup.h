#pragma once
// From a scene to a programmed array: the register file and LUTs (rtl::Program) from the host's
// frame set-up, the skewed memory images, and the architecture parameters from [arch].
#include "host/frame.h"
#include "rtl_model/params.h"
#include "rtl_model/program.h"

namespace ercube {

rtl::Program arrayProgram(const FrameSetup& frame);
// [arch] keys (docs/architecture.md); unknown keys and bad values throw Error naming the key.
rtl::ArchParams archParams(const Scene& scene);

}  // namespace ercube
