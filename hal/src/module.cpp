#include "facet/hal/module.h"

#include <dlfcn.h>
#include <unistd.h>

#include <climits>
#include <cstdlib>
#include <map>
#include <mutex>

#ifndef FACET_MODULE_RELDIR
#error "FACET_MODULE_RELDIR (the module folder relative to the executables' folder) is set by hal/CMakeLists.txt"
#endif

namespace facet::hal {

std::string module_file(const std::string& name) { return "lib" + name + ".so"; }

std::string module_dir() {
  if (const char* d = std::getenv("FACET_MODULE_DIR"); d != nullptr && *d != 0) return d;
  char exe[PATH_MAX];
  ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) return FACET_MODULE_RELDIR;  // no /proc: relative to the working folder
  std::string path(exe, size_t(n));
  return path.substr(0, path.rfind('/') + 1) + FACET_MODULE_RELDIR;
}

Result<void*> module_symbol(const std::string& name, const char* symbol) {
  static std::mutex mutex;
  static std::map<std::string, void*> loaded;  // path -> dlopen handle, never closed
  std::lock_guard<std::mutex> lock(mutex);
  const std::string path = module_dir() + "/" + module_file(name);
  void* handle = nullptr;
  if (auto it = loaded.find(path); it != loaded.end()) {
    handle = it->second;
  } else {
    handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* why = dlerror();
      return fail(ENOENT, "module " + module_file(name) + " cannot be loaded from " + module_dir() +
                              " (FACET_MODULE_DIR overrides the folder): " + (why ? why : "unknown error"));
    }
    loaded.emplace(path, handle);
  }
  dlerror();
  void* sym = dlsym(handle, symbol);
  if (sym == nullptr) {
    return fail(ENOEXEC, "module " + module_file(name) + " has no entry point '" + symbol + "' (a module of another facet build?)");
  }
  return sym;
}

}  // namespace facet::hal
