// The host side of can_sockopt_preload.c: setsockopt(FD, LEVEL, NAME, VALUE) on a socket
// inherited from an aarch64 program under qemu-user, natively.
//   can_sockopt_helper FD LEVEL NAME HEX-BYTES
// Exit status: 0 when the kernel accepted the option, else the errno (EINVAL for bad
// arguments), which the preload library hands to its caller.
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>

static int nibble(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

int main(int argc, char** argv) {
  if (argc != 5) return EINVAL;
  const int fd = atoi(argv[1]), level = atoi(argv[2]), name = atoi(argv[3]);
  const char* hex = argv[4];
  const size_t n = strlen(hex) / 2;
  unsigned char value[512];
  if (strlen(hex) % 2 != 0 || n > sizeof value) return EINVAL;
  for (size_t i = 0; i < n; ++i) {
    const int hi = nibble(hex[2 * i]), lo = nibble(hex[2 * i + 1]);
    if (hi < 0 || lo < 0) return EINVAL;
    value[i] = (unsigned char)(hi * 16 + lo);
  }
  if (setsockopt(fd, level, name, value, (socklen_t)n) != 0) return errno;
  return 0;
}
