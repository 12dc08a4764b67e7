// SHA-256 (FIPS 180-4), incremental: the fingerprint of a run's state log. OpenSSL's libcrypto
// computes it (with the CPU's SHA extensions where it has them).
#pragma once

#include <cstddef>
#include <memory>
#include <string>

namespace ffsr {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(Sha256&&) noexcept;
  Sha256& operator=(Sha256&&) noexcept;
  void update(const void* data, size_t size);
  void update(const std::string& s) { update(s.data(), s.size()); }
  /// Lower-case hex digest; the object must not be updated afterwards.
  std::string hex_digest();

 private:
  struct Context;  // OpenSSL's EVP_MD_CTX
  std::unique_ptr<Context> ctx_;
};

}  // namespace ffsr
