#include "host/frame/view.h"

namespace ercube {

std::string methodName(Method m) {
  switch (m) {
    case Method::Under:
      return "under";
    case Method::Over:
      return "over";
    case Method::Er:
      return "er";
    case Method::ErFrontToBack:
      return "er-f2b";
    case Method::Novins:
      return "novins";
    case Method::ErBox:
      return "er-box";
    case Method::ErImage:
      return "er-image";
    case Method::ErImageFrontToBack:
      return "er-image-f2b";
    case Method::OverBartlett:
      return "over-bartlett";
  }
  return "?";
}

bool goldenOnly(Method m) { return m == Method::Novins || m == Method::ErBox || m == Method::OverBartlett; }

bool isFrontToBack(Method m) { return m == Method::ErFrontToBack || m == Method::ErImageFrontToBack; }

bool followsImage(Method m) { return m == Method::ErImage || m == Method::ErImageFrontToBack; }

}  // namespace ercube
