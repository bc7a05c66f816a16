#include "facet/firmware/config_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "json_check.h"

namespace facet::firmware {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::string errno_text(int e) { return errno_name(e) + " (" + std::strerror(e) + ")"; }

bool crash(const SaveFaults* f, SaveFaults::Step s) { return f && f->crash_before && f->crash_before(s); }

unexpected<Error> crashed(SaveFaults::Step s) {
  return fail(EINTR, "simulated crash before step " + std::string(to_string(s)));
}

Result<std::string> read_file(const std::string& path) { return detail::read_json_file(path); }

// Writes all of `bytes` to fd; EIO style errors name the path.
Result<void> write_all(int fd, const std::string& path, const char* data, size_t n) {
  while (n > 0) {
    ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return fail(errno, "write '" + path + "': " + errno_text(errno));
    }
    data += w;
    n -= size_t(w);
  }
  return {};
}

Result<void> fsync_path(const std::string& path, int flags) {
  int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return fail(errno, "open '" + path + "' for fsync: " + errno_text(errno));
  int r = ::fsync(fd);
  int e = errno;
  ::close(fd);
  if (r != 0) return fail(e, "fsync '" + path + "': " + errno_text(e));
  return {};
}

// Writes `bytes` to `tmp`, fsyncs it and renames it to `dest` (no dir fsync: the caller does it).
Result<void> write_synced_copy(const std::string& tmp, const std::string& dest, const std::string& bytes) {
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return fail(errno, "create '" + tmp + "': " + errno_text(errno));
  auto w = write_all(fd, tmp, bytes.data(), bytes.size());
  if (w && ::fsync(fd) != 0) w = fail(errno, "fsync '" + tmp + "': " + errno_text(errno));
  ::close(fd);
  if (!w) return w;
  if (::rename(tmp.c_str(), dest.c_str()) != 0) {
    return fail(errno, "rename '" + tmp + "' to '" + dest + "': " + errno_text(errno));
  }
  return {};
}

std::string dir_of(const std::string& path) {
  fs::path p = fs::absolute(path).parent_path();
  return p.empty() ? "." : p.string();
}

}  // namespace

Result<void> write_file_atomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp";
  if (auto w = write_synced_copy(tmp, path, bytes); !w) {
    std::error_code ec;
    fs::remove(tmp, ec);
    return w;
  }
  return fsync_path(dir_of(path), O_RDONLY | O_DIRECTORY);
}

namespace {

// Parses, migrates and validates one candidate file. nullopt with issues when unusable.
std::optional<LoadedConfig> try_load(const std::string& path, const SinkValidator& sinks, Issues& issues) {
  auto text = read_file(path);
  if (!text) {
    issues.push_back({"", text.error().message});
    return std::nullopt;
  }
  auto doc = detail::parse_json(*text, issues);
  if (!doc) return std::nullopt;
  if (!issues.empty()) return std::nullopt;
  auto migrated = migrate_config(std::move(*doc));
  if (!migrated) {
    issues.push_back({"schema_version", migrated.error().message});
    return std::nullopt;
  }
  auto cfg = config_from_json(*migrated, issues, sinks);
  if (!cfg) return std::nullopt;
  LoadedConfig out;
  out.config = std::move(*cfg);
  out.document = std::move(*migrated);
  out.path = path;
  return out;
}

int file_schema_version(const std::string& path) {
  auto text = read_file(path);
  if (!text) return -1;
  Issues ignored;
  auto doc = detail::parse_json(*text, ignored);
  if (!doc || !doc->is_object() || !doc->contains("schema_version") || !(*doc)["schema_version"].is_number_integer()) {
    return -1;
  }
  return (*doc)["schema_version"].get<int>();
}

}  // namespace

std::string_view to_string(SaveFaults::Step step) {
  switch (step) {
    case SaveFaults::Step::kWriteTemp: return "write-temp";
    case SaveFaults::Step::kSyncTemp: return "fsync-temp";
    case SaveFaults::Step::kBackup: return "backup";
    case SaveFaults::Step::kRename: return "rename";
    case SaveFaults::Step::kSyncDir: return "fsync-dir";
  }
  return "?";
}

Result<json> migrate_config(json doc) {
  if (!doc.is_object()) return fail(EINVAL, "the config must be a JSON object");
  if (!doc.contains("schema_version")) return fail(EINVAL, "schema_version: required field is missing");
  const json& v = doc["schema_version"];
  if (!v.is_number_integer()) return fail(EINVAL, "schema_version: expected an integer");
  int64_t ver = v.get<int64_t>();
  if (ver < 1) return fail(EINVAL, "schema_version: " + std::to_string(ver) + " is not a facet config version (>= 1)");
  if (ver > kConfigSchemaVersion) {
    return fail(ENOTSUP, "schema_version: " + std::to_string(ver) + " is newer than this firmware's " +
                             std::to_string(kConfigSchemaVersion) + " (written by a newer firmware)");
  }
  // Migrations from ver to ver+1 go here as the schema evolves; version 1 is the first.
  doc["schema_version"] = kConfigSchemaVersion;
  return doc;
}

