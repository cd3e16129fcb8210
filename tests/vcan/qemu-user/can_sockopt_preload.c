// LD_PRELOAD library for an aarch64 program run under qemu-user (qemu-aarch64-static) on an
// x86-64 Linux with SocketCAN: the socket options QEMU's linux-user does not translate.
//
// QEMU 7.2's do_setsockopt() (Debian 12) knows SOL_SOCKET options such as SO_RCVBUF but
// not SO_RXQ_OVFL or SO_TIMESTAMPING, and no SOL_CAN_RAW option at all: it answers
// ENOPROTOOPT itself without calling the kernel (docs/vcan.md "The aarch64 board program
// against the plant" has the probe's results). socket(), ioctl(SIOCGIFINDEX /
// SIOCGIFMTU), bind(sockaddr_can), send(), recvmmsg() with its control messages and
// ppoll() pass through. An option is a property of the socket, not of the process, so a
// host (x86-64) helper can set it on the same socket: this wrapper calls the real
// setsockopt() first and, only when that fails with ENOPROTOOPT, forks, dups the
// descriptor (a dup has no FD_CLOEXEC) and execs the helper named by
// LWRCTL_SOCKOPT_HELPER (can_sockopt_helper.c), which calls setsockopt() natively and
// exits with 0 or the errno. The program's code is unchanged; with a QEMU that
// translates the options, the helper is never run.
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

typedef int (*setsockopt_fn)(int, int, int, const void*, socklen_t);

int setsockopt(int fd, int level, int name, const void* value, socklen_t len) {
  static setsockopt_fn real = NULL;
  if (real == NULL) real = (setsockopt_fn)dlsym(RTLD_NEXT, "setsockopt");
  if (real == NULL) {
    errno = ENOSYS;
    return -1;
  }
  const int r = real(fd, level, name, value, len);
  if (r == 0 || errno != ENOPROTOOPT) return r;
  const char* helper = getenv("LWRCTL_SOCKOPT_HELPER");
  enum { kMaxBytes = 512 };  // CAN_RAW_FILTER with 64 filters; the port sets at most 32
  if (helper == NULL || len > kMaxBytes) {
    errno = ENOPROTOOPT;
    return -1;
  }
  static const char kHex[] = "0123456789abcdef";
  char hex[2 * kMaxBytes + 1];
  const unsigned char* v = (const unsigned char*)value;
  for (socklen_t i = 0; i < len; ++i) {
    hex[2 * i] = kHex[v[i] >> 4];
    hex[2 * i + 1] = kHex[v[i] & 15];
  }
  hex[2 * len] = '\0';
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    const int d = dup(fd);  // a dup has no FD_CLOEXEC: it survives the exec
    if (d < 0) _exit(EBADF);
    char sd[16], sl[16], sn[16];
    snprintf(sd, sizeof sd, "%d", d);
    snprintf(sl, sizeof sl, "%d", level);
    snprintf(sn, sizeof sn, "%d", name);
    char* const argv[] = {(char*)helper, sd, sl, sn, hex, NULL};
    char* const envp[] = {NULL};  // no LD_PRELOAD of this aarch64 library for the x86 helper
    execve(helper, argv, envp);
    _exit(ENOEXEC);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return 0;
  errno = WIFEXITED(status) ? WEXITSTATUS(status) : EIO;
  return -1;
}
