#pragma once
// OSC 1.0 encoding (private to output/): big-endian int32/float32, strings NUL-terminated and
// padded to 4 bytes, messages "address ,types args", bundles "#bundle\0" + time tag + elements
// each prefixed by its int32 size. Only the types facet sends: i, f, s.

#include <cstdint>
#include <string_view>
#include <vector>

namespace facet::output::osc {

class Message {
 public:
  explicit Message(std::string_view address) : address_(address) {}
  Message& i(int32_t v);
  Message& f(float v);
  Message& s(std::string_view v);
  std::vector<uint8_t> bytes() const;

 private:
  std::string_view address_;
  std::vector<char> types_{','};
  std::vector<uint8_t> args_;
};

// Packs messages into bundles of at most `max_bytes` each (a message never splits).
class BundleSplitter {
 public:
  explicit BundleSplitter(size_t max_bytes) : max_(max_bytes) {}
  void add(const std::vector<uint8_t>& message);
  std::vector<std::vector<uint8_t>> finish();

 private:
  void start();
  size_t max_;
  std::vector<std::vector<uint8_t>> done_;
  std::vector<uint8_t> cur_;
};

inline constexpr uint64_t kTimeTagImmediately = 1;

}  // namespace facet::output::osc
