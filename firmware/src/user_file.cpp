#include "facet/firmware/user_file.h"

#include <sodium.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "facet/firmware/config_store.h"

namespace facet::firmware {

namespace fs = std::filesystem;
static_assert(std::endian::native == std::endian::little, "the user file is little-endian; add byte swaps");

namespace {

constexpr char kMagic[8] = {'F', 'A', 'C', 'E', 'T', 'U', 'S', 'R'};
constexpr size_t kHeaderBytes = 64, kHashedHeader = 32, kHashBytes = 32;
constexpr uint32_t kMaxModes = 4096;
constexpr size_t kShapeFloats = 136;     // one start shape: 68 points x, y
constexpr uint32_t kMaxShapes = 8192;

void checksum(const uint8_t* header, const uint8_t* payload, size_t n, uint8_t out[kHashBytes]) {
  crypto_generichash_state st;
  crypto_generichash_init(&st, nullptr, 0, kHashBytes);
  crypto_generichash_update(&st, header, kHashedHeader);
  crypto_generichash_update(&st, payload, n);
  crypto_generichash_final(&st, out, kHashBytes);
}

template <class T>
void put(std::vector<uint8_t>& b, T v) {
  const auto* p = reinterpret_cast<const uint8_t*>(&v);
  b.insert(b.end(), p, p + sizeof(T));
}

// Reads the payload field by field; the first short read names its field.
class Reader {
 public:
  Reader(const uint8_t* p, size_t n, const std::string& what) : p_(p), n_(n), what_(what) {}
  template <class T>
  Result<T> get(const char* field) {
    if (n_ - at_ < sizeof(T)) return short_read(field, sizeof(T));
    T v;
    std::memcpy(&v, p_ + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  Result<std::vector<uint8_t>> bytes(const char* field, uint64_t count) {
    if (n_ - at_ < count) return short_read(field, count);
    std::vector<uint8_t> v(p_ + at_, p_ + at_ + count);
    at_ += size_t(count);
    return v;
  }
  template <class T>
  Result<void> read(T& dst, const char* field) {
    auto v = get<T>(field);
    if (!v) return unexpected<Error>(v.error());
    dst = *v;
    return {};
  }
  size_t left() const { return n_ - at_; }

 private:
  unexpected<Error> short_read(const char* field, uint64_t want) const {
    return fail(EINVAL, what_ + ": " + field + ": needs " + std::to_string(want) + " bytes, the payload has " +
                            std::to_string(n_ - at_) + " left");
  }
  const uint8_t* p_;
  size_t n_, at_ = 0;
  const std::string& what_;
};

}  // namespace

Result<void> check_user_name(const std::string& name) {
  const bool ok = !name.empty() && name.size() <= 32 && std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
  if (!ok) return fail(EINVAL, "user name '" + name + "': expected 1 to 32 of A-Z a-z 0-9 _ -");
  return {};
}

std::vector<uint8_t> encode_user_file(const UserFile& u, uint32_t version) {
  std::vector<uint8_t> payload;
  put(payload, uint32_t(u.name.size()));
  payload.insert(payload.end(), u.name.begin(), u.name.end());
  put(payload, uint32_t(u.identity.size()));
  for (double x : u.identity) put(payload, x);
  put(payload, u.focal_px);
  put(payload, u.width);
  put(payload, u.height);
  put(payload, u.created_unix_s);
  put(payload, u.captured_frames);
  put(payload, u.fit_residual_pct);
  put(payload, u.check_nme_user_pct);
  put(payload, u.check_nme_generic_pct);
  put(payload, uint64_t(u.cascade.size()));
  payload.insert(payload.end(), u.cascade.begin(), u.cascade.end());
  if (version >= 2) {
    put(payload, uint32_t(u.start_shapes.size()));
    for (const std::vector<float>& sh : u.start_shapes)
      for (size_t c = 0; c < kShapeFloats; ++c) put(payload, c < sh.size() ? sh[c] : 0.f);
  }

  std::vector<uint8_t> out(kMagic, kMagic + 8);
  put(out, version);
  put(out, uint32_t(kHeaderBytes));
  put(out, uint64_t(payload.size()));
  put(out, uint64_t(0));
  uint8_t hash[kHashBytes];
  checksum(out.data(), payload.data(), payload.size(), hash);
  out.insert(out.end(), hash, hash + kHashBytes);
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

Result<UserFile> decode_user_file(const std::vector<uint8_t>& b, const std::string& what) {
  if (b.size() < kHeaderBytes)
    return fail(EINVAL, what + ": truncated: " + std::to_string(b.size()) + " bytes, the header alone is " +
                            std::to_string(kHeaderBytes));
  if (std::memcmp(b.data(), kMagic, 8) != 0) return fail(EINVAL, what + ": not a facet user file (bad magic)");
  uint32_t version, header;
  uint64_t payload;
  std::memcpy(&version, b.data() + 8, 4);
  std::memcpy(&header, b.data() + 12, 4);
  std::memcpy(&payload, b.data() + 16, 8);
  if (version < 1 || version > kUserFileVersion)
    return fail(ENOTSUP, what + ": version " + std::to_string(version) + ", this firmware reads versions 1 to " +
                             std::to_string(kUserFileVersion));
  if (header != kHeaderBytes)
    return fail(EINVAL, what + ": header size " + std::to_string(header) + ", the format has " + std::to_string(kHeaderBytes));
  if (payload != b.size() - kHeaderBytes)
    return fail(EINVAL, what + ": " + (payload > b.size() - kHeaderBytes ? "truncated" : "trailing bytes") +
                            ": the header says " + std::to_string(payload) + " payload bytes, the file has " +
                            std::to_string(b.size() - kHeaderBytes));
  uint8_t hash[kHashBytes];
  checksum(b.data(), b.data() + kHeaderBytes, size_t(payload), hash);
  if (sodium_memcmp(hash, b.data() + kHashedHeader, kHashBytes) != 0)
    return fail(EBADMSG, what + ": checksum mismatch: the file is corrupt");

  Reader r(b.data() + kHeaderBytes, size_t(payload), what);
  UserFile u;
  auto name_n = r.get<uint32_t>("name length");
  if (!name_n) return unexpected<Error>(name_n.error());
  if (*name_n > 32) return fail(EINVAL, what + ": name length " + std::to_string(*name_n) + " > 32");
  auto name = r.bytes("name", *name_n);
  if (!name) return unexpected<Error>(name.error());
  u.name.assign(name->begin(), name->end());
  if (auto ok = check_user_name(u.name); !ok) return fail(EINVAL, what + ": " + ok.error().message);
  auto k = r.get<uint32_t>("identity modes");
  if (!k) return unexpected<Error>(k.error());
  if (*k == 0 || *k > kMaxModes) return fail(EINVAL, what + ": identity modes " + std::to_string(*k) + " not in 1.." + std::to_string(kMaxModes));
  for (uint32_t i = 0; i < *k; ++i) {
    auto x = r.get<double>("identity");
    if (!x) return unexpected<Error>(x.error());
    if (!std::isfinite(*x)) return fail(EINVAL, what + ": identity[" + std::to_string(i) + "] is not finite");
    u.identity.push_back(*x);
  }
  Result<void> e = r.read(u.focal_px, "focal_px");
  if (e) e = r.read(u.width, "width");
  if (e) e = r.read(u.height, "height");
  if (e) e = r.read(u.created_unix_s, "created");
  if (e) e = r.read(u.captured_frames, "captured frames");
  if (e) e = r.read(u.fit_residual_pct, "fit residual");
  if (e) e = r.read(u.check_nme_user_pct, "check NME user");
  if (e) e = r.read(u.check_nme_generic_pct, "check NME generic");
  if (!e) return unexpected<Error>(e.error());
  if (!(u.focal_px > 0 && u.focal_px < 1e6))
    return fail(EINVAL, what + ": focal_px " + std::to_string(u.focal_px) + " not in (0, 1e6)");
  if (u.width == 0 || u.height == 0 || u.width > 16384 || u.height > 16384)
    return fail(EINVAL, what + ": frame size " + std::to_string(u.width) + "x" + std::to_string(u.height) + " not in 1..16384");
  auto cn = r.get<uint64_t>("cascade length");
  if (!cn) return unexpected<Error>(cn.error());
  if (*cn == 0) return fail(EINVAL, what + ": the user cascade is empty");
  auto cascade = r.bytes("cascade", *cn);
  if (!cascade) return unexpected<Error>(cascade.error());
  u.cascade = std::move(*cascade);
  if (version >= 2) {
    auto ns = r.get<uint32_t>("start shapes");
    if (!ns) return unexpected<Error>(ns.error());
    if (*ns > kMaxShapes) return fail(EINVAL, what + ": " + std::to_string(*ns) + " start shapes, at most " + std::to_string(kMaxShapes));
    u.start_shapes.assign(*ns, std::vector<float>(kShapeFloats));
    for (uint32_t j = 0; j < *ns; ++j)
      for (size_t c = 0; c < kShapeFloats; ++c) {
        auto x = r.get<float>("start shape");
        if (!x) return unexpected<Error>(x.error());
        if (!std::isfinite(*x)) return fail(EINVAL, what + ": start shape " + std::to_string(j) + " is not finite");
        u.start_shapes[j][c] = *x;
      }
  }
  if (r.left() != 0) return fail(EINVAL, what + ": " + std::to_string(r.left()) + " bytes after the last field");
  return u;
}

std::string user_file_path(const std::string& dir, const std::string& name) { return dir + "/" + name + ".user"; }

Result<void> save_user_file(const std::string& dir, const UserFile& user) {
  if (auto ok = check_user_name(user.name); !ok) return ok;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return fail(ec.value(), "users folder '" + dir + "': " + ec.message());
  const auto bytes = encode_user_file(user);
  return write_file_atomically(user_file_path(dir, user.name), std::string(bytes.begin(), bytes.end()));
}

Result<UserFile> load_user_file(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) return fail(ec.value(), "user file '" + path + "': " + ec.message());
  if (size > kUserFileMaxBytes)
    return fail(EFBIG, "user file '" + path + "': " + std::to_string(size) + " bytes, more than " + std::to_string(kUserFileMaxBytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(EIO, "user file '" + path + "': cannot be opened");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return fail(EIO, "user file '" + path + "': read error");
  return decode_user_file(bytes, "user file '" + path + "'");
}

std::vector<UserEntry> list_users(const std::string& dir) {
  std::vector<UserEntry> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() != ".user" || !it->is_regular_file()) continue;
    UserEntry e;
    e.name = it->path().stem().string();
    e.path = it->path().string();
    e.bytes = it->file_size(ec);
    auto u = load_user_file(e.path);
    if (!u) e.problem = u.error().message;
    else if (u->name != e.name) e.problem = "holds user '" + u->name + "', not '" + e.name + "'";
    out.push_back(std::move(e));
  }
  std::sort(out.begin(), out.end(), [](const UserEntry& a, const UserEntry& b) { return a.name < b.name; });
  return out;
}

Result<void> delete_user(const std::string& dir, const std::string& name) {
  if (auto ok = check_user_name(name); !ok) return ok;
  const std::string path = user_file_path(dir, name);
  std::error_code ec;
  if (!fs::remove(path, ec)) {
    if (ec) return fail(ec.value(), "delete '" + path + "': " + ec.message());
    return fail(ENOENT, "user '" + name + "' has no file (" + path + ")");
  }
  return {};
}

}  // namespace facet::firmware
