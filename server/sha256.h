// SHA-256 over OpenSSL's libcrypto, whole or incremental: the digests of
// principals' tokens (principals.h) and of downloaded artifacts, checked end
// to end (artifact_files.h, `toda artifacts --download`).
#pragma once

#include <cstddef>
#include <string>

namespace toda::server {

class Sha256 {
 public:
  // Throws std::runtime_error when OpenSSL cannot start a digest.
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(const void* data, std::size_t size);
  // Lower-case hex of the digest; the object is spent afterwards.
  std::string hex();

 private:
  struct State;
  State* state_;
};

// Lower-case hex SHA-256 of `text`.
std::string sha256_hex(const std::string& text);

}  // namespace toda::server