namespace {

// The save's steps (see the header); `saved.backup_written` tells whether FILE.bak was replaced.
Result<void> save_steps(const std::string& path, json doc, const SinkValidator& sinks, const SaveFaults* faults,
                        SavedConfig& saved) {
  doc["schema_version"] = kConfigSchemaVersion;
  Issues issues;
  if (!config_from_json(doc, issues, sinks)) return unexpected<Error>(issues_error("config '" + path + "'", issues));
  const std::string text = doc.dump(2) + "\n";
  const std::string tmp = path + ".tmp";
  const std::string bak = path + ".bak";
  const std::string dir = dir_of(path);

  // The current file, if good, becomes the backup; a bad current file never replaces a good backup.
  std::error_code ec;
  bool have_current = fs::exists(path, ec);
  std::optional<std::string> current_good;
  int current_version = -1;
  if (have_current) {
    Issues cur_issues;
    auto cur_text = read_file(path);
    if (cur_text) {
      current_version = file_schema_version(path);
      if (current_version == kConfigSchemaVersion && try_load(path, sinks, cur_issues)) current_good = *cur_text;
      // An older-schema file is preserved under its version for a rollback (see header).
      if (current_version >= 1 && current_version < kConfigSchemaVersion) {
        const std::string vcopy = path + ".v" + std::to_string(current_version);
        if (auto r = write_synced_copy(vcopy + ".tmp", vcopy, *cur_text); !r) return r;
      }
    }
  }

  if (crash(faults, SaveFaults::Step::kWriteTemp)) {
    // A torn write: half of the new file reached the disk.
    int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd >= 0) {
      (void)write_all(fd, tmp, text.data(), text.size() / 2);
      ::close(fd);
    }
    return crashed(SaveFaults::Step::kWriteTemp);
  }
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return fail(errno, "create '" + tmp + "': " + errno_text(errno));
  if (auto r = write_all(fd, tmp, text.data(), text.size()); !r) {
    ::close(fd);
    ::unlink(tmp.c_str());
    return r;
  }
  if (crash(faults, SaveFaults::Step::kSyncTemp)) {
    ::close(fd);
    return crashed(SaveFaults::Step::kSyncTemp);
  }
  if (::fsync(fd) != 0) {
    int e = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    return fail(e, "fsync '" + tmp + "': " + errno_text(e));
  }
  ::close(fd);

  if (crash(faults, SaveFaults::Step::kBackup)) return crashed(SaveFaults::Step::kBackup);
  if (current_good) {
    if (auto r = write_synced_copy(bak + ".tmp", bak, *current_good); !r) return r;
    saved.backup_written = true;
  }

  if (crash(faults, SaveFaults::Step::kRename)) return crashed(SaveFaults::Step::kRename);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    return fail(errno, "rename '" + tmp + "' to '" + path + "': " + errno_text(errno));
  }

  if (crash(faults, SaveFaults::Step::kSyncDir)) return crashed(SaveFaults::Step::kSyncDir);
  return fsync_path(dir, O_RDONLY | O_DIRECTORY);
}

}  // namespace

Result<SavedConfig> save_config(const std::string& path, json doc, const SinkValidator& sinks,
                                const SaveFaults* faults) {
  SavedConfig saved;
  bool simulated = false;
  SaveFaults watched;
  if (faults) {
    watched.crash_before = [&](SaveFaults::Step st) {
      simulated = faults->crash_before && faults->crash_before(st);
      return simulated;
    };
  }
  auto r = save_steps(path, std::move(doc), sinks, faults ? &watched : nullptr, saved);
  if (!r) {
    // A failure (unlike a crash, which the fault hook simulates) leaves no temporary file behind.
    if (!simulated) {
      ::unlink((path + ".tmp").c_str());
      ::unlink((path + ".bak.tmp").c_str());
    }
    return unexpected<Error>(r.error());
  }
  return saved;
}

Result<LoadedConfig> load_config(const std::string& path, const SinkValidator& sinks) {
  std::vector<std::string> candidates;
  std::error_code ec;
  int ver = file_schema_version(path);
  if (ver > kConfigSchemaVersion) {
    // Rolled back below the version that wrote FILE: prefer the copy kept for our version.
    candidates.push_back(path + ".v" + std::to_string(kConfigSchemaVersion));
  }
  candidates.push_back(path);
  candidates.push_back(path + ".bak");
  Issues skipped;
  bool any_exists = false;
  for (const auto& c : candidates) {
    if (!fs::exists(c, ec)) continue;
    any_exists = true;
    Issues issues;
    auto got = try_load(c, sinks, issues);
    if (got) {
      got->skipped = std::move(skipped);
      return std::move(*got);
    }
    for (auto& i : issues) skipped.push_back({c + (i.path.empty() ? "" : ": " + i.path), i.message});
  }
  if (!any_exists) return fail(ENOENT, "config '" + path + "' does not exist (nor its .bak)");
  return unexpected<Error>(issues_error("config '" + path + "' (and its backups) unusable", skipped));
}

}  // namespace facet::firmware
