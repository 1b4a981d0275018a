#include "udp.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace fleetmpc::bridge {

sockaddr_in ipv4Address(const std::string& ip, int port, const char* what) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  if (port < 0 || port > 65535)
    throw std::invalid_argument(std::string(what) + ": port " + std::to_string(port) +
                                " is not in [0, 65535]");
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (inet_pton(AF_INET, ip.c_str(), &a.sin_addr) != 1)
    throw std::invalid_argument(std::string(what) + ": '" + ip +
                                "' is not an IPv4 address (a.b.c.d)");
  return a;
}

UdpSocket::UdpSocket(const std::string& local_ip, int local_port) {
  const sockaddr_in local = ipv4Address(local_ip, local_port, "local address");
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(std::string("UDP socket: ") + std::strerror(errno));
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0) {
    const int e = errno;
    ::close(fd_);
    throw std::runtime_error("UDP bind " + local_ip + ":" + std::to_string(local_port) + ": " +
                             std::strerror(e));
  }
  sockaddr_in bound{};
  socklen_t len = sizeof bound;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &len);
  port_ = ntohs(bound.sin_port);
}

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpSocket::sendTo(const sockaddr_in& to, const void* data, std::size_t size,
                       std::string* error) {
  const ssize_t n = ::sendto(fd_, data, size, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  if (n == static_cast<ssize_t>(size)) return true;
  if (error) *error = n < 0 ? std::strerror(errno) : "short send";
  return false;
}

long UdpSocket::receive(uint8_t* buffer, std::size_t capacity, int64_t timeout_ns,
                        sockaddr_in* from) {
  pollfd p{fd_, POLLIN, 0};
  const int ms = timeout_ns <= 0 ? 0 : static_cast<int>((timeout_ns + 999'999) / 1'000'000);
  if (::poll(&p, 1, ms) <= 0) return 0;
  sockaddr_in src{};
  socklen_t len = sizeof src;
  const ssize_t n = ::recvfrom(fd_, buffer, capacity, 0, reinterpret_cast<sockaddr*>(&src), &len);
  if (n < 0) return 0;  // ICMP port unreachable of a previous send, EAGAIN: nothing to read
  if (from) *from = src;
  return n;
}

}  // namespace fleetmpc::bridge
