#include "facet/firmware/update/storage.h"

#include <fcntl.h>
#include <linux/fs.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>

namespace facet::firmware::update {
namespace {

std::string err(int e) { return errno_name(e) + " (" + std::strerror(e) + ")"; }

class FileIo final : public BlockIo {
 public:
  FileIo(int fd, std::string path, uint64_t capacity) : fd_(fd), path_(std::move(path)), capacity_(capacity) {}
  ~FileIo() override { ::close(fd_); }
  const std::string& name() const override { return path_; }
  Result<void> read(uint64_t off, std::span<uint8_t> out) override {
    size_t done = 0;
    while (done < out.size()) {
      ssize_t n = ::pread(fd_, out.data() + done, out.size() - done, off_t(off + done));
      if (n < 0) {
        if (errno == EINTR) continue;
        return fail(errno, "read '" + path_ + "' at " + std::to_string(off + done) + ": " + err(errno));
      }
      if (n == 0) {  // past the end of a file
        std::memset(out.data() + done, 0, out.size() - done);
        break;
      }
      done += size_t(n);
    }
    return {};
  }
  Result<void> write(uint64_t off, std::span<const uint8_t> b) override {
    size_t done = 0;
    while (done < b.size()) {
      ssize_t n = ::pwrite(fd_, b.data() + done, b.size() - done, off_t(off + done));
      if (n < 0) {
        if (errno == EINTR) continue;
        return fail(errno, "write '" + path_ + "' at " + std::to_string(off + done) + ": " + err(errno));
      }
      done += size_t(n);
    }
    return {};
  }
  Result<void> sync() override {
    if (::fsync(fd_) != 0) return fail(errno, "fsync '" + path_ + "': " + err(errno));
    return {};
  }
  uint64_t capacity() override { return capacity_; }

 private:
  int fd_;
  std::string path_;
  uint64_t capacity_;
};

}  // namespace

Result<std::unique_ptr<BlockIo>> open_file_io(const std::string& path, bool create) {
  if (create) {
    std::error_code ec;
    auto dir = std::filesystem::path(path).parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir, ec);
  }
  int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC | (create ? O_CREAT : 0), 0644);
  if (fd < 0) return fail(errno, "open '" + path + "': " + err(errno));
  struct stat st {};
  uint64_t cap = UINT64_MAX;
  if (::fstat(fd, &st) == 0 && S_ISBLK(st.st_mode)) {
    uint64_t bytes = 0;
    if (::ioctl(fd, BLKGETSIZE64, &bytes) == 0) cap = bytes;
  }
  return std::unique_ptr<BlockIo>(new FileIo(fd, path, cap));
}

}  // namespace facet::firmware::update
