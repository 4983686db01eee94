/// @file
/// Version of the axisid toolkit, as recorded in the provenance of written model files.
#pragma once

namespace axisid {
/// The toolkit version ("major.minor.patch").
const char* version() noexcept;
}  // namespace axisid
