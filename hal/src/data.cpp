#include "facet/hal/data.h"

#include <cstdlib>
#include <filesystem>

#include "facet/facet_version.h"

namespace facet::hal {

std::string data_dir() {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (const char* env = std::getenv("FACET_DATA"); env && *env) {
    return fs::is_directory(env, ec) ? std::string(env) : std::string();
  }
  if (fs::is_directory("../shared/data", ec)) return fs::absolute("../shared/data", ec).string();
  if (fs::is_directory(FACET_DEFAULT_DATA_DIR, ec)) return FACET_DEFAULT_DATA_DIR;
  return {};
}

std::string expected_share_dir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("FACET_SHARE_DIR"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "share/facet";
  return (exe.parent_path().parent_path() / "share" / "facet").string();
}

std::string share_dir() {
  std::error_code ec;
  const std::string share = expected_share_dir();
  return std::filesystem::is_directory(share, ec) ? share : std::string();
}

}  // namespace facet::hal
