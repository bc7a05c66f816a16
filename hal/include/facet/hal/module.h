#pragma once
// Loadable modules: heavy, rarely used code paths (decoding video files, writing videos) live in
// small shared libraries of their own, loaded with dlopen only when such a path is first used, so
// that facetd and the tools start without the ~200 libraries those paths pull in (OpenCV videoio
// and imgcodecs, FFmpeg, GStreamer, GDAL...). Each module belongs to the facet module that owns
// the concern (hal: video/image replay; output: video and PNG writing) and exports one C function
// returning its table of entry points.
//
// Where a module is looked for: the folder named by FACET_MODULE_DIR when that is set (only
// there), else `<folder of the running executable>/<FACET_MODULE_RELDIR>` (the build tree and an
// installed prefix have the same layout: bin/ and lib/.../facet/). Thread safety: any thread.

#include <string>

#include "facet/hal/error.h"

namespace facet::hal {

// The file name of module `name`: "lib<name>.so".
std::string module_file(const std::string& name);

// The folder modules are looked for in now (see above).
std::string module_dir();

// Loads module `name` once per process and folder (later calls return the same handle) and returns the
// address of its `symbol`. ENOENT naming the module, the folder and the loader's message when it
// is absent or cannot be loaded (a missing library of its own); ENOEXEC when it lacks `symbol`.
// A failure is not remembered: a later call tries again.
Result<void*> module_symbol(const std::string& name, const char* symbol);

}  // namespace facet::hal
