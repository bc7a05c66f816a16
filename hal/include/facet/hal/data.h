#pragma once
// Where the shared data sets live (DESIGN §8): $FACET_DATA, else ../shared/data beside the source tree.

#include <string>

namespace facet::hal {

// The data folder, or an empty string when neither $FACET_DATA nor the default folder exists.
std::string data_dir();

}  // namespace facet::hal
