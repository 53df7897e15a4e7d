#include "capture/v4l2_io.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <system_error>

#include "util/error.h"

namespace stria {

int SystemV4l2Io::Open(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags);
  return fd >= 0 ? fd : -errno;
}

int SystemV4l2Io::Close(int fd) { return ::close(fd) == 0 ? 0 : -errno; }

int SystemV4l2Io::Ioctl(int fd, unsigned long request, void* arg) {
  const int result = ::ioctl(fd, request, arg);
  return result >= 0 ? result : -errno;
}

void* SystemV4l2Io::Mmap(size_t length, int fd, int64_t offset, int* error) {
  void* address = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, static_cast<off_t>(offset));
  if (address == MAP_FAILED) {
    *error = -errno;
    return nullptr;
  }
  *error = 0;
  return address;
}

int SystemV4l2Io::Munmap(void* address, size_t length) { return ::munmap(address, length) == 0 ? 0 : -errno; }

int SystemV4l2Io::Poll(pollfd* fds, size_t count, int timeout_ms) {
  const int result = ::poll(fds, static_cast<nfds_t>(count), timeout_ms);
  return result >= 0 ? result : -errno;
}

int SystemV4l2Io::EventFd() {
  const int fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  return fd >= 0 ? fd : -errno;
}

int64_t SystemV4l2Io::Write(int fd, const void* data, size_t size) {
  const ssize_t n = ::write(fd, data, size);
  return n >= 0 ? n : -errno;
}

int64_t SystemV4l2Io::Read(int fd, void* data, size_t size) {
  const ssize_t n = ::read(fd, data, size);
  return n >= 0 ? n : -errno;
}

std::vector<std::string> SystemV4l2Io::ListFolder(const std::string& folder) {
  std::vector<std::string> names;
  std::error_code error;
  for (std::filesystem::directory_iterator it(folder, error), end; !error && it != end; it.increment(error)) {
    names.push_back(it->path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string SystemV4l2Io::ResolveLink(const std::string& path) {
  std::error_code error;
  if (!std::filesystem::is_symlink(path, error)) return {};
  const std::filesystem::path target = std::filesystem::canonical(path, error);
  return error ? std::string() : target.string();
}

std::string FourccToString(uint32_t fourcc) {
  std::string text;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (!std::isprint(static_cast<unsigned char>(c))) {
      std::ostringstream hex;
      hex << "0x" << std::hex << fourcc;
      return hex.str();
    }
    text += c;
  }
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

uint32_t StringToFourcc(const std::string& text) {
  uint32_t fourcc = 0;
  for (int i = 0; i < 4; ++i) {
    const char c = i < static_cast<int>(text.size()) ? text[i] : ' ';
    fourcc |= static_cast<uint32_t>(static_cast<unsigned char>(c)) << (8 * i);
  }
  return fourcc;
}

int OpenV4l2Node(V4l2Io& io, const std::string& device, const std::string& noun, const std::string& check_remedy) {
  const int fd = io.Open(device, O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd >= 0) return fd;
  const int error = -fd;
  std::string remedy = check_remedy;
  if (error == EACCES) remedy = "Add the user to the 'video' group (then log in again), or fix the udev rule";
  if (error == EBUSY) remedy = "Another program uses the " + noun + "; close it";
  ThrowInputError(device, "cannot open the " + noun + ": " + ErrnoName(error), remedy);
}

std::string ErrnoName(int error) {
  if (error < 0) error = -error;
  const char* name = strerrorname_np(error);
  std::string text = name != nullptr ? name : "errno " + std::to_string(error);
  return text + " (" + std::strerror(error) + ")";
}

}  // namespace stria
