// The one log sink: lines to stderr, prefixed with the level. Progress bars go to stderr too, and only when it is
// a terminal, so logs captured by CI stay readable.
#pragma once

#include <cstdint>
#include <sstream>
#include <string>

namespace stria {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };

// Lines below this level are dropped. Default kInfo; STRIA_LOG_LEVEL=debug|info|warning|error overrides it.
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();

// Writes one line "[stria] <level>: <message>" (info lines have no level word).
void LogLine(LogLevel level, const std::string& message);

// A heading for a pipeline stage: "== <title> ==".
void LogHeading(const std::string& title);

namespace internal {
class LogStream {
 public:
  explicit LogStream(LogLevel level) : level_(level) {}
  ~LogStream() { LogLine(level_, stream_.str()); }
  template <typename T>
  LogStream& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

 private:
  LogLevel level_;
  std::ostringstream stream_;
};
}  // namespace internal

// A progress indicator for a long step: "\r<label> 42%" on a terminal, nothing otherwise.
// Update() may be called often; it redraws at most every 100 ms. Finish() (or the destructor) ends the line.
class Progress {
 public:
  Progress(std::string label, int64_t total);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  void Update(int64_t done);
  void Finish();

 private:
  std::string label_;
  int64_t total_;
  bool enabled_;
  bool finished_ = false;
  int64_t last_draw_ns_ = 0;
};

}  // namespace stria

#define STRIA_LOG(level) ::stria::internal::LogStream(::stria::LogLevel::k##level)
