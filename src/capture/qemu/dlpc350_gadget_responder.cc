// Runs inside the QEMU guest of capture/usb_gadget_qemu: answers the host side of a USB HID gadget posing as the
// DLPC350 (0451:6401, f_hid on dummy_hcd) with the controller's state model. It reads the OUT reports from the
// gadget node (/dev/hidg0), reassembles requests and writes the reply reports back as IN reports.
//   dlpc350_gadget_responder [GADGET_NODE [READY_FILE]]   (READY_FILE is created once the node is open)
#include <errno.h>
#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

#include "capture/dlpc350_model.h"
#include "capture/dlpc350_protocol.h"

int main(int argc, char** argv) {
  using namespace stria;
  const char* path = argc > 1 ? argv[1] : "/dev/hidg0";
  const int fd = open(path, O_RDWR);
  if (fd < 0) {
    std::fprintf(stderr, "responder: %s: %s\n", path, std::strerror(errno));
    return 1;
  }
  if (argc > 2) {  // tells the guest's init that the gadget node is open
    if (FILE* ready = std::fopen(argv[2], "w")) std::fclose(ready);
  }
  Dlpc350Model model(3);
  dlpc350::MessageAssembler assembler;
  uint8_t buffer[dlpc350::kReportBytes];
  while (true) {
    const ssize_t n = read(fd, buffer, sizeof(buffer));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      std::fprintf(stderr, "responder: read: %s\n", std::strerror(errno));
      return 1;
    }
    if (!assembler.Feed(buffer, static_cast<size_t>(n))) continue;
    dlpc350::ParsedRequest request;
    if (!dlpc350::ParseRequest(assembler.message(), &request)) continue;
    const FakeHidResponse response = model.Handle(request);
    if (!request.read && !request.reply_wanted) continue;
    for (const dlpc350::Report& reply : dlpc350::EncodeReply(request.sequence, request.read, response.nack,
                                                             request.read ? response.data : std::vector<uint8_t>{})) {
      if (write(fd, reply.data(), reply.size()) != static_cast<ssize_t>(reply.size())) {
        std::fprintf(stderr, "responder: write: %s\n", std::strerror(errno));
        return 1;
      }
    }
  }
}
