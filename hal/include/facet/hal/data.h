#pragma once
// Where the shared data sets live (DESIGN §8): $FACET_DATA, else ../shared/data beside the source
// tree; and where facet's own installed files live (DESIGN §1).

#include <string>

namespace facet::hal {

// The data folder, or an empty string when neither $FACET_DATA nor the default folder exists.
std::string data_dir();

// facet's own installed files (models/, boards/): $FACET_SHARE_DIR when set, else <prefix>/share/facet
// where <prefix>/bin or <prefix>/tests holds the running executable: the install tree, or the
// build tree, which mirrors share/facet with links into the source tree. Empty when not found.
std::string share_dir();
// Where share_dir() looks: the same path whether or not it exists, for messages that name what is
// missing ("cannot open '/opt/facet/share/facet/models/face.fmodel'").
std::string expected_share_dir();

}  // namespace facet::hal
