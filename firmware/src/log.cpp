#include "facet/firmware/log.h"

#include <sys/stat.h>
#include <syslog.h>
#include <systemd/sd-journal.h>
#include <unistd.h>

#include <atomic>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <mutex>

namespace facet::firmware {

namespace {

std::atomic<int> g_level{int(LogLevel::kInfo)};
std::mutex g_mu;
bool g_journal = false;
bool g_tty = false;
bool g_status_shown = false;
const char* g_program = "facetd";

int priority_of(LogLevel l) {
  switch (l) {
    case LogLevel::kError: return LOG_ERR;
    case LogLevel::kWarn: return LOG_WARNING;
    case LogLevel::kInfo: return LOG_INFO;
    case LogLevel::kDebug: return LOG_DEBUG;
  }
  return LOG_INFO;
}

}  // namespace

void set_log_level(LogLevel level) { g_level.store(int(level)); }
LogLevel log_level() { return LogLevel(g_level.load()); }
bool stderr_is_tty() { return g_tty; }

void init_logging(const char* program) {
  std::lock_guard<std::mutex> lock(g_mu);
  g_program = program;
  g_tty = isatty(STDERR_FILENO) == 1;
  // systemd's documented check: $JOURNAL_STREAM is "DEV:INO" of the stream it connected to stderr.
  if (const char* js = std::getenv("JOURNAL_STREAM")) {
    struct stat st {};
    unsigned long long dev = 0, ino = 0;
    if (std::sscanf(js, "%llu:%llu", &dev, &ino) == 2 && fstat(STDERR_FILENO, &st) == 0 &&
        (unsigned long long)st.st_dev == dev && (unsigned long long)st.st_ino == ino) {
      g_journal = true;
    }
  }
}

void log(LogLevel level, const char* fmt, ...) {
  if (int(level) > g_level.load(std::memory_order_relaxed)) return;
  char buf[2048];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  std::lock_guard<std::mutex> lock(g_mu);
  if (g_journal) {
    sd_journal_print(priority_of(level), "%s", buf);
    return;
  }
  if (g_status_shown) std::fputs("\r\033[K", stderr);
  std::fprintf(stderr, "%s: %s: %s\n", g_program, std::string(to_string(level)).c_str(), buf);
  g_status_shown = false;
  std::fflush(stderr);
}

void show_status_line(const std::string& line) {
  std::lock_guard<std::mutex> lock(g_mu);
  if (!g_tty || g_journal) return;
  std::fprintf(stderr, "\r\033[K%s", line.c_str());
  std::fflush(stderr);
  g_status_shown = true;
}

void end_status_line() {
  std::lock_guard<std::mutex> lock(g_mu);
  if (g_status_shown) std::fputc('\n', stderr);
  g_status_shown = false;
}

}  // namespace facet::firmware
