#include "axisid/ident/version.hpp"

namespace axisid {
const char* version() noexcept { return AXISID_VERSION; }
}  // namespace axisid
