#pragma once
// Command-line reading shared by facet's tools and facetd: `--key value`, `--flag` and positionals; unknown
// options, missing values, non-numbers and out-of-range numbers are refused by name.

#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>


namespace facet::hal {

class Args {
 public:
  // `flags` are the options that take no value, `options` all those that take one: any other
  // `--name` is refused by name (a typo would otherwise be ignored silently).
  // Throws std::runtime_error on a malformed line (tools catch it in main).
  Args(int argc, char** argv, const std::vector<std::string>& flags, const std::vector<std::string>& options) {
    for (int i = 1; i < argc; ++i) {
      std::string a = argv[i];
      if (a.rfind("--", 0) != 0) {
        positional.push_back(a);
        continue;
      }
      a = a.substr(2);
      bool is_flag = false;
      for (const auto& f : flags) is_flag |= (f == a);
      bool is_option = false;
      for (const auto& o : options) is_option |= (o == a);
      if (!is_flag && !is_option) throw std::runtime_error("unknown option --" + a + " (see --help)");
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
  // The value of --k as a number in [lo, hi], `def` when absent; a value that is not a number
  // (or has trailing characters) or is out of range throws, naming the option.
  double number(const std::string& k, double def, double lo = -HUGE_VAL, double hi = HUGE_VAL) const {
    auto it = values_.find(k);
    if (it == values_.end()) return def;
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(it->second.c_str(), &end);
    if (end == it->second.c_str() || *end || errno == ERANGE || !std::isfinite(v))
      throw std::runtime_error("--" + k + ": not a number: " + it->second);
    if (v < lo || v > hi) throw std::runtime_error("--" + k + ": " + it->second + " is outside " + range(lo, hi));
    return v;
  }
  // The same for a whole number.
  long long integer(const std::string& k, long long def, long long lo = LLONG_MIN, long long hi = LLONG_MAX) const {
    auto it = values_.find(k);
    if (it == values_.end()) return def;
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(it->second.c_str(), &end, 10);
    if (end == it->second.c_str() || *end || errno == ERANGE)
      throw std::runtime_error("--" + k + ": not a whole number: " + it->second);
    if (v < lo || v > hi)
      throw std::runtime_error("--" + k + ": " + it->second + " is outside " + range(double(lo), double(hi)));
    return v;
  }
  std::vector<std::string> positional;

 private:
  static std::string range(double lo, double hi) {
    auto str = [](double x) {
      char b[32];
      std::snprintf(b, sizeof b, "%g", x);
      return std::string(b);
    };
    return "[" + (std::isinf(lo) || lo <= double(LLONG_MIN) ? std::string("-inf") : str(lo)) + ", " +
           (std::isinf(hi) || hi >= double(LLONG_MAX) ? std::string("inf") : str(hi)) + "]";
  }
  std::map<std::string, std::string> values_;
};

}  // namespace facet::hal
