#pragma once
// Logging of facetd: levels error/warn/info/debug, to stderr ("facetd: warn: ...") or, when stderr is
// connected to the journal (systemd sets $JOURNAL_STREAM to its device:inode), to journald with the
// matching priority. A live status line on a TTY is kept at the bottom: log lines clear it first.
// Thread safety: every function may be called from any thread (one mutex; not from signal handlers).

#include <string>

#include "facet/firmware/config.h"

namespace facet::firmware {

void set_log_level(LogLevel level);
LogLevel log_level();
// Detects the journal ($JOURNAL_STREAM matching stderr). Call once at start.
void init_logging(const char* program);

void log(LogLevel level, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
#define FACET_LOG_ERROR(...) ::facet::firmware::log(::facet::firmware::LogLevel::kError, __VA_ARGS__)
#define FACET_LOG_WARN(...) ::facet::firmware::log(::facet::firmware::LogLevel::kWarn, __VA_ARGS__)
#define FACET_LOG_INFO(...) ::facet::firmware::log(::facet::firmware::LogLevel::kInfo, __VA_ARGS__)
#define FACET_LOG_DEBUG(...) ::facet::firmware::log(::facet::firmware::LogLevel::kDebug, __VA_ARGS__)

// Shows `line` as the live status line (stderr is a TTY: rewritten in place; not a TTY: ignored).
void show_status_line(const std::string& line);
// Ends the live status line (a newline) so later output starts on a fresh line.
void end_status_line();
bool stderr_is_tty();

}  // namespace facet::firmware
