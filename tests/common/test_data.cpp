#include "test_data.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <vector>

#include "facet/hal/data.h"

namespace facet::test {

std::string data_dir() { return facet::hal::data_dir(); }

namespace {
// Removes its folders when static objects are destroyed at exit.
struct ScratchList {
  std::mutex mu;
  std::vector<std::string> dirs;
  ~ScratchList() {
    std::error_code ec;
    for (const auto& d : dirs) std::filesystem::remove_all(d, ec);
  }
};
ScratchList& scratch_list() {
  static ScratchList list;
  return list;
}
}  // namespace

std::string scratch_dir(const std::string& tag) {
  auto& list = scratch_list();
  std::lock_guard<std::mutex> lock(list.mu);
  static int counter = 0;
  auto dir = std::filesystem::temp_directory_path() /
             ("facet-test-" + tag + "-" + std::to_string(getpid()) + "-" + std::to_string(counter++));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  list.dirs.push_back(dir.string());
  return dir.string();
}

CommandResult run_command(const std::string& command) {
  CommandResult r;
  FILE* p = ::popen((command + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::string write_mono_y4m(const std::string& path, int w, int h, int frames, size_t cut) {
  std::ofstream o(path, std::ios::binary);
  o << "YUV4MPEG2 W" << w << " H" << h << " F25:1 Cmono\n";
  std::string plane(size_t(w) * size_t(h), char(120));
  for (int i = 0; i < frames; ++i) o << "FRAME\n" << plane;
  if (cut > 0) o << "FRAME\n" << plane.substr(0, cut);
  return path;
}

}  // namespace facet::test
