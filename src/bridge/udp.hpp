#pragma once
// A non-blocking IPv4 UDP socket (the drones' protocols): bind, send, receive with a timeout.
#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace fleetmpc::bridge {

/// "a.b.c.d" and a port as a socket address; std::invalid_argument naming the value otherwise.
sockaddr_in ipv4Address(const std::string& ip, int port, const char* what);

class UdpSocket {
 public:
  /// Bound to local_ip:local_port (port 0: any free one). std::runtime_error naming the address
  /// and the system's reason when it cannot be.
  UdpSocket(const std::string& local_ip, int local_port);
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;
  ~UdpSocket();
  /// false when the system refused it (the error text in *error).
  bool sendTo(const sockaddr_in& to, const void* data, std::size_t size, std::string* error);
  bool sendTo(const sockaddr_in& to, const std::string& text, std::string* error) {
    return sendTo(to, text.data(), text.size(), error);
  }
  /// Waits up to timeout_ns for one datagram: its size (truncated to capacity), 0 on timeout.
  long receive(uint8_t* buffer, std::size_t capacity, int64_t timeout_ns, sockaddr_in* from);
  int port() const { return port_; }

 private:
  int fd_ = -1;
  int port_ = 0;
};

}  // namespace fleetmpc::bridge
