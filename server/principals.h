// The coordinator's principals: who may call it, and with which roles.
//
// A principals file (`toda coordinator --principals FILE`) names each caller
// and how it proves who it is: a bearer token (stored only as its SHA-256)
// and/or the identity of a client certificate that the cluster CA signed
// (its subject CN or a DNS subject alternative name):
//
//   principals:
//     - name: alice
//       roles: [user]
//       token_sha256: 2cf24dba5fb0a30e26e83b2ac5b9e29e1b161e5c1fa7425e73043362938b9824
//     - name: cluster-workers
//       roles: [worker]
//       certificate: worker          # toda certs --client worker
//     - name: ops
//       roles: [admin]
//       certificate: admin
//
// Roles: `admin` (everything), `user` (submit; read, watch and cancel its
// own experiments), `worker` (the Workers service only).
//
// Guarantees: a file that loads has unique names, tokens and certificate
// identities, at least one role per principal and only known keys; anything
// else throws std::runtime_error naming the file and the entry. Token
// lookups compare digests in constant time.
#pragma once

#include <optional>
#include <set>
#include <string>
#include <vector>

#include "server/sha256.h"  // sha256_hex: what a principals file stores for a token

namespace toda::server {

enum class Role { kAdmin, kUser, kWorker };

const char* role_name(Role role);

struct Principal {
  std::string name;
  std::set<Role> roles;
  bool has(Role role) const { return roles.count(role) != 0; }
};

class PrincipalDirectory {
 public:
  PrincipalDirectory() = default;
  // Parses a principals file's text; `where` names it in errors.
  static PrincipalDirectory parse(const std::string& yaml_text, const std::string& where);
  static PrincipalDirectory load(const std::string& path);

  bool empty() const { return entries_.empty(); }
  // The principal whose token this is.
  std::optional<Principal> by_token(const std::string& token) const;
  // The principal named by the first of a verified certificate's identities
  // (CN, DNS names) that one entry lists.
  std::optional<Principal> by_certificate(const std::vector<std::string>& identities) const;

 private:
  struct Entry {
    Principal principal;
    std::string token_sha256;  // lower-case hex, or empty
    std::string certificate;   // identity, or empty
  };
  std::vector<Entry> entries_;
};

}  // namespace toda::server
