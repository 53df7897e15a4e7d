#include "util/file_util.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "util/error.h"

namespace stria {
namespace {

namespace fs = std::filesystem;

std::string ErrnoText() { return std::strerror(errno); }

void SyncFolder(const fs::path& folder) {
  const int fd = ::open(folder.empty() ? "." : folder.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return;  // Best effort: the rename itself already happened.
  ::fsync(fd);
  ::close(fd);
}

std::string Lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

}  // namespace

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  const std::string temporary = path + ".tmp";
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) ThrowInputError(temporary, "cannot create file: " + ErrnoText(), "Check the folder exists and is writable");
  size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string text = ErrnoText();
      ::close(fd);
      ::unlink(temporary.c_str());
      ThrowInputError(temporary, "write failed: " + text, "Check the free disk space");
    }
    written += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string text = ErrnoText();
    ::unlink(temporary.c_str());
    ThrowInputError(temporary, "could not be flushed to disk: " + text);
  }
  if (::rename(temporary.c_str(), path.c_str()) != 0) {
    const std::string text = ErrnoText();
    ::unlink(temporary.c_str());
    ThrowInputError(path, "could not replace the file: " + text);
  }
  SyncFolder(fs::path(path).parent_path());
}

std::string ReadFile(const std::string& path) {
  std::ifstream stream(path, std::ios::binary);
  if (!stream) {
    ThrowInputError(path, fs::exists(path) ? "cannot be opened for reading" : "no such file");
  }
  std::ostringstream contents;
  contents << stream.rdbuf();
  if (stream.bad()) ThrowInputError(path, "read failed");
  return contents.str();
}

void MakeDirectories(const std::string& path) {
  std::error_code error;
  if (fs::exists(path, error) && !fs::is_directory(path, error)) {
    ThrowInputError(path, "exists and is not a folder", "Choose another output folder");
  }
  fs::create_directories(path, error);
  if (error) ThrowInputError(path, "cannot create folder: " + error.message());
}

std::string RelativePath(const std::string& target, const std::string& base) {
  const fs::path absolute_target = fs::weakly_canonical(fs::absolute(target));
  const fs::path absolute_base = fs::weakly_canonical(fs::absolute(base));
  return absolute_target.lexically_relative(absolute_base).generic_string();
}

std::vector<std::string> ListFiles(const std::string& folder, const std::vector<std::string>& extensions) {
  std::error_code error;
  if (!fs::is_directory(folder, error)) ThrowInputError(folder, "is not a folder");
  std::vector<std::string> files;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder, error)) {
    if (!entry.is_regular_file()) continue;
    const std::string extension = Lower(entry.path().extension().string());
    if (std::find(extensions.begin(), extensions.end(), extension) == extensions.end()) continue;
    files.push_back(entry.path().string());
  }
  if (error) ThrowInputError(folder, "cannot be listed: " + error.message());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace stria
