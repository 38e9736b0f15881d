#pragma once
// From the host's frame to a programmed array: the register file, the LUTs and the space-leaping
// table (rtl::Program), all from the one Frame the golden model renders too.
#include "host/frame/frame.h"
#include "rtl_model/program.h"

namespace ercube {

rtl::Program arrayProgram(const Frame& frame);

}  // namespace ercube
