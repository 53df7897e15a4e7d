#include "util/logging.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace stria {
namespace {

LogLevel LevelFromEnvironment() {
  const char* value = std::getenv("STRIA_LOG_LEVEL");
  if (value == nullptr) return LogLevel::kInfo;
  if (std::strcmp(value, "debug") == 0) return LogLevel::kDebug;
  if (std::strcmp(value, "warning") == 0) return LogLevel::kWarning;
  if (std::strcmp(value, "error") == 0) return LogLevel::kError;
  return LogLevel::kInfo;
}

std::atomic<int>& Level() {
  static std::atomic<int> level{static_cast<int>(LevelFromEnvironment())};
  return level;
}

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

void SetLogLevel(LogLevel level) { Level() = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(Level().load()); }

void LogLine(LogLevel level, const std::string& message) {
  if (static_cast<int>(level) < Level().load()) return;
  const char* word = "";
  switch (level) {
    case LogLevel::kDebug: word = "debug: "; break;
    case LogLevel::kInfo: word = ""; break;
    case LogLevel::kWarning: word = "warning: "; break;
    case LogLevel::kError: word = "error: "; break;
  }
  std::fprintf(stderr, "[stria] %s%s\n", word, message.c_str());
}

void LogHeading(const std::string& title) { LogLine(LogLevel::kInfo, "== " + title + " =="); }

Progress::Progress(std::string label, int64_t total)
    : label_(std::move(label)),
      total_(total > 0 ? total : 1),
      enabled_(isatty(STDERR_FILENO) != 0 && GetLogLevel() <= LogLevel::kInfo) {}

Progress::~Progress() { Finish(); }

void Progress::Update(int64_t done) {
  if (!enabled_ || finished_) return;
  const int64_t now = NowNs();
  if (now - last_draw_ns_ < 100'000'000 && done < total_) return;
  last_draw_ns_ = now;
  const int percent = static_cast<int>(100 * done / total_);
  std::fprintf(stderr, "\r[stria] %s %3d%%", label_.c_str(), percent);
  std::fflush(stderr);
}

void Progress::Finish() {
  if (!enabled_ || finished_) return;
  finished_ = true;
  std::fprintf(stderr, "\r[stria] %s 100%%\n", label_.c_str());
}

}  // namespace stria
