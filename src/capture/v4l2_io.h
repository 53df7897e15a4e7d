// The system calls V4L2 capture makes, behind an interface, so that V4l2Camera runs unchanged against the real
// kernel (SystemV4l2Io), a fake device in unit tests (FakeV4l2Device, capture/fake_v4l2_device.h) and vivid in a
// QEMU guest. Every call returns what the system call returns on success and -errno on failure (never -1 with
// errno), so a fake states its errors plainly and nothing depends on a thread-local errno.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

struct pollfd;

namespace stria {

class V4l2Io {
 public:
  virtual ~V4l2Io() = default;
  // open(2): a file descriptor >= 0, or -errno.
  virtual int Open(const std::string& path, int flags) = 0;
  // close(2): 0 or -errno.
  virtual int Close(int fd) = 0;
  // ioctl(2): >= 0, or -errno (-EINTR, -EAGAIN, -EIO, -ENODEV, -EINVAL, -EACCES, ...).
  virtual int Ioctl(int fd, unsigned long request, void* arg) = 0;
  // mmap(2) of a shared, read-write mapping of `length` bytes at `offset`: the address, or nullptr with
  // *error = -errno.
  virtual void* Mmap(size_t length, int fd, int64_t offset, int* error) = 0;
  // munmap(2): 0 or -errno.
  virtual int Munmap(void* address, size_t length) = 0;
  // poll(2): the number of ready descriptors (0 on timeout), or -errno.
  virtual int Poll(pollfd* fds, size_t count, int timeout_ms) = 0;
  // eventfd(2) with EFD_NONBLOCK | EFD_CLOEXEC: a descriptor or -errno. Used to cancel a waiting Poll.
  virtual int EventFd() = 0;
  // write(2) / read(2) of 8-byte eventfd counters: bytes moved or -errno.
  virtual int64_t Write(int fd, const void* data, size_t size) = 0;
  virtual int64_t Read(int fd, void* data, size_t size) = 0;
  // The entries of a folder (names only, no "." and ".."), sorted; empty when it does not exist. Used to list
  // /dev/video* and /dev/v4l/by-id.
  virtual std::vector<std::string> ListFolder(const std::string& folder) = 0;
  // The target of a symbolic link resolved to an absolute path, or "" when `path` is not a link.
  virtual std::string ResolveLink(const std::string& path) = 0;
};

// The real system calls.
class SystemV4l2Io final : public V4l2Io {
 public:
  int Open(const std::string& path, int flags) override;
  int Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(size_t length, int fd, int64_t offset, int* error) override;
  int Munmap(void* address, size_t length) override;
  int Poll(pollfd* fds, size_t count, int timeout_ms) override;
  int EventFd() override;
  int64_t Write(int fd, const void* data, size_t size) override;
  int64_t Read(int fd, void* data, size_t size) override;
  std::vector<std::string> ListFolder(const std::string& folder) override;
  std::string ResolveLink(const std::string& path) override;
};

// "GREY" for V4L2_PIX_FMT_GREY, and back (a string of 1-4 characters, space-padded). FourccToString prints
// non-printable codes as hex.
std::string FourccToString(uint32_t fourcc);
uint32_t StringToFourcc(const std::string& text);

// The name of an errno value with its text: "ENODEV (No such device)".
std::string ErrnoName(int error);

// Opens the node `device` (O_RDWR | O_NONBLOCK | O_CLOEXEC) and returns its fd. On failure throws InputError
// "<device>: cannot open the <noun>: <errno>. <remedy>", the remedy for EACCES (the video group) and EBUSY
// (another program uses the <noun>) or else `check_remedy`.
int OpenV4l2Node(V4l2Io& io, const std::string& device, const std::string& noun, const std::string& check_remedy);

}  // namespace stria
