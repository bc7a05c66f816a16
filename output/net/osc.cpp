#include "osc.h"

#include <cstring>

namespace facet::output::osc {
namespace {

void put_be32(std::vector<uint8_t>& b, uint32_t v) {
  for (int k = 3; k >= 0; --k) b.push_back(uint8_t(v >> (8 * k)));
}
void put_string(std::vector<uint8_t>& b, std::string_view s) {
  b.insert(b.end(), s.begin(), s.end());
  size_t n = s.size() + 1;  // the NUL, then pad to a multiple of 4
  b.push_back(0);
  while (n % 4) {
    b.push_back(0);
    ++n;
  }
}

}  // namespace

Message& Message::i(int32_t v) {
  types_.push_back('i');
  put_be32(args_, uint32_t(v));
  return *this;
}

Message& Message::f(float v) {
  types_.push_back('f');
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  put_be32(args_, bits);
  return *this;
}

Message& Message::s(std::string_view v) {
  types_.push_back('s');
  put_string(args_, v);
  return *this;
}

std::vector<uint8_t> Message::bytes() const {
  std::vector<uint8_t> b;
  put_string(b, address_);
  put_string(b, std::string_view(types_.data(), types_.size()));
  b.insert(b.end(), args_.begin(), args_.end());
  return b;
}

void BundleSplitter::start() {
  cur_.clear();
  put_string(cur_, "#bundle");
  put_be32(cur_, uint32_t(kTimeTagImmediately >> 32));
  put_be32(cur_, uint32_t(kTimeTagImmediately));
}

void BundleSplitter::add(const std::vector<uint8_t>& m) {
  if (cur_.empty()) start();
  if (cur_.size() > 16 && cur_.size() + 4 + m.size() > max_) {
    done_.push_back(std::move(cur_));
    start();
  }
  put_be32(cur_, uint32_t(m.size()));
  cur_.insert(cur_.end(), m.begin(), m.end());
}

std::vector<std::vector<uint8_t>> BundleSplitter::finish() {
  if (cur_.size() > 16) done_.push_back(std::move(cur_));
  cur_.clear();
  return std::move(done_);
}

}  // namespace facet::output::osc
