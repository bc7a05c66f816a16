#pragma once
// Minimal command-line reading shared by the tracker tools: `--key value` and `--flag`.

#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace facet::tracker::tools {

class Args {
 public:
  // `flags` are the options that take no value. Throws std::runtime_error on a malformed line
  // (tools catch it in main).
  Args(int argc, char** argv, const std::vector<std::string>& flags) {
    for (int i = 1; i < argc; ++i) {
      std::string a = argv[i];
      if (a.rfind("--", 0) != 0) {
        positional.push_back(a);
        continue;
      }
      a = a.substr(2);
      bool is_flag = false;
      for (const auto& f : flags) is_flag |= (f == a);
      if (is_flag) {
        values_[a] = "1";
      } else {
        // A value that is itself an option means a mistyped or unknown flag ("--mirror --out x"
        // would otherwise take "--out" as the value and x as a stray argument).
        if (i + 1 >= argc || std::string(argv[i + 1]).rfind("--", 0) == 0)
          throw std::runtime_error("--" + a + " needs a value (or is not an option of this tool; see --help)");
        values_[a] = argv[++i];
      }
    }
  }
  bool has(const std::string& k) const { return values_.count(k) != 0; }
  std::string get(const std::string& k, const std::string& def = "") const {
    auto it = values_.find(k);
    return it == values_.end() ? def : it->second;
  }
  double number(const std::string& k, double def) const {
    auto it = values_.find(k);
    if (it == values_.end()) return def;
    char* end = nullptr;
    const double v = std::strtod(it->second.c_str(), &end);
    if (end == it->second.c_str() || *end) throw std::runtime_error("--" + k + ": not a number: " + it->second);
    return v;
  }
  std::vector<std::string> positional;

 private:
  std::map<std::string, std::string> values_;
};

}  // namespace facet::tracker::tools
